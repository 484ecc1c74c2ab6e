"""Figs. 3, 4, 5a, 5b of section 5 (PNG + CSV) into results/stability.

    python demos/stability_figures.py [--out DIR] [--m0 0.14] [--Bi-min 1] [--Bi-max 10]

The analysis is a few seconds of scalar work: under mpirun, rank 0 does it and writes.
"""

import argparse
import sys
import time

from mpi4py import MPI

from fe_frog.analysis.stability_figures import make_figures


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/stability", help="output folder")
    ap.add_argument("--m0", type=float, default=0.14, help="m0 of the Bi sweep")
    ap.add_argument("--Bi-min", type=float, default=1.0)
    ap.add_argument("--Bi-max", type=float, default=10.0)
    ap.add_argument("--n-Bi", type=int, default=181, help="number of Bi values")
    args = ap.parse_args(argv)
    if MPI.COMM_WORLD.rank != 0:
        return 0
    t0 = time.perf_counter()
    paths = make_figures(args.out, m0=args.m0, Bi_range=(args.Bi_min, args.Bi_max),
                         n_Bi=args.n_Bi)
    for name, path in sorted(paths.items()):
        print(f"{name:16s} {path}")
    print(f"({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
