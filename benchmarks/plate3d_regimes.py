"""The case-4 regime of the unilateral 3-D plate against W/L and H/L (coarse meshes).

    python benchmarks/plate3d_regimes.py [--cells 4] [--ratios 1 2 4 8] [--tau-end 40]
                                         [--sides free] [--ends free]
                                         [--out results/benchmarks/plate3d_regimes]

The paper's case 4 (ε1 = 800, m0 = 0.14, Bi = 5, from rest) on the unilateral box with the
given faces, hexahedra with ``cells`` across the thickness and the same cell size along
y and z, one ``fe-frog run`` per (W/L, H/L) (series only). Writes ``plate3d_regimes.csv``:
the regime of the run's diagnosis (the tail of the run), the period if any, mean ż and p̄
over the tail, and p̄/κ, the mean pressure in the units of the κ-scaled 1-D model
(P* → κ P*, docs/plate3d.md §3; its case-4 stationary state is p = 6.016 for every face
free, 4.755 with one pair free).
"""

import argparse
import json
import sys
import time
from pathlib import Path

from fe_frog.output.series import write_records

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    from fe_frog.config.scene import Scene
    from fe_frog.fem._dolfinx import MPI
    from fe_frog.models.plate3d.elasticity3d import kappa3
    from fe_frog.run import run_scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=4)
    ap.add_argument("--ratios", type=float, nargs="+", default=[1.0, 2.0, 4.0, 8.0])
    ap.add_argument("--tau-end", type=float, default=40.0)
    ap.add_argument("--sides", default="free", choices=["free", "constrained"])
    ap.add_argument("--ends", default="free", choices=["free", "constrained"])
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks" / "plate3d_regimes"))
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    out = Path(args.out)
    h = 2.0 / args.cells
    rows = []
    for Wa in args.ratios:
        for A in args.ratios:
            scene = Scene.from_dict({
                "model": "plate3d", "contact": "unilateral", "plate_mesh": "structured",
                "cells": args.cells, "mesh_ny": max(1, round(Wa / h)),
                "mesh_nz": max(1, round(A / h)), "width_aspect": Wa, "aspect": A,
                "sides": args.sides, "ends": args.ends, "tau_end": args.tau_end,
                "outputs": ["series"], "fields": False, "plots": False, "checkpoint": False,
                "error_estimate": False,
            })  # fmt: skip
            t0 = time.perf_counter()
            s = run_scene(comm, scene, out / f"W{Wa:g}_H{A:g}", progress=False)
            d = s.get("diagnostics", {})
            k = kappa3(scene.params.nu1, args.sides, args.ends)
            row = {"W_over_L": Wa, "H_over_L": A, "regime": d.get("regime"),
                   "period": d.get("period"), "zdot_mean": d.get("zdot_mean"),
                   "p_mean": d.get("p_mean"), "kappa": k,
                   "p_mean_over_kappa": (d.get("p_mean") or float("nan")) / k,
                   "seconds": time.perf_counter() - t0}  # fmt: skip
            rows.append(row)
            if comm.rank == 0:
                print(json.dumps(row), flush=True)
    if comm.rank == 0:
        write_records(out / "plate3d_regimes.csv", rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
