"""The linear TEI analysis of the layer's in-plane modes against the box's centre mode.

    python benchmarks/plate_tei.py [--n 32] [--cs 1 1.14 1.25 2] [--out results/benchmarks]
        [--widebox /work/wt-widebox/docs/img/plate3d_centre_mode_rates.csv]

The growth rate σ(k) of a perturbation θ1(x) cos(k_y y) cos(k_z z) e^{στ} of the case-4
stationary sliding state (the κ-scaled layer's, κ = 1 − 2ν: ż = 95.8857, p̄ = 2.40644),
:mod:`fe_frog.analysis.tei`; its critical k_c; each box W × H mapped to
k = |(2π/(c W), 2π/(c H))| for each c of ``--cs`` (the centre mode taken as a bump of
wavelength c W by c H; c = 1.25 from the W = H = 20 L box's measured shape,
docs/plate3d.md §6); and the measured rates: the slope of log |Δ(max P/p̄)| per unit τ
over a window where max P sits at the box's centre, from the box runs' series
(docs/img/plate3d_regime_converged_spread_scan.csv, _spread_w20.csv; the increments
remove the stationary floor), with the rates docs/plate3d.md §6 quotes beside them. A
rates CSV of the "widebox" study is added if ``--widebox`` exists (columns W, H and a
σ column). Prints the table; writes plate_tei.csv (boxes), plate_tei_curve.csv (σ(k))
and plate_tei.png under OUT/plate_tei/.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

from fe_frog.analysis import tei
from fe_frog.config.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
V0_CASE4 = 95.88573228457275  # plate_tei_fe.py's default v0
IMG = ROOT / "docs" / "img"
SCAN = IMG / "plate3d_regime_converged_spread_scan.csv"
W20 = IMG / "plate3d_regime_converged_spread_w20.csv"
#: the 8 x 8 scan rerun with shape_tol = 1e-10 (plate3d_regime_converged.py --spread 8 --nx 16
#: --boxes 8 8 --tau-end 30 --shape-tol 1e-10): no floor, the decay is exponential to τ = 30
W8_TIGHT = IMG / "plate_tei_spread_w8_shape_tol1e-10.csv"
#: the 20 x 8 box the same way (--boxes 20 8 --tau-end 26 --shape-tol 1e-8)
W20X8_TIGHT = IMG / "plate_tei_spread_w20x8_shape_tol1e-8.csv"
#: and the 12 x 12 box (--boxes 12 12 --tau-end 30 --shape-tol 1e-8)
W12_TIGHT = IMG / "plate_tei_spread_w12_shape_tol1e-8.csv"
#: (W/L, H/L) -> (file, the τ window of the increments fitted, what docs/plate3d.md §6 says)
BOXES = {
    (8.0, 8.0): (SCAN, (8.0, 16.0), "x0.6-0.7 per unit tau (tau = 7-16): -0.51 .. -0.36"),
    (8.0, 8.0, "shape_tol 1e-10"): (W8_TIGHT, (9.0, 29.0), "(rerun, shape_tol = 1e-10)"),
    (20.0, 8.0): (SCAN, (19.0, 25.0), "x0.8 per unit tau (tau = 7-19): -0.22"),
    (20.0, 8.0, "shape_tol 1e-8"): (W20X8_TIGHT, (9.0, 25.0), "(rerun, shape_tol = 1e-8)"),
    (12.0, 12.0): (SCAN, (16.0, 39.0), "increments grow 1.1-1.3 %/tau: +0.011 .. +0.013"),
    (12.0, 12.0, "shape_tol 1e-8"): (W12_TIGHT, (20.0, 28.0), "(rerun, shape_tol = 1e-8)"),
    (20.0, 20.0): (W20, (13.0, 25.0), "x1.27-1.34 per unit tau (tau = 10-25): +0.24 .. +0.29"),
}


def series(path: Path, W: float, H: float) -> tuple[np.ndarray, np.ndarray]:
    """τ and max P/p̄ of one box from a spread CSV (a file without W, H columns: one box)."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if rows and "W_over_L" in rows[0]:
        rows = [r for r in rows if float(r["W_over_L"]) == W and float(r["H_over_L"]) == H]
    t = np.array([float(r["tau"]) for r in rows])
    return t, np.array([float(r["P_max_over_p"]) for r in rows])


def measured_rate(t: np.ndarray, e: np.ndarray, window: tuple[float, float]) -> tuple[float, ...]:
    """σ, its standard error and the spread of the one-step rates, from the increments.

    d_j = e(τ_j+1) − e(τ_j) (the floor of the stationary state cancels); σ is the least
    squares slope of log |d_j| against τ_j over the window.
    """
    d, tj = np.diff(e), t[:-1]
    sel = (tj >= window[0]) & (tj <= window[1]) & (d != 0.0)
    x, y = tj[sel], np.log(np.abs(d[sel]))
    A = np.column_stack([x, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    res = y - A @ coef
    se = math.sqrt(res @ res / max(x.size - 2, 1) / ((x - x.mean()) @ (x - x.mean())))
    steps = np.diff(y) / np.diff(x)
    return float(coef[0]), se, float(steps.min()), float(steps.max()), int(x.size)


def fitted_c(W: float, H: float, sigma: float, Bi: float, a: float, nu: float, n: int) -> float:
    """The c of box_wavenumber at which the layer's σ equals ``sigma`` (NaN: none in 0.5-4)."""
    from scipy.optimize import brentq

    def f(c: float) -> float:
        return tei.growth_rate(tei.box_wavenumber(W, H, c), Bi, a, nu, n).sigma - sigma

    try:
        return float(brentq(f, 0.5, 4.0, xtol=1e-10))
    except ValueError:
        return math.nan


def widebox_rates(path: Path) -> list[dict]:
    """Rows (W, H, sigma) of a rates CSV, if it has such columns (its format is not fixed)."""
    if not path.is_file():
        return []
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return []
    keys = list(rows[0])

    def pick(*names):
        for n in names:
            for k in keys:
                if k.lower() == n:
                    return k
        return None

    kw = pick("w_over_l", "w", "w/l")
    kh = pick("h_over_l", "h", "h/l")
    ks = next((k for k in keys if "sigma" in k.lower()), None)
    if not (kw and kh and ks):
        print(f"{path}: no W, H and sigma columns found ({keys}); not used")
        return []
    out = []
    for r in rows:
        if r.get("uniform_flux", "0") not in ("0", "") or r.get("flux_gain", "1") not in (
            "1",
            "1.0",
            "",
        ):
            continue  # the widebox study's origin experiments: not the scene's physics
        try:
            row = {"W": float(r[kw]), "H": float(r[kh]), "sigma": float(r[ks])}
        except ValueError:
            continue
        row["note"] = ", ".join(f"{k} = {r[k]}" for k in ("nx", "h_max", "shape_tol", "window_lo",
                                                        "window_hi") if k in r)  # fmt: skip
        out.append(row)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=tei.N_DEFAULT, help="Chebyshev intervals in x")
    ap.add_argument("--cs", type=float, nargs="+", default=[1.0, 1.14, 1.25, 2.0])
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks"))
    ap.add_argument("--widebox", default="/work/wt-widebox/docs/img/plate3d_centre_mode_rates.csv")
    args = ap.parse_args()
    out = Path(args.out) / "plate_tei"
    out.mkdir(parents=True, exist_ok=True)

    sc = Scene.from_dict({})  # case 4
    nu = sc.params.nu1
    st = tei.layer_state(sc.params, sc.friction, 1.0 - 2.0 * nu)
    Bi, a, n = st.Bi, st.a, args.n
    kc = tei.critical_k(Bi, a, nu, n)
    s0 = tei.long_wave_rate(Bi, a, nu)
    print(f"base state: v0 = {st.v0:.6f}, p0 = {st.p0:.6f}, theta0 = {st.theta0:.6f}, "
          f"a = gamma F(v0) v0 = {a:.6f}, Bi = {Bi:g}, nu = {nu:g}")  # fmt: skip
    print(
        f"feedback: base a*kappa/Bi = {st.nu_base:.6f} (kappa = {st.kappa:g}); long wave "
        f"a*kappa1/Bi = {st.nu_long:.6f} (kappa1 = {(1 - 2 * nu) / (1 - nu):.6f})"
    )
    print(f"sigma(k -> 0) = {s0:.6f}; k_c = {kc:.6f} (n = {n})")
    for c in args.cs:
        Wsq = 2.0 * math.pi * math.sqrt(2.0) / (c * kc)
        Wmin = 2.0 * math.pi / (c * kc)
        print(
            f"c = {c:g}: square box critical W = {Wsq:.3f} L; a box with H -> inf needs "
            f"W > {Wmin:.3f} L to be unstable (the curve 1/W^2 + 1/H^2 = (c k_c/2pi)^2)"
        )

    ks = np.concatenate([np.geomspace(1e-3, 0.1, 20, endpoint=False), np.linspace(0.1, 3.0, 146)])
    sig = np.array([tei.growth_rate(float(k), Bi, a, nu, n).sigma for k in ks])
    with open(out / "plate_tei_curve.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["k", "sigma", "sigma_plus_k2"])
        for k, s in zip(ks, sig, strict=True):
            w.writerow([f"{k:.6g}", f"{s:.10g}", f"{s + k * k:.10g}"])

    rows = []
    hdr = (
        f"{'box W x H':>10} {'c':>5} {'k':>7} {'sigma pred':>11} {'sigma+k^2':>10} "
        f"{'G':>6} {'floor<=':>8} {'uncpl':>7} {'sigma meas':>11} {'+-se':>7} "
        f"{'1-step range':>16} {'window':>9}  quoted (§6)"
    )
    print(hdr)
    for key, (path, win, quoted) in BOXES.items():
        W, H = key[0], key[1]
        note = key[2] if len(key) > 2 else "shape_tol 1e-4 (default)"
        t, e = series(path, W, H)
        sm, se, lo, hi, npts = measured_rate(t, e, win)
        cfit = fitted_c(W, H, sm, Bi, a, nu, n)
        print(f"{W:>4g} x {H:<4g} ({note}): the c that gives the measured rate: {cfit:.4f}")
        for c in args.cs:
            k = tei.box_wavenumber(W, H, c)
            sp = tei.growth_rate(k, Bi, a, nu, n).sigma
            G = tei.static_gain(k, Bi, a, nu, n)
            heat = tei.heat_mode_rates(k, Bi, 1)[0]
            rows.append({"W_over_L": W, "H_over_L": H, "c": c, "k": k, "sigma_pred": sp,
                         "static_gain": G, "floor_bound_shape_tol_1e-4": 1e-4 / abs(1.0 - G),
                         "uncoupled_rate": heat,
                         "sigma_plus_k2": sp + k * k, "sigma_meas": sm, "sigma_meas_se": se,
                         "step_rate_min": lo, "step_rate_max": hi, "window_tau0": win[0],
                         "window_tau1": win[1], "points": npts, "quoted": quoted,
                         "source": path.name, "run": note, "c_fit": cfit})  # fmt: skip
            print(f"{W:>4g} x {H:<4g} {c:>5g} {k:7.4f} {sp:+11.4f} {sp + k * k:10.4f} "
                  f"{G:6.4f} {1e-4 / abs(1.0 - G):8.2e} {heat:+7.3f} "
                  f"{sm:+11.4f} {se:7.1e} {lo:+7.3f}..{hi:+6.3f} {win[0]:>4g}-{win[1]:<4g}  "
                  f"{quoted}")  # fmt: skip
    wide = widebox_rates(Path(args.widebox))
    for r in wide:
        cfit = fitted_c(r["W"], r["H"], r["sigma"], Bi, a, nu, n)
        preds = []
        for c in args.cs:
            k = tei.box_wavenumber(r["W"], r["H"], c)
            sp = tei.growth_rate(k, Bi, a, nu, n).sigma
            preds.append(f"{sp:+.4f} (c = {c:g})")
            rows.append({"W_over_L": r["W"], "H_over_L": r["H"], "c": c, "k": k,
                         "sigma_pred": sp, "sigma_plus_k2": sp + k * k,
                         "sigma_meas": r["sigma"], "source": args.widebox, "c_fit": cfit,
                         "run": r["note"]})  # fmt: skip
        print(f"widebox {r['W']:g} x {r['H']:g} ({r['note']}): measured {r['sigma']:+.4f}, "
              f"c_fit {cfit:.4f}; predicted " + ", ".join(preds))  # fmt: skip
    for W, H in EXTRA:
        preds = []
        for c in args.cs:
            sp = tei.growth_rate(tei.box_wavenumber(W, H, c), Bi, a, nu, n).sigma
            preds.append(f"{sp:+.4f} (c = {c:g})")
        print(f"box {W:g} x {H:g} (no rate measured): predicted " + ", ".join(preds))
    if not wide:
        print(f"widebox rates: {args.widebox} not there (or not readable); not used")
    keys = sorted({k for r in rows for k in r}, key=lambda k: list(rows[0]).index(k)
                  if k in rows[0] else 99)  # fmt: skip
    with open(out / "plate_tei.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    plot(out / "plate_tei.png", ks, sig, kc, rows, args.cs)
    scenes(out / "plate_tei_scenes.csv", n)
    print(f"wrote {out}/plate_tei.csv, plate_tei_curve.csv, plate_tei.png")


#: boxes without a fitted rate (the widebox study's 20 x 10 "settles"), predicted only
EXTRA = ((20.0, 10.0),)

#: other base states (the default scene with these groups changed): how k_c moves
SCENES = ({}, {"m0": 0.1}, {"m0": 0.2}, {"Bi": 2.0}, {"Bi": 10.0}, {"Bi": 20.0, "m0": 0.1})


def scenes(path: Path, n: int, c: float = 1.25) -> None:
    """k_c and the smallest unstable box of other base states (the free box, κ = 1 − 2ν)."""
    print(f"other base states (the free box; boxes by c = {c:g}):")
    rows = []
    for over in SCENES:
        sc = Scene.from_dict(over)
        nu = sc.params.nu1
        st = tei.layer_state(sc.params, sc.friction, 1.0 - 2.0 * nu)
        kc = tei.critical_k(st.Bi, st.a, nu, n)
        s0 = tei.long_wave_rate(st.Bi, st.a, nu)
        side = math.nan if kc is None else 2.0 * math.pi / (c * kc)
        rows.append({"changes": " ".join(f"{k}={v:g}" for k, v in over.items()) or "case 4",
                     "v0": st.v0, "p0": st.p0, "nu_base": st.nu_base, "nu_long": st.nu_long,
                     "sigma_k0": s0, "k_c": math.nan if kc is None else kc,
                     "min_side_H_inf": side, "square_W_c": side * math.sqrt(2.0)})  # fmt: skip
        r = rows[-1]
        print(f"  {r['changes']:>14}: v0 = {st.v0:8.4f}, p0 = {st.p0:.4f}, a k/Bi = "
              f"{st.nu_base:.4f}, a k1/Bi = {st.nu_long:.4f}, sigma(0+) = {s0:+.4f}, k_c = "
              f"{r['k_c']:.4f}, unstable for W > {side:.2f} L (H -> inf), square W > "
              f"{r['square_W_c']:.2f} L")  # fmt: skip
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def plot(path: Path, ks, sig, kc, rows, cs) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    ax.plot(ks, sig, "k-", lw=1.5, label=r"$\sigma(k)$, layer (case 4 base state)")
    ax.plot(ks, sig[0] + ks[0] ** 2 - ks**2, "k:", lw=1,
            label=r"$\sigma(0^+) - k^2$ (P1 = $\kappa_1\bar\theta_1$ at every k)")  # fmt: skip
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.axvline(kc, color="0.6", lw=0.8, ls="--")
    ax.annotate(f"$k_c$ = {kc:.3f}", (kc, 0.0), xytext=(kc + 0.05, 0.25), fontsize=9)
    colors = {(8.0, 8.0): "C0", (20.0, 8.0): "C1", (12.0, 12.0): "C2", (20.0, 20.0): "C3"}
    main = [r for r in rows if r["c"] == 1.25 and "step_rate_min" in r]
    for r in main:
        box = (r["W_over_L"], r["H_over_L"])
        col = colors.get(box, "C4")
        tight = "default" not in r.get("run", "default")
        if tight:  # the rerun at shape_tol = 1e-10: an open marker at the same k
            ax.plot(r["k"], r["sigma_meas"], "D", mfc="none", color=col, ms=8,
                    label=f"box {box[0]:g} x {box[1]:g}: measured, {r['run']}")  # fmt: skip
            continue
        kk = [x["k"] for x in rows if (x["W_over_L"], x["H_over_L"]) == box
              and "step_rate_min" in x]  # fmt: skip
        label = (
            f"box {box[0]:g} x {box[1]:g}: measured (at c = 1.25; bar: c = {min(cs):g}-{max(cs):g})"
        )
        ax.plot([min(kk), max(kk)], [r["sigma_meas"]] * 2, "-", color=col, lw=1, alpha=0.6)
        ax.errorbar(r["k"], r["sigma_meas"], yerr=max(r["sigma_meas_se"], 1e-3), fmt="o",
                    color=col, ms=6, capsize=3,
                    label=label)  # fmt: skip
        ax.plot(r["k"], r["sigma_pred"], "x", color=col, ms=8)
    wide = [r for r in rows if "step_rate_min" not in r]
    if wide:
        ax.plot([r["k"] for r in wide], [r["sigma_meas"] for r in wide], "s", color="C5",
                ms=4, label="widebox study's boxes (its rates CSV), at c = 1.25")  # fmt: skip
    fe = IMG / "plate_tei_fe.csv"  # benchmarks/plate_tei_fe.py's rows (the periodic section)
    if fe.is_file():
        with open(fe, newline="") as fh:
            fr = [r for r in csv.DictReader(fh) if float(r["v0"]) == V0_CASE4]
        if fr:
            nxm = max(int(r["nx"]) for r in fr)
            fk = [float(r["k"]) for r in fr if int(r["nx"]) == nxm]
            fs = [float(r["sigma_fe"]) for r in fr if int(r["nx"]) == nxm]
            ax.plot(fk, fs, "^", mfc="none", color="k", ms=8,
                    label=f"plate2d periodic section (held ends, v fixed), nx = {nxm}")  # fmt: skip
    ax.set_xlim(0.0, 1.6)
    ax.set_ylim(-2.0, 0.6)
    ax.set_xlabel(r"$k = |(k_y, k_z)|$ [1/L]")
    ax.set_ylabel(r"growth rate $\sigma$ [per unit $\tau$]")
    ax.set_title("TEI of the sliding layer's in-plane modes (x: predicted at the box's k)",
                 fontsize=10)  # fmt: skip
    ax.legend(fontsize=7.5, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
