"""Where the solve time of the cheapest runs at 1e-3 goes, against the SciPy baseline.

The target: the best reduced model solves in 0.05× the time of the SciPy method-of-
lines baseline at equal accuracy. This profile shows what bounds it: for each run (the
cheapest configurations meeting 1e-3 in period, max ż and max p, from
``benchmarks/accuracy_vs_cost.py``) it times the loop without a profiler, then splits a
cProfile of the same loop by component (own time of the functions in each module group),
and prints the time per implicit stage next to what 0.05× of the baseline would allow,
with the baseline timed in the same run::

    python benchmarks/profile_reduced.py [--scene case4] [--repeats 5]
"""

from __future__ import annotations

import argparse
import cProfile
import math
import pstats
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import accuracy_vs_cost as avc  # noqa: E402

#: the cheapest runs at 1e-3 on case 4 (results/benchmarks/accuracy_vs_cost.md)
RUNS = {
    "baseline MOL N=24 rtol=1e-4": {"model": "baseline", "N": 24, "rtol": 1e-4},
    "modal M=4 sdirk2 dt=0.125": {"model": "modal", "modes": 4, "scheme": "sdirk2",
                                  "dt": 0.125},
    "lumped sdirk2 dt=0.125": {"model": "lumped", "scheme": "sdirk2", "dt": 0.125},
    "modal M=4 sdirk2 dt=0.125 compiled": {"model": "modal", "modes": 4, "scheme": "sdirk2",
                                           "dt": 0.125, "engine": "compiled"},
    "FE P2 4c sdirk2 dt=0.125": {"model": "fe", "degree": 2, "cells": 4, "scheme": "sdirk2",
                                 "dt": 0.125},
}  # fmt: skip
#: module path fragments -> component
GROUPS = (
    ("fe_frog/engine/", "coupler (stages, steps, guards)"),
    ("fe_frog/physics/body.py", "body (14): Newton on ż"),
    ("fe_frog/physics/friction.py", "friction law (43)/(44)"),
    ("fe_frog/models/compiled.py", "compiled loop: its Python wrapper (StepInfo rows)"),
    ("fe_frog/models/fe/", "heat: FE backend"),
    ("fe_frog/models/", "heat: reduced backend"),
    ("fe_frog/fem/heat.py", "heat: FE backend"),
    ("fe_frog/fem/linalg.py", "heat: FE backend"),
    ("petsc4py", "heat: FE backend"),
    ("numpy", "numpy"),
    ("scipy", "scipy"),
)


def component(filename: str) -> str:
    """The component a function's file belongs to."""
    for frag, name in GROUPS:
        if frag in filename:
            return name
    if filename.startswith("~") or filename.startswith("<"):
        return "built-ins and C methods (abs, max, PETSc calls)"
    return "other"


def profile_run(scene_name: str, cfg: dict, repeats: int) -> dict:
    """Solve time (min of repeats, no profiler) and the profile split by component."""
    best = math.inf
    for _ in range(repeats):
        r = avc.run_config(scene_name, cfg)
        best = min(best, r["solve_s"])
    out = {"solve_s": best, "steps": r.get("steps"), "shares": {}}
    if cfg["model"] == "baseline":
        return out
    from mpi4py import MPI

    from fe_frog.models import make_coupler

    model = make_coupler(MPI.COMM_SELF, avc.make_scene(scene_name, cfg))  # set-up: not profiled
    prof = cProfile.Profile()
    prof.enable()
    for _info in model.evolve():
        pass
    prof.disable()
    st = pstats.Stats(prof)
    total = 0.0
    shares: dict[str, float] = {}
    for (filename, _line, _fn), (_cc, _nc, tottime, _ct, _callers) in st.stats.items():
        shares[component(filename)] = shares.get(component(filename), 0.0) + tottime
        total += tottime
    out["shares"] = {k: v / total for k, v in sorted(shares.items(), key=lambda kv: -kv[1])}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="case4", choices=list(avc.SCENES))
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    res = {name: profile_run(args.scene, cfg, args.repeats) for name, cfg in RUNS.items()}
    base = res[next(iter(RUNS))]["solve_s"]
    print(f"scene {args.scene}; solve times: min of {args.repeats}, without the profiler")
    print(f"{'run':48s} {'solve [s]':>10s} {'ratio':>7s} {'steps':>6s} {'us/stage':>9s}")
    for name, r in res.items():
        stages = 2 * r["steps"] if r["steps"] and "sdirk2" in name else None
        per = f"{1e6 * r['solve_s'] / stages:9.1f}" if stages else f"{'':9s}"
        print(f"{name:48s} {r['solve_s']:10.4f} {r['solve_s'] / base:7.2f} "
              f"{r['steps'] or '':>6} {per}")  # fmt: skip
    modal = res["modal M=4 sdirk2 dt=0.125"]
    allowed = 1e6 * 0.05 * base / (2 * modal["steps"])
    print(f"\n0.05x the baseline allows {allowed:.1f} us per stage at the modal run's "
          f"{modal['steps']} steps")
    for name, r in res.items():
        if not r["shares"]:
            continue
        print(f"\n{name}: own time by component (cProfile)")
        for comp, share in r["shares"].items():
            print(f"  {comp:48s} {100 * share:5.1f} %")


if __name__ == "__main__":
    main()
