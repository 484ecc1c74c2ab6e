"""The ``elastic_solver = "auto"`` rule on whole 3-D runs: MUMPS, CG + GAMG and the rule.

    python benchmarks/plate3d_auto_rule.py [--cells 28] [--quick] [--scenes transient long]
        [--vary elastic|heat] [--out results/benchmarks/plate3d_auto_rule]

Two runs of the paper's case 4 on a structured hexahedral box W = H = 2 L (``cells`` cells
each way, 3 (cells + 1)^3 elastic dofs), each with ``elastic_solver`` = ``mumps``,
``cg-gamg`` and ``auto`` (fe_frog/core/solver_costs.py), timed in the same process one
after the other (``--vary heat``: ``heat_solver`` = ``mumps`` and ``auto`` instead, the
elasticity on its ``auto``):

* **transient**: unilateral walls, every face free, from rest, τ ≤ 0.3 with dt = 0.01: the
  edges lift off and the contact set changes, so operators live a few solves each;
* **long**: bilateral walls (one operator for the whole run), τ ≤ 2 with dt = 0.01;
* **settle** (``--scenes settle``): the transient run on to τ = 2, where the contact set
  settles and its last operator serves hundreds of solves (the rule's switch);
* **adaptive** (``--scenes adaptive``): the transient run with adaptive steps (SDIRK2,
  the default ``rtol``) to τ = 2: a new heat operator for every new step size.

The rule starts every operator on CG + GAMG and factorizes it with MUMPS after
``switch_after`` solves on it. Printed per run: the wall time, the elastic solve time
(KSPSolve only) and the operators built and switched; per scene, each solver's time over
the better fixed solver's (the rule's bound: at most 2× plus a GAMG set-up per operator)
and the largest difference of p against the MUMPS run (the solvers agree to CG's
``ksp_rtol``). CSV and JSON under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import dolfinx_solver  # noqa: F401  (before dolfinx / petsc4py)
from mpi4py import MPI

import numpy as np

from fe_frog.config.scene import Scene
from fe_frog.output.series import write_records
from fe_frog.run import make_model

ROOT = Path(__file__).resolve().parents[1]
SOLVERS = {"elastic": ("mumps", "cg-gamg", "auto"), "heat": ("mumps", "auto")}


def scene(name: str, cells: int, solver: str, quick: bool, vary: str = "elastic") -> Scene:
    """The scene ``name`` (``transient`` or ``long``) on the box with ``cells`` cells."""
    base = {
        "model": "plate3d", "plate_mesh": "structured", "cells": cells, "mesh_ny": cells,
        "mesh_nz": cells, "aspect": 2.0, "width_aspect": 2.0, "outputs": ["series"],
        "fields": False, "dt": 0.01, f"{vary}_solver": solver,
    }  # fmt: skip
    if name == "adaptive":
        base.update(contact="unilateral", adaptive=True, scheme="sdirk2",
                    tau_end=0.3 if quick else 2.0)
    elif name == "transient":
        base.update(contact="unilateral", tau_end=0.1 if quick else 0.3)
    elif name == "settle":
        base.update(contact="unilateral", tau_end=0.3 if quick else 2.0)
    else:
        base.update(contact="bilateral", tau_end=0.3 if quick else 2.0)
    return Scene.from_dict(base)


def run_one(name: str, cells: int, solver: str, quick: bool, vary: str = "elastic",
            tau_end: float | None = None) -> dict:  # fmt: skip
    """One timed run; its p series and the elasticity's and heat's counters."""
    t0 = time.perf_counter()
    sc = scene(name, cells, solver, quick, vary)
    m = make_model(MPI.COMM_WORLD, sc if tau_end is None else sc.replace(tau_end=tau_end))
    steps = [(r.p, r.milestone) for r in m.evolve()]
    p = np.array([q for q, _ in steps])
    p_out = np.array([q for q, hit in steps if hit])  # the output times: hit by every run
    wall = time.perf_counter() - t0
    el, d, heat = m.fe.el, m.fe.describe(), m.fe.heat
    return {
        "scene": name, "vary": vary, "solver": solver, "dofs": d["dofs_elastic"],
        "wall_s": wall, "steps": len(steps), "heat_solve_s": heat.solve_time,
        "heat_solves": heat.solves, "heat_operators": json.dumps(dict(heat.kinds)),
        "elastic_solve_s": el.solve_time, "elastic_solves": el.solves,
        "operators": el.builds, "switched": el.switched,
        "switch_after": d["elastic_solver_rule"]["switch_after"],
        "why": d["elastic_solver_rule"]["why"], "p": p if vary == "elastic" else p_out,
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=28, help="cells per side (28: 73 167 dofs)")
    ap.add_argument("--quick", action="store_true", help="short runs (a smoke run)")
    ap.add_argument("--scenes", nargs="+", default=["transient", "long"],
                    choices=["transient", "long", "settle", "adaptive"])  # fmt: skip
    ap.add_argument("--tau-end", type=float, default=None, help="override every scene's tau_end")
    ap.add_argument("--vary", choices=list(SOLVERS), default="elastic",
                    help="the solver key compared (the other one on auto)")
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks" / "plate3d_auto_rule"))
    a = ap.parse_args()
    rank0 = MPI.COMM_WORLD.rank == 0
    rows = []
    for name in a.scenes:
        runs = [run_one(name, a.cells, s, a.quick, a.vary, a.tau_end) for s in SOLVERS[a.vary]]
        best = min(r["wall_s"] for r in runs if r["solver"] != "auto")
        for r in runs:
            r["over_best_fixed"] = r["wall_s"] / best
            r["max_dp_vs_mumps"] = float(np.max(np.abs(r["p"] - runs[0]["p"])))
            r["p_max"] = float(np.max(np.abs(runs[0]["p"])))
            rows.append({k: v for k, v in r.items() if k != "p"})
    if not rank0:
        return
    print(f"elastic dofs {rows[0]['dofs']:,}; ranks {MPI.COMM_WORLD.size}")
    print(f"the elastic rule at this size: {rows[-1]['why']}")
    hdr = ("scene", f"{a.vary}_solver", "wall [s]", "steps", "elastic KSPSolve [s]", "solves",
           "operators", "switched", "heat KSPSolve [s]", "heat solves", "heat operators",
           "/ best fixed", "max |dp| / max p")  # fmt: skip
    print(" | ".join(hdr))
    for r in rows:
        print(f"{r['scene']} | {r['solver']} | {r['wall_s']:.1f} | {r['steps']} | "
              f"{r['elastic_solve_s']:.1f} | {r['elastic_solves']} | {r['operators']} | "
              f"{r['switched']} | {r['heat_solve_s']:.1f} | {r['heat_solves']} | "
              f"{r['heat_operators']} | {r['over_best_fixed']:.2f} | "
              f"{r['max_dp_vs_mumps'] / r['p_max']:.1e}")  # fmt: skip
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    write_records(out / "runs.csv", rows)
    (out / "runs.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
