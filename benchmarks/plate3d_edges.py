"""Edge and corner wall pressures of the 3-D plate under mesh refinement (docs/plate3d.md §5).

    python benchmarks/plate3d_edges.py [--contact bilateral|unilateral] [--n 4 8 16 32]
                                       [--csv results/benchmarks/plate3d_edges.csv]

A wall-heated θ = cosh(5x)/cosh(5), every face free, W/L = H/L = 2, nested hexahedral
boxes with n cells along each side; prints (and writes as CSV) p̄/(κθ̄) and the right
wall's P/(κθ̄) at the centre (y, z) = (1, 1), the side mid-edge (0, 1) and the corner
(0, 0), and the fraction of open wall nodes. n = 32 takes about a minute per active set
(MUMPS, 1.1e5 dofs).
"""

import argparse
import sys
import time
from pathlib import Path

from fe_frog.output.series import write_records


def main(argv=None) -> int:
    import numpy as np

    from fe_frog.fem._dolfinx import MPI
    from fe_frog.models.plate3d.mesh import structured_box
    from fe_frog.models.plate3d.static import StaticBox

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--contact", default="bilateral", choices=["bilateral", "unilateral"])
    ap.add_argument("--n", type=int, nargs="+", default=[4, 8, 16, 32])
    ap.add_argument("--csv", default=None)
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    A = Wa = 2.0
    kappa = 1.0 - 2.0 * 0.3
    rows = []
    for n in args.n:
        t0 = time.perf_counter()
        msh, ft = structured_box(comm, A, Wa, n, n, n)
        sb = StaticBox(msh, ft, A, Wa, contact=args.contact)
        w = sb.solve(lambda x: np.cosh(5.0 * x[0]) / np.cosh(5.0))
        r = w.wall < 0
        y, z, P = w.y[r], w.z[r], w.P[r] / (kappa * w.theta_bar)

        def at(yy, zz, y=y, z=z, P=P):
            return float(P[np.argmin((y - yy) ** 2 + (z - zz) ** 2)])

        pbar = w.pbar / (kappa * w.theta_bar)
        row = {"n": n, "contact": args.contact, "pbar_over_kappa_theta": pbar,
               "P_centre": at(1.0, 1.0), "P_mid_edge": at(0.0, 1.0), "P_corner": at(0.0, 0.0),
               "open_fraction": float(np.mean(w.gap[r] > 0)),
               "seconds": time.perf_counter() - t0}  # fmt: skip
        rows.append(row)
        if comm.rank == 0:
            print(", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}"
                            for k, v in row.items()), flush=True)  # fmt: skip
        sb.destroy()
    if args.csv and comm.rank == 0:
        Path(args.csv).parent.mkdir(parents=True, exist_ok=True)
        write_records(args.csv, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
