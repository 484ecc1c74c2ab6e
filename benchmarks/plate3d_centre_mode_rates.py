"""The centre mode's growth rate σ per unit τ, per box, from the spread CSVs (§6).

    python benchmarks/plate3d_centre_mode_rates.py [--local] [--out CSV]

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
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMG = ROOT / "docs" / "img"

SCAN, W20 = "plate3d_regime_converged_spread_scan.csv", "plate3d_regime_converged_spread_w20.csv"
C = "P_centre_over_p"  # P at the box's centre (where max P sits only when the mode dominates)
NEW = "plate3d_centre_mode_spread"  # this study's runs (copied from results/benchmarks/...)

#: one run per line: its CSV in docs/img (the scan CSV holds several boxes, its W_over_L,
#: H_over_L columns pick one), W/L, H/L, nx, the flux gain G (the shape 1 + G (P/p̄ − 1):
#: 1 the model, 0 ``--uniform-flux``), the window (τ lo, τ hi) or None, the regime seen,
#: optionally the column fitted (default max P/p̄; P_centre_over_p: P at the box's centre);
#: all at level 8 (h_zone = L/8); far cells 1 L and shape_tol 1e-4 unless the name says
RUNS = [
    (SCAN, 8, 8, 16, 1.0, (8, 16), "decays"),
    (SCAN, 20, 8, 16, 1.0, (8, 24), "decays"),
    (SCAN, 12, 12, 16, 1.0, (17, 38), "grows (slowly)"),
    (W20, 20, 20, 16, 1.0, (12, 24), "grows, wall opens"),
    (f"{NEW}_W20_H20_L8_nx8.csv", 20, 20, 8, 1.0, (12, 24), "grows, wall opens"),
    (f"{NEW}_W20_H20_L8_nx32.csv", 20, 20, 32, 1.0, (12, 24), "grows, wall opens"),
    (f"{NEW}_W20_H20_L8_nx16_stol1e-06.csv", 20, 20, 16, 1.0, (12, 24), "grows"),
    (f"{NEW}_W8_H8_L8_nx16_stol1e-06.csv", 8, 8, 16, 1.0, (8, 29), "decays"),
    (f"{NEW}_W9_H9_L8_nx16.csv", 9, 9, 16, 1.0, (8, 22), "decays"),
    (f"{NEW}_W10_H10_L8_nx16.csv", 10, 10, 16, 1.0, (8, 24), "decays"),
    (f"{NEW}_W11_H11_L8_nx16.csv", 11, 11, 16, 1.0, (12, 31), "decays"),
    (f"{NEW}_W12_H12_L8_nx32.csv", 12, 12, 32, 1.0, (17, 38), "grows (slowly)"),
    (f"{NEW}_W12_H12_L8_nx16_stol1e-06.csv", 12, 12, 16, 1.0, (21, 38), "grows (slowly)"),
    (f"{NEW}_W12_H12_L8_nx16_hmax0.5.csv", 12, 12, 16, 1.0, None, "settles (constant)"),
    (f"{NEW}_W12_H12_L8_nx16_hmax0.5_stol1e-06.csv", 12, 12, 16, 1.0, (19, 30), "decays (slowly)"),
    (f"{NEW}_W20_H10_L8_nx16.csv", 20, 10, 16, 1.0, None, "settles (constant)"),
    (
        f"{NEW}_W20_H10_L8_nx16_stol1e-06.csv",
        20,
        10,
        16,
        1.0,
        None,
        "decays slowly (no clean window)",
    ),
    (f"{NEW}_W11_H11_L8_nx16_stol1e-06.csv", 11, 11, 16, 1.0, (17, 38), "decays"),
    (f"{NEW}_W20_H12_L8_nx16.csv", 20, 12, 16, 1.0, (25, 38), "grows"),
    (f"{NEW}_W20_H20_L8_nx16_uniform.csv", 20, 20, 16, 0.0, None, "no mode (uniform flux)"),
    (f"{NEW}_W20_H20_L8_nx16_gain0.5.csv", 20, 20, 16, 0.5, None, "decays (below the edges)"),
    (f"{NEW}_W20_H20_L8_nx16_gain0.75.csv", 20, 20, 16, 0.75, None, "decays to a floor"),
    (f"{NEW}_W20_H20_L8_nx16_stol1e-06_gain0.75.csv", 20, 20, 16, 0.75, (12, 20), "decays", C),
]
LEVEL = 8


def tags(name: str) -> tuple[float, float]:
    """The far cells h_max and shape_tol of a run, from its file name (_hmax…, _stol…)."""
    h = re.search(r"_hmax([0-9.e+-]+?)(?:_|\.csv)", name)
    t = re.search(r"_stol([0-9.e+-]+?)(?:_|\.csv)", name)
    return (float(h.group(1)) if h else 1.0), (float(t.group(1)) if t else 1e-4)


#: the CSV's columns (the first ten the ones the stability analysis reads)
COLUMNS = (
    "W_over_L",
    "H_over_L",
    "nx",
    "level",
    "h_max",
    "uniform_flux",
    "sigma",
    "window_lo",
    "window_hi",
    "regime",
    "sigma_se",
    "floor",
    "sigma_direct",
    "rate_min",
    "rate_max",
    "tau_last",
    "m_last",
    "source",
)


def read(path, W, H, col="P_max_over_p"):
    import csv

    with open(path) as f:
        rows = list(csv.DictReader(f))
    if rows and "W_over_L" in rows[0]:
        rows = [r for r in rows if float(r["W_over_L"]) == W and float(r["H_over_L"]) == H]
    return [float(r["tau"]) for r in rows], [float(r[col]) - 1.0 for r in rows]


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
    for name, W, H, nx, gain, win, regime, *col in RUNS:
        path = IMG / name
        if not path.exists():
            print(f"missing {path}: skipped", flush=True)
            continue
        t, m = read(path, W, H, *col)
        if args.local:
            print(f"{name} W = {W} H = {H} nx = {nx} flux gain = {gain}")
            local_rates(t, m)
        row = dict.fromkeys(COLUMNS)
        h_max, shape_tol = tags(name)
        row.update({"W_over_L": W, "H_over_L": H, "nx": nx, "level": LEVEL, "h_max": h_max})
        row["shape_tol"] = shape_tol
        row["quantity"] = col[0] if col else "P_max_over_p"
        row.update({"uniform_flux": int(gain == 0.0), "flux_gain": gain, "regime": regime})
        row.update({"tau_last": t[-1], "m_last": m[-1]})
        row["source"] = str(Path(path).relative_to(ROOT))
        if win is not None:
            sig, se, fl, direct, rmin, rmax = fit(t, m, *win)
            row.update({"sigma": sig, "sigma_se": se, "window_lo": win[0], "window_hi": win[1]})
            row.update({"floor": fl, "sigma_direct": direct, "rate_min": rmin, "rate_max": rmax})
        rows.append(row)
        print({k: (float(f"{v:.4g}") if isinstance(v, float) else v) for k, v in row.items()})
    write_records(Path(args.out), rows)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
