"""The centre mode's growth rate σ per unit τ, per box, from the spread CSVs (§6).

    python benchmarks/plate3d_centre_mode_rates.py [--local] [--out docs/img/plate3d_centre_mode_rates.csv]

Reads the ``--spread`` runs of ``plate3d_regime_converged.py`` (max P/p̄ on the right wall
every unit τ) listed in :data:`RUNS` and fits, over the window given there (chosen by eye
from ``--local``, which prints the local rates ln(Δ_{k+1}/Δ_k)), the model

    m(τ) = max P/p̄ − 1 = floor + A e^{σ τ}:

σ is the least-squares slope of ln |Δ_k| against τ_k, Δ_k = m(τ_k + 1) − m(τ_k) (the floor
drops out of the increments), the floor is the median of m_k − Δ_k / (e^σ − 1) over the
window, and ``sigma_direct`` the slope of ln |m − floor| (a check: the same σ when the
model fits). ``rate_min``/``rate_max``: the spread of the local rates inside the window
(how clean the exponential is). A window of None: no exponential (σ left empty).
"""

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMG = ROOT / "docs" / "img"
NEW = ROOT / "results" / "benchmarks" / "plate3d_centre_mode"

#: (csv, W/L, H/L, nx, level, h_max, uniform_flux, window (τ lo, τ hi) or None, regime);
#: the scan CSV holds several boxes (its W_over_L, H_over_L columns pick one)
RUNS = [
    (IMG / "plate3d_regime_converged_spread_scan.csv", 8, 8, 16, 8, 1.0, 0, (8, 16), "decays"),
    (IMG / "plate3d_regime_converged_spread_scan.csv", 20, 8, 16, 8, 1.0, 0, (8, 24), "decays"),
    (IMG / "plate3d_regime_converged_spread_scan.csv", 12, 12, 16, 8, 1.0, 0, (17, 38),
     "grows (slowly)"),  # fmt: skip
    (IMG / "plate3d_regime_converged_spread_w20.csv", 20, 20, 16, 8, 1.0, 0, (12, 24),
     "grows, wall opens"),  # fmt: skip
]


def read(path, W, H):
    import csv

    with open(path) as f:
        rows = list(csv.DictReader(f))
    if rows and "W_over_L" in rows[0]:
        rows = [r for r in rows if float(r["W_over_L"]) == W and float(r["H_over_L"]) == H]
    return [float(r["tau"]) for r in rows], [float(r["P_max_over_p"]) - 1.0 for r in rows]


def slope(x, y):
    n = len(x)
    mx, my = sum(x) / n, sum(y) / n
    return sum((a - mx) * (b - my) for a, b in zip(x, y, strict=True)) / sum(
        (a - mx) ** 2 for a in x
    )


def slope_se(x, y) -> float:
    """The standard error of the least-squares slope (the scatter about the line)."""
    n, b = len(x), slope(x, y)
    mx, my = sum(x) / n, sum(y) / n
    res = sum((yi - my - b * (xi - mx)) ** 2 for xi, yi in zip(x, y, strict=True))
    return math.sqrt(res / (n - 2) / sum((a - mx) ** 2 for a in x)) if n > 2 else math.nan


def fit(t, m, lo, hi):
    """σ, its standard error, floor, σ_direct, local-rate min and max over lo ≤ τ ≤ hi."""
    k = [i for i in range(len(t) - 1) if lo <= t[i] and t[i + 1] <= hi]
    d = [m[i + 1] - m[i] for i in k]
    tk = [t[i] for i in k]
    if any(x == 0.0 for x in d) or len({x > 0 for x in d}) > 1:
        raise ValueError(f"increments change sign in τ = {lo}-{hi}: not one exponential")
    sig = slope(tk, [math.log(abs(x)) for x in d])
    se = slope_se(tk, [math.log(abs(x)) for x in d])
    fl = sorted(m[i] - x / math.expm1(sig) for i, x in zip(k, d, strict=True))[len(k) // 2]
    direct = slope(tk, [math.log(abs(m[i] - fl)) for i in k])
    local = [math.log(d[j + 1] / d[j]) for j in range(len(d) - 1)]
    return sig, se, fl, direct, min(local), max(local)


def local_rates(t, m) -> None:
    for i in range(len(t) - 2):
        d0, d1 = m[i + 1] - m[i], m[i + 2] - m[i + 1]
        r = f"{math.log(d1 / d0):+.4f}" if d0 * d1 > 0 else "   -   "
        print(f"  τ = {t[i]:5.1f}  m = {m[i]:.4e}  Δ = {d0:+.3e}  local rate {r}")


def main(argv=None) -> int:
    from fe_frog.output.series import write_records

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--local", action="store_true", help="print the local rates per run")
    ap.add_argument("--out", default=str(IMG / "plate3d_centre_mode_rates.csv"))
    args = ap.parse_args(argv)
    rows = []
    for path, W, H, nx, level, hmax, uni, win, regime in RUNS:
        if not Path(path).exists():
            print(f"missing {path}: skipped", flush=True)
            continue
        t, m = read(path, W, H)
        if args.local:
            print(f"{Path(path).name} W = {W} H = {H} nx = {nx} uniform = {uni}")
            local_rates(t, m)
        row = {"W_over_L": W, "H_over_L": H, "nx": nx, "level": level, "h_max": hmax,
               "uniform_flux": uni, "sigma": None, "window_lo": None, "window_hi": None,
               "regime": regime, "sigma_se": None, "floor": None, "sigma_direct": None, "rate_min": None,
               "rate_max": None, "tau_last": t[-1], "m_last": m[-1],
               "source": str(Path(path).relative_to(ROOT))}  # fmt: skip
        if win is not None:
            sig, se, fl, direct, rmin, rmax = fit(t, m, *win)
            row.update({"sigma": sig, "sigma_se": se, "window_lo": win[0], "window_hi": win[1], "floor": fl,
                        "sigma_direct": direct, "rate_min": rmin, "rate_max": rmax})  # fmt: skip
        rows.append(row)
        print({k: (float(f"{v:.4g}") if isinstance(v, float) else v) for k, v in row.items()})
    write_records(Path(args.out), rows)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
