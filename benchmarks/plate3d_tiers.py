"""Which tier a plate needs: the unilateral 3-D plate's p̄/(κθ̄) and lift-off against W/L, H/L.

    python benchmarks/plate3d_tiers.py [--nx 4] [--ratios 1 2 4 8 20]
                                       [--out results/benchmarks]

For a wall-heated θ = cosh(5x)/cosh(5) (the transient's shape), every face free
(κ = 1 − 2ν), it solves the static unilateral contact of

* the 3-D box (hexahedra, ``nx`` cells across the thickness, the same cell size along y, z),
* the 2-D generalized plane strain cross-section (the W → ∞ limit at mid-width),
* the 2-D plane-strain cross-section with free ends (the sides-held limit, κ2 = (1 − 2ν)/(1 − ν)),

on the same x-z resolution, and writes ``plate3d_tiers.csv`` (one row per (W/L, H/L):
p̄/(κθ̄) of each tier and the open (lifted-off) fraction of the wall area) and
``plate3d_tiers.png``. With bilateral walls all three ratios are exactly 1 (their own κ),
so every departure from 1 here is the unilateral lift-off at the edges. The resolution is
coarse (the lift-off zone is a few cells); the numbers are trends, not converged values.
Only the static state is computed: the case-4 regime of the transient is not part of it.
"""

import argparse
import sys
import time
from pathlib import Path

from fe_frog.output.series import write_records

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    import numpy as np

    from fe_frog.fem._dolfinx import MPI
    from fe_frog.models.plate2d.mesh import structured_plate
    from fe_frog.models.plate2d.static import StaticPlate
    from fe_frog.models.plate3d.mesh import structured_box
    from fe_frog.models.plate3d.static import StaticBox

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nx", type=int, default=4, help="cells across the thickness")
    ap.add_argument("--ratios", type=float, nargs="+", default=[1.0, 2.0, 4.0, 8.0, 20.0])
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks"))
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    nu = 0.3
    k3, k2 = 1.0 - 2.0 * nu, (1.0 - 2.0 * nu) / (1.0 - nu)

    def theta(x):
        return np.cosh(5.0 * x[0]) / np.cosh(5.0)

    h = 2.0 / args.nx
    rows = []
    for A in args.ratios:
        nz = max(1, round(A / h))
        sp = StaticPlate(*structured_plate(comm, A, args.nx, nz), A, nu=nu, ends="free",
                         contact="unilateral", plane="generalized")  # fmt: skip
        gps = sp.solve(theta)
        sp.destroy()
        sp = StaticPlate(*structured_plate(comm, A, args.nx, nz), A, nu=nu, ends="free",
                         contact="unilateral")  # fmt: skip
        ps = sp.solve(theta)
        sp.destroy()
        for Wa in args.ratios:
            t0 = time.perf_counter()
            ny = max(1, round(Wa / h))
            msh, ft = structured_box(comm, A, Wa, args.nx, ny, nz)
            sb = StaticBox(msh, ft, A, Wa, nu=nu, contact="unilateral")
            w = sb.solve(theta)
            m = sb.heat.b.array_r[sb.el.wall]
            st = sb.el.solve(sb.theta.x.petsc_vec)[1]
            open_area = comm.allreduce(float(np.sum(m * (st.pen < 0.0))))
            sb.destroy()
            row = {"W_over_L": Wa, "H_over_L": A, "nx": args.nx, "ny": ny, "nz": nz,
                   "pbar_3d_over_kappa3": w.pbar / (k3 * w.theta_bar),
                   "pbar_gps_over_kappa3": gps.pbar / (k3 * gps.theta_bar),
                   "pbar_ps_over_kappa2": ps.pbar / (k2 * ps.theta_bar),
                   "open_fraction_3d": open_area / (2.0 * A * Wa),
                   "seconds": time.perf_counter() - t0}  # fmt: skip
            rows.append(row)
            if comm.rank == 0:
                print(", ".join(f"{k} = {v:.5g}" for k, v in row.items()), flush=True)
    if comm.rank == 0:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_records(out / "plate3d_tiers.csv", rows)
        from fe_frog.output.plotting import new_figure

        fig = new_figure(figsize=(10, 4.2))
        ax = fig.subplots(1, 2)
        for A in args.ratios:
            sel = [r for r in rows if r["H_over_L"] == A]
            Ws = [r["W_over_L"] for r in sel]
            ax[0].semilogx(Ws, [r["pbar_3d_over_kappa3"] for r in sel], "o-", label=f"H/L = {A:g}")
            ax[0].axhline(sel[0]["pbar_gps_over_kappa3"], ls=":", lw=0.8, color="k")
            ax[1].semilogx(Ws, [r["open_fraction_3d"] for r in sel], "o-", label=f"H/L = {A:g}")
        ax[0].set_xlabel("W/L")
        ax[0].set_ylabel("p̄ / ((1 − 2ν) θ̄), unilateral")
        ax[0].set_title("3-D (dotted: generalized plane strain at each H/L)", fontsize=8)
        ax[1].set_xlabel("W/L")
        ax[1].set_ylabel("lifted-off fraction of the wall area")
        ax[0].legend(fontsize=7)
        fig.suptitle(f"wall-heated θ, every face free, nx = {args.nx} (trends)", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "plate3d_tiers.png", dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main())
