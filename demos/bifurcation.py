"""Bifurcation diagram of case 4 in eps1: hysteresis, unstable cycles, fold of cycles.

    python demos/bifurcation.py [--out DIR] [--quick] [--recompute]
    mpirun -n 2 python demos/bifurcation.py

Time-stepping continuation upward and downward in eps1 (resumable sweep), periodic
orbits by shooting with Floquet multipliers, the stationary branch and the linear
period of eq. (41). Writes bifurcation.png, continuation.csv, orbits.csv,
stationary.csv, bifurcation.json into DIR (default results/bifurcation).
"""

import argparse
import json
import sys
import time

from mpi4py import MPI

from fe_frog.studies.bifurcation import bifurcation_diagram


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/bifurcation", help="output folder")
    ap.add_argument("--quick", action="store_true", help="coarse and fast (a preview)")
    ap.add_argument("--recompute", action="store_true", help="recompute the cached orbits")
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    t0 = time.perf_counter()
    res = bifurcation_diagram(args.out, comm=comm, quick=args.quick, recompute=args.recompute,
                              progress=None)
    if comm.rank == 0:
        s = res["summary"]
        print(f"Hopf eps_tilde = {s['eps_tilde']:.3f} (T = {s['period_hopf']:.4f})")
        print("fold of cycles:", json.dumps({k: v for k, v in (s["fold"] or {}).items()
                                             if not isinstance(v, dict)}))
        print("hysteresis edges:", json.dumps(s["edges"]))
        for name, path in sorted(res["paths"].items()):
            print(f"{name:20s} {path}")
        print(f"({time.perf_counter() - t0:.1f} s on {comm.size} rank(s))")
    return 0


if __name__ == "__main__":
    sys.exit(main())
