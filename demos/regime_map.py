"""Regime map from rest over (Bi, eps1), with the exact and cubic critical curves of Fig. 4.

    python demos/regime_map.py [--out DIR] [--quick] [--tau-end 150]
    mpirun -n 2 python demos/regime_map.py --quick

Writes regime_map.png, regime_map.csv, critical_curves.csv and the sweep (resumable:
run it again to finish a killed map) into DIR (default results/regime_map).
"""

import argparse
import sys
import time

from mpi4py import MPI

from fe_frog.studies.bifurcation import regime_map


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/regime_map", help="output folder")
    ap.add_argument("--quick", action="store_true", help="5 x 5 grid, tau = 60")
    ap.add_argument("--tau-end", type=float, default=None, help="duration of each run")
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    t0 = time.perf_counter()
    res = regime_map(args.out, comm=comm, quick=args.quick, tau_end=args.tau_end,
                     progress=None)
    if comm.rank == 0:
        for name, path in sorted(res["paths"].items()):
            print(f"{name:20s} {path}")
        print(f"({time.perf_counter() - t0:.1f} s on {comm.size} rank(s))")
    return 0


if __name__ == "__main__":
    sys.exit(main())
