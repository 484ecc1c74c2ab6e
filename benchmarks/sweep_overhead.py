"""What a sweep costs beyond its numerics: per-point overhead against the point's own solve.

    python benchmarks/sweep_overhead.py [--quick] [--points N] [--tau-end T [T ...]]
                                        [--repeat R] [--before DIR]

A sweep of N points over eps1 in [450, 900] (case 4) with model = "auto" (the planner's
choice for a series-only point), run serially into a fresh directory, as ``fe-frog sweep``
runs it: the sweep built from its table (every point's scene validated and planned),
every point's model set-up, its steps, diagnosis and the atomic write of its result
(which resume depends on), and the table. The solve of each point is timed separately,
in the same process, by integrating the same planned scenes directly, the cheapest way
the code offers (a compiled model's ``evolve_blocks``: the steps as arrays, no Python
object per step), so

    overhead per point = (sweep wall time, spec included − Σ solve) / N.

"of which C" is the time inside the compiled kernel calls alone (the rest of the solve is
the Python around each call, one per output milestone).

With ``--before DIR`` (a checkout of an earlier commit, ``git worktree add DIR COMMIT``)
the same measurement runs on that code too, in its own interpreter, alternating with
this tree's, for a before/after table from one run (the least of ``--repeat``).

Times are the CPU time of the measuring process (every part runs in its one thread), so
that other jobs on the machine disturb them least; the wall times are printed beside.

Target (the speed issue): below 10 % of the solve for points of about 50 ms of solve.
Tables go to results/benchmarks/sweep_overhead.{md,json}.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _sweep_dict(n: int, tau_end: float) -> dict:
    eps = [450.0 + 450.0 * k / max(n - 1, 1) for k in range(n)]
    return {"sweep": {"model": "auto", "tau_end": tau_end, "points": [{"eps1": e} for e in eps]}}


def _now() -> tuple[float, float]:
    """(wall, CPU time of this process): the CPU time is what other jobs on the machine
    change least (every part here runs in this one thread)."""
    return time.perf_counter(), time.process_time()


def _since(t0: tuple[float, float]) -> tuple[float, float]:
    t1 = _now()
    return t1[0] - t0[0], t1[1] - t0[1]


def measure(n: int, tau_end: float) -> dict:
    """One measurement with the code on ``sys.path`` (the worker's side)."""
    from mpi4py import MPI

    from fe_frog.run import make_model
    from fe_frog.studies.sweep import run_sweep, sweep_from_dict

    comm = MPI.COMM_SELF
    table = _sweep_dict(n, tau_end)
    with tempfile.TemporaryDirectory() as tmp:  # warm: JIT, the C loop, imports
        warm = _sweep_dict(1, tau_end)
        run_sweep(comm, sweep_from_dict(warm, source="warm"), Path(tmp) / "w", progress=False)
    spec = sweep_from_dict(table, source="benchmark")
    solve, kernel = [0.0, 0.0], [0.0, 0.0]
    for pt in spec.points:  # the solves alone: the same planned scenes, integrated directly
        model = make_model(comm, pt.scene)
        if hasattr(model, "_kernel"):  # time the kernel calls themselves
            make_call = model._kernel

            def _timed_kernel(*a, make_call=make_call):
                run = make_call(*a)

                def call():
                    t0 = _now()
                    status = run()
                    for k, dt in enumerate(_since(t0)):
                        kernel[k] += dt
                    return status

                return call

            model._kernel = _timed_kernel
        t0 = _now()
        steps = (model.evolve_blocks(pt.scene["tau_end"]) if hasattr(model, "evolve_blocks")
                 else model.evolve(tau_end=pt.scene["tau_end"]))  # fmt: skip
        for _ in steps:
            pass
        for k, dt in enumerate(_since(t0)):
            solve[k] += dt
        model.destroy()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = _now()
        spec = sweep_from_dict(table, source="benchmark")
        res = run_sweep(comm, spec, Path(tmp) / "sw", progress=False)
        sweep = _since(t0)
    return {"points": n, "tau_end": tau_end, "planned": spec.points[0].planned,
            "completed": res["completed"], "sweep_s": sweep[0], "solve_s": solve[0],
            "kernel_s": kernel[0], "sweep_cpu_s": sweep[1], "solve_cpu_s": solve[1],
            "kernel_cpu_s": kernel[1]}  # fmt: skip


def _worker(tree: Path, n: int, tau_end: float) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    env.update(PYTHONPATH=str(tree), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    code = (
        f"import json, sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); "
        f"import sweep_overhead as b; print(json.dumps(b.measure({n}, {tau_end!r})))"
    )
    res = subprocess.run([sys.executable, "-W", "ignore", "-c", code], cwd=tree, env=env,
                         capture_output=True, text=True)  # fmt: skip
    if res.returncode != 0:
        raise RuntimeError(f"measurement in {tree} failed:\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="40 points, one repetition")
    ap.add_argument("--points", type=int, default=400)
    ap.add_argument(
        "--tau-end",
        type=float,
        nargs="+",
        default=[160.0],
        help="tau_end of every point (several: one row each)",
    )
    ap.add_argument("--repeat", type=int, default=1, help="repetitions (the least is kept)")
    ap.add_argument("--before", help="checkout of an earlier commit to compare with")
    args = ap.parse_args()
    n = 40 if args.quick else args.points
    rep = 1 if args.quick else args.repeat
    trees = [("this tree", ROOT)]
    if args.before:
        trees.append((f"before ({args.before})", Path(args.before).resolve()))
    runs: dict = {}
    for tau_end in args.tau_end:
        for _ in range(rep):  # alternate the trees: a load on the machine hits both
            for name, tree in trees:
                runs.setdefault((name, tau_end), []).append(_worker(tree, n, tau_end))
    rows = []
    keys = ("sweep_s", "solve_s", "kernel_s", "sweep_cpu_s", "solve_cpu_s", "kernel_cpu_s")
    for (name, tau_end), ms in runs.items():
        best = {k: min(m[k] for m in ms) / n for k in keys}  # per point, the least disturbed
        over = best["sweep_cpu_s"] - best["solve_cpu_s"]
        rows.append({"code": name, "tau_end": tau_end, "points": n, "planned": ms[0]["planned"],
                     "completed": ms[0]["completed"], "repeat": len(ms),
                     **{f"{k[:-2]}_per_point_s": v for k, v in best.items()},
                     "overhead_per_point_cpu_s": over,
                     "overhead_fraction": over / best["solve_cpu_s"],
                     "overhead_fraction_of_kernel": (best["sweep_cpu_s"] - best["kernel_cpu_s"])
                     / best["kernel_cpu_s"]})  # fmt: skip
    lines = [
        f"planned choice: {rows[0]['planned']}",
        "",
        "CPU time of the process per point (wall time in brackets), least of the repetitions:",
        "",
        "| code | tau_end | points | solve [ms] | of which C [ms] | sweep [ms] "
        "| overhead [ms] | overhead / solve | (sweep − C) / C |",
        "|---|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip

    def ms_(r: dict, k: str) -> str:
        return f"{1e3 * r[k + '_cpu_per_point_s']:.1f} ({1e3 * r[k + '_per_point_s']:.1f})"

    for r in rows:
        lines.append(
            f"| {r['code']} | {r['tau_end']:g} | {r['points']} | {ms_(r, 'solve')} | "
            f"{ms_(r, 'kernel')} | {ms_(r, 'sweep')} | "
            f"{1e3 * r['overhead_per_point_cpu_s']:.1f} | {r['overhead_fraction']:.3f} | "
            f"{r['overhead_fraction_of_kernel']:.3f} |"
        )
    text = "\n".join(lines)
    out = ROOT / "results" / "benchmarks"
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep_overhead.md").write_text(text + "\n")
    (out / "sweep_overhead.json").write_text(json.dumps(rows, indent=1, default=str))
    print(text)
    for r in rows:
        pct = 100 * r["overhead_fraction"]
        print(
            f"{r['code']}, tau_end = {r['tau_end']:g}: overhead {pct:.0f} % of the solve (< 10 %)"
        )
    return 0


if __name__ == "__main__":
    t0 = time.perf_counter()
    code = main()
    print(f"({time.perf_counter() - t0:.0f} s)")
    sys.exit(code)
