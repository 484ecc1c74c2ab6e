"""What a sweep costs beyond its numerics: per-point overhead against the point's own solve.

    python benchmarks/sweep_overhead.py [--quick] [--points N] [--tau-end T]

A sweep of N points over eps1 in [450, 900] (case 4) with model = "auto" (the planner's
choice for a series-only point), run serially into a fresh directory: every point's
model set-up, diagnosis, the atomic write of its result (which resume depends on) and
the table. The solve of each point is timed separately, in the same run, by integrating
the same planned scenes directly (``model.evolve``), so

    overhead per point = (sweep wall time − Σ solve) / N.

Target (the speed issue): below 10 % of the solve for points of about 50 ms of solve.
Tables go to results/benchmarks/sweep_overhead.{md,json}.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    from mpi4py import MPI

    from fe_frog.run import make_model
    from fe_frog.studies.sweep import run_sweep, sweep_from_dict

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="40 points")
    ap.add_argument("--points", type=int, default=400)
    ap.add_argument("--tau-end", type=float, default=40.0, help="tau_end of every point")
    args = ap.parse_args()
    n = 40 if args.quick else args.points
    eps = [450.0 + 450.0 * k / max(n - 1, 1) for k in range(n)]
    spec = sweep_from_dict({"sweep": {"model": "auto", "tau_end": args.tau_end,
                                      "points": [{"eps1": e} for e in eps]}},
                           source="benchmark")  # fmt: skip
    comm = MPI.COMM_WORLD
    # the solves alone: the same planned scenes, integrated directly
    t_solve = 0.0
    for pt in spec.points:
        model = make_model(MPI.COMM_SELF, pt.scene)
        t0 = time.perf_counter()
        for _ in model.evolve(tau_end=pt.scene["tau_end"]):
            pass
        t_solve += time.perf_counter() - t0
        model.destroy()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run_sweep(comm, spec, Path(tmp) / "sw", progress=False)
        t_sweep = time.perf_counter() - t0
    solve = t_solve / n
    over = (t_sweep - t_solve) / n
    choice = spec.points[0].planned
    rows = {
        "points": n, "planned": choice, "completed": res["completed"],
        "sweep_wall_s": t_sweep, "solve_per_point_s": solve, "overhead_per_point_s": over,
        "overhead_fraction": over / solve,
    }  # fmt: skip
    text = "\n".join([
        "| points | planned choice | solve / point [ms] | overhead / point [ms] "
        "| overhead / solve |",
        "|---|---|---|---|---|",
        f"| {n} | {choice} | {1e3 * solve:.1f} | {1e3 * over:.1f} | {over / solve:.2f} |",
    ])  # fmt: skip
    out = ROOT / "results" / "benchmarks"
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep_overhead.md").write_text(text + "\n")
    (out / "sweep_overhead.json").write_text(json.dumps(rows, indent=1, default=str))
    print(text)
    print(f"overhead {100 * over / solve:.0f} % of the solve per point (target < 10 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
