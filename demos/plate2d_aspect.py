"""Edge effects of the 2-D plate against H/L: a table and a plot (static, given θ).

    python demos/plate2d_aspect.py [--out results/plate2d_aspect] [--k 5] [--nx 64]
                                  [--convergence]

For a wall-heated temperature θ = cosh(k x)/cosh(k) (the shape of the transient: heat
enters through the walls) it solves the plane-strain contact problem on structured meshes
(nx cells across the thickness, square cells) for H/L from 0.5 to 16, and reports, by
κ θ̄ with κ = (1 − 2ν)/(1 − ν) (paper notes §14):

* bilateral: p̄ (= 1 exactly, for every H/L), P at mid-height, at the corner, min/max, and
  the length of the edge zone where |P/(κθ̄) − 1| > 1 %;
* unilateral: p̄ (> 1: released tension), the separated length at each end, max P;
* constrained ends: p̄/θ̄ (= 1, eq. (9)).

Writes aspect_table.csv/.md, aspect.png (profiles near an end; interior and mean vs H/L).
``--convergence`` also prints the mesh convergence of the edge profile (nested meshes).
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from fe_frog.fem._dolfinx import MPI
from fe_frog.models.plate2d.mesh import structured_plate
from fe_frog.models.plate2d.static import StaticPlate
from fe_frog.output.series import write_csv

NU = 0.3
KAPPA = (1 - 2 * NU) / (1 - NU)


def solve(comm, A, nx, theta, **kw):
    msh, ft = structured_plate(comm, A, nx, max(1, round(nx * A / 2)))
    sp = StaticPlate(msh, ft, A, nu=NU, **kw)
    w = sp.solve(theta)
    sp.destroy()
    return w


def edge_zone(w, A, tol=0.01):
    """Length from an end over which |P/(κθ̄) − 1| exceeds tol (lower half)."""
    half = w.z <= A / 2
    bad = half & (np.abs(w.P / (KAPPA * w.theta_bar) - 1.0) > tol)
    return float(w.z[bad].max()) if bad.any() else 0.0


def separated(w, A):
    half = w.z < A / 2
    sep = half & (w.gap > 0)
    return float(w.z[sep].max()) if sep.any() else 0.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/plate2d_aspect")
    ap.add_argument("--k", type=float, default=5.0, help="θ = cosh(k x)/cosh(k)")
    ap.add_argument("--nx", type=int, default=64, help="cells across the thickness")
    ap.add_argument("--aspects", type=float, nargs="+",
                    default=[0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 16.0])  # fmt: skip
    ap.add_argument("--convergence", action="store_true")
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    out = Path(args.out)
    if comm.rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    k = args.k

    def theta(x):
        return np.cosh(k * x[0]) / np.cosh(k)

    rows, profiles = [], {}
    for A in args.aspects:
        bi = solve(comm, A, args.nx, theta)
        uni = solve(comm, A, args.nx, theta, contact="unilateral")
        con = solve(comm, A, args.nx, theta, ends="constrained")
        s = KAPPA * bi.theta_bar
        rows.append({
            "H/L": A,
            "pbar_bi": bi.pbar / s,
            "P_mid_bi": float(np.interp(A / 2, bi.z, bi.P)) / s,
            "P_corner_bi": bi.P[0] / s,
            "P_min_bi": bi.P.min() / s,
            "P_max_bi": bi.P.max() / s,
            "edge_zone_bi": edge_zone(bi, A),
            "pbar_uni": uni.pbar / s,
            "separated_uni": separated(uni, A),
            "P_max_uni": uni.P.max() / s,
            "pbar_constrained_over_eq9": con.pbar / con.theta_bar,
        })  # fmt: skip
        profiles[A] = (bi, uni)
    if comm.rank == 0:
        keys = list(rows[0])
        write_csv(out / "aspect_table.csv", keys, ([f"{r[c]:.6g}" for c in keys] for r in rows))
        md = ["| " + " | ".join(keys) + " |", "|" + "---:|" * len(keys)]
        md += ["| " + " | ".join(f"{r[c]:.4g}" for c in keys) + " |" for r in rows]
        text = "\n".join(md)
        (out / "aspect_table.md").write_text(
            f"θ = cosh({k:g}x)/cosh({k:g}), ν = {NU}, nx = {args.nx}; pressures by κ θ̄, "
            f"κ = {KAPPA:.4f}; lengths by L\n\n{text}\n"
        )
        print(text)
        _plot(out / "aspect.png", rows, profiles, k)
        print(f"wrote {out / 'aspect_table.md'} and {out / 'aspect.png'}")
    if args.convergence:
        convergence(comm, theta)
    if comm.rank == 0:
        print(f"({time.perf_counter() - t0:.1f} s)")
    return 0


def convergence(comm, theta, A=2.0, ns=(16, 32, 64, 128), n_ref=256):
    """Edge-profile errors against the finest nested mesh, and observed rates."""
    for contact in ("bilateral", "unilateral"):
        res = [solve(comm, A, n, theta, contact=contact) for n in (*ns, n_ref)]
        ref = res[-1]
        rows = []
        for w in res[:-1]:
            d = w.P - np.interp(w.z, ref.z, ref.P)
            sel = (w.z >= 0.5) & (w.z <= A - 0.5)
            l2 = np.sqrt(np.trapezoid(d**2, w.z) / A)
            rows.append((np.abs(d[sel]).max(), l2, abs(d[0]), abs(w.pbar - ref.pbar)))
        rows = np.array(rows)
        rates = np.log2(rows[:-1] / np.where(rows[1:] > 0, rows[1:], np.nan))
        if comm.rank == 0:
            print(f"\n{contact}: errors vs nx = {n_ref} (interior max | L2 wall | corner | p̄)")
            for n, r in zip(ns, rows, strict=True):
                print(f"  nx {n:4d}  " + "  ".join(f"{x:.3e}" for x in r))
            for n, r in zip(ns[1:], rates, strict=True):
                print(f"  rate to {n:4d}  " + "  ".join(f"{x:6.2f}" for x in r))


def _plot(path, rows, profiles, k):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    for A, (bi, uni) in profiles.items():
        if A not in (1.0, 4.0, 16.0):
            continue
        s = KAPPA * bi.theta_bar
        (line,) = ax[0].plot(bi.z, bi.P / s, label=f"bilateral H/L = {A:g}")
        ax[0].plot(uni.z, uni.P / s, "--", color=line.get_color(), label=f"unilateral H/L = {A:g}")
    ax[0].set_xlim(0, 3)
    ax[0].axhline(1.0, color="k", lw=0.5)
    ax[0].axhline(0.0, color="k", lw=0.5)
    ax[0].set_xlabel("distance from the end z/L")
    ax[0].set_ylabel("P(z) / (κ θ̄)")
    ax[0].legend(fontsize=7)
    ax[0].set_title(f"wall pressure near an end, θ = cosh({k:g}x)/cosh({k:g})", fontsize=9)
    A = np.array([r["H/L"] for r in rows])
    ax[1].semilogx(A, [r["pbar_bi"] for r in rows], "o-", label="p̄ bilateral (= κ θ̄)")
    ax[1].semilogx(A, [r["pbar_uni"] for r in rows], "s-", label="p̄ unilateral")
    ax[1].semilogx(A, [r["P_mid_bi"] for r in rows], "^-", label="P(H/2) bilateral")
    ax[1].semilogx(A, [r["pbar_constrained_over_eq9"] / KAPPA for r in rows], "x:",
                   label="p̄ constrained (= θ̄, eq. 9)")  # fmt: skip
    ax[1].set_xlabel("H/L")
    ax[1].set_ylabel("/ (κ θ̄)")
    ax[1].legend(fontsize=7)
    ax[1].set_title("means and interior against H/L (κ = (1−2ν)/(1−ν))", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
