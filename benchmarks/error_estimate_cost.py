"""What the error estimate costs: its time over the run's own solve time, before and after.

    python benchmarks/error_estimate_cost.py [--quick] [--repeat N] [--no-worker]
                                             [--baseline REV | --no-baseline]

Every scene runs as ``fe-frog run [SCENE] --set plots=false ...`` in a fresh process, as a
user runs it, with the estimate on (the default). From each run's ``summary.json``:

* ``solve``: ``timing.solve_s``, the run's own time loop;
* ``estimate``: ``error_estimate.seconds`` (= ``timing.error_estimate_s``), all the time
  the estimate adds: its companions, their analysis and the run's own quantities;
* ``fraction``: their ratio, which is the summary's ``error_estimate.cost_fraction``;
* ``cpu fraction``: the same in CPU time of the run's process (``timing.error_estimate_cpu_s
  / timing.solve_cpu_s``), which a loaded machine changes far less than wall times.
* ``companions / solve``: the companion runs' own time (``error_estimate.companions.seconds``)
  over the solve, and ``where`` they ran: ahead, in the post-processing worker on the
  second core beside the run (then the estimate adds only the wait for them and the
  comparison), or after the run in its own process (``--no-worker``, and on a machine
  where the worker cannot start).

The median over ``--repeat`` runs of each is printed. The baseline (``--baseline REV``,
default :data:`BASELINE`, the code before the companions' array path) is the same
package at that git revision, exported to a temporary directory and run the same way,
alternately with this checkout, so that the machine's load hits both alike. Its
``fraction`` is ``timing.error_estimate_s / timing.solve_s`` too. A second table compares
the estimates themselves (the absolute error bar of every quantity and its
``reliable`` flag): the array path must give the same numbers.

Wall times on a shared machine are only as good as its load, which is printed (the load
average before and after); ``--no-worker`` runs without the post-processing process
(``FE_FROG_NO_WORKER=1``), which otherwise computes the stationary states on the second
core while the estimate runs and, on a loaded machine, competes with it.

Both trees run with their modules byte-compiled once (into a temporary
``PYTHONPYCACHEPREFIX``), as an installed package is: a checkout run with
``PYTHONDONTWRITEBYTECODE=1`` compiles the modal model's module inside the first
companion, a few ms more.

The target (the error-bar issue): at most 35 % of the solve at default settings, the
built-in ``default`` scene (``fe-frog run`` without a scene: the planner picks model,
cells and dt for rtol = 1e-3). Exit status 1 when it is missed. Tables go to
results/benchmarks/error_estimate_cost.{csv,md}.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from fe_frog.output.series import write_records

ROOT = Path(__file__).resolve().parents[1]
#: the revision before the companions' array path (CompiledCoupler.evolve_blocks)
BASELINE = "e82b187b7134fce9f2359fecf8dbe75875882b53"
#: name: (scene argument, --set overrides); "default" first (the target)
SCENES = {
    "default (planned)": (None, []),
    "paper (fe 64 P1, bdf2, dt 2e-3)": ("paper", []),
    "case1": ("case1", []),
    "case2": ("case2", []),
    "case3": ("case3", []),
    "case4": ("case4", []),
    "default, modal (planned M)": (None, ['model="modal"']),
    "default, set-valued friction": (None, ['friction="set-valued"']),
    # (the planner of the default scene runs fixed steps whatever adaptive says: paper's FE)
    "paper, adaptive sdirk2 (rtol 1e-5)": ("paper", ['scheme="sdirk2"', "adaptive=true",
                                                     "rtol=1e-5"]),
}
QUANTITIES = ("period", "zdot_max", "p_max", "p_min", "zdot_final", "p_final")


def export_tree(rev: str, dest: Path) -> Path | None:
    """The package at git revision ``rev`` in ``dest`` (None when git cannot give it)."""
    try:
        data = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev, "fe_frog"],
                              capture_output=True, check=True).stdout  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return None
    tar = dest / "tree.tar"
    tar.write_bytes(data)
    with tarfile.open(tar) as t:
        t.extractall(dest / "tree", filter="data")
    return dest / "tree"


def run_once(tree: Path, scene: str | None, sets: list[str], pycache: Path,
             worker: bool = True) -> dict:  # fmt: skip
    """One ``fe-frog run`` of the package in ``tree``: times and estimates from its summary."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.update(PYTHONPATH=str(tree), PYTHONPYCACHEPREFIX=str(pycache))
    if not worker:
        env["FE_FROG_NO_WORKER"] = "1"
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "fe_frog.cli", "run", *([scene] if scene else []),
               "--no-progress", "--out", tmp, "--set", "plots=false"]  # fmt: skip
        for s in sets:
            cmd += ["--set", s]
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}:\n{proc.stderr}")
        summary = json.loads((Path(tmp) / "summary.json").read_text())
    est = summary["error_estimate"]
    tm = summary["timing"]
    solve, spent = tm["solve_s"], tm["error_estimate_s"]
    cpu = tm.get("error_estimate_cpu_s", math.nan) / tm.get("solve_cpu_s", math.nan)
    model = summary["model"]
    comp = est.get("companions", {})
    return {
        "companions_fraction": comp.get("seconds", math.nan) / solve,
        "where": comp.get("where", "after the run"),
        "solve_s": solve, "estimate_s": spent, "fraction": spent / solve, "cpu_fraction": cpu,
        "cost_fraction": est.get("cost_fraction"),
        "model": f"{model.get('name')} {model.get('cells') or model.get('modes') or ''}".strip()
        + f", {summary['stepping']['scheme']}, {summary['stepping']['steps']} steps",
        "estimates": {k: (est[k]["absolute"], est[k]["reliable"]) for k in QUANTITIES if k in est},
    }  # fmt: skip


def _median(runs: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in runs)


def _cpu(x: float) -> str:
    """The CPU fraction, or a dash where the tree does not record CPU times."""
    return "-" if math.isnan(x) else f"{x:.2f}"


def _same(a: dict, b: dict) -> tuple[str, bool]:
    """(largest relative difference of the error bars, the reliable flags all equal)."""
    if set(a) != set(b):
        return "other quantities", False
    worst = 0.0
    for k, (x, _) in a.items():
        y = b[k][0]
        if x is None or y is None:
            if x is not y:
                return "None vs a number", False
            continue
        worst = max(worst, abs(x - y) / max(abs(x), 1e-300))
    flags = all(a[k][1] == b[k][1] for k in a)
    return ("identical" if worst == 0.0 else f"{worst:.1e}"), flags


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the default scene only")
    ap.add_argument("--repeat", type=int, default=3, help="runs per scene and tree (median)")
    ap.add_argument("--baseline", default=BASELINE, help="git revision of the 'before' column")
    ap.add_argument("--no-baseline", action="store_true", help="this checkout only")
    ap.add_argument("--no-worker", action="store_true",
                    help="no post-processing process beside the run (FE_FROG_NO_WORKER=1)")
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    scenes = dict(list(SCENES.items())[:1]) if args.quick else SCENES
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        trees = {"after": ROOT}
        if not args.no_baseline:
            base = export_tree(args.baseline, tmp)
            if base is None:
                print(f"note: git cannot export {args.baseline}: no baseline column")
            else:
                trees["before"] = base
        pycache = tmp / "pycache"
        for tree in trees.values():  # byte-compile both trees once (not timed)
            run_once(tree, None, ["tau_end=1"], pycache)
        results: dict = {name: {t: [] for t in trees} for name in scenes}
        for name, (scene, sets) in scenes.items():
            for _ in range(args.repeat):
                for t, tree in trees.items():  # alternately
                    results[name][t].append(run_once(tree, scene, sets, pycache,
                                                     worker=not args.no_worker))
    rows = []
    for name, res in results.items():
        row = {"scene": name, "model": res["after"][0]["model"]}
        for t in ("before", "after"):
            if t in res:
                row.update({f"solve_{t}_s": _median(res[t], "solve_s"),
                            f"estimate_{t}_s": _median(res[t], "estimate_s"),
                            f"fraction_{t}": _median(res[t], "fraction"),
                            f"cpu_fraction_{t}": _median(res[t], "cpu_fraction"),
                            f"companions_{t}": _median(res[t], "companions_fraction"),
                            f"where_{t}": res[t][0]["where"]})  # fmt: skip
        if "before" in res:
            row["estimates"], row["flags_equal"] = _same(res["before"][0]["estimates"],
                                                         res["after"][0]["estimates"])
        rows.append(row)
    have_base = "before" in trees
    head = ("| scene | run | solve [s] | estimate [s] | estimate / solve | (CPU) "
            "| companions / solve | where |")
    rule = "|---|---|---|---|---|---|---|---|"
    if have_base:
        head = ("| scene | run | before: solve [s] | estimate [s] | estimate / solve | (CPU) "
                "| after: solve [s] | estimate [s] | estimate / solve | (CPU) "
                "| companions / solve | where |")
        rule = "|---|---|---|---|---|---|---|---|---|---|---|---|"
    lines = [head, rule]
    for r in rows:
        cells = [r["scene"], r["model"]]
        for t in ("before", "after") if have_base else ("after",):
            cells += [f"{r[f'solve_{t}_s']:.3f}", f"{r[f'estimate_{t}_s']:.3f}",
                      f"{r[f'fraction_{t}']:.2f}", _cpu(r[f"cpu_fraction_{t}"])]  # fmt: skip
        cells += [_cpu(r["companions_after"]), r["where_after"]]
        lines.append("| " + " | ".join(cells) + " |")
    if have_base:
        lines += ["", f"Estimates, before ({args.baseline[:10]}) against after: largest relative "
                  "difference of the error bars; reliable flags equal", "",
                  "| scene | error bars | reliable flags equal |", "|---|---|---|"]  # fmt: skip
        lines += [f"| {r['scene']} | {r['estimates']} | {r['flags_equal']} |" for r in rows]
    load1 = os.getloadavg()[0]
    lines += ["", f"load average {load0:.1f} before, {load1:.1f} after, on {os.cpu_count()} "
              f"cores; worker process {'off' if args.no_worker else 'on'}"]  # fmt: skip
    text = "\n".join(lines)
    out = ROOT / "results" / "benchmarks"
    out.mkdir(parents=True, exist_ok=True)
    write_records(out / "error_estimate_cost.csv", rows)
    (out / "error_estimate_cost.md").write_text(text + "\n")
    print(f"medians of {args.repeat} runs each (python benchmarks/error_estimate_cost.py)")
    print(text)
    default = rows[0]["fraction_after"]
    print(f"default scene: the estimate adds {100 * default:.0f} % of the solve to the run "
          f"({100 * rows[0]['cpu_fraction_after']:.0f} % in the run's CPU time; target <= 35 %);"
          f" its companions took {100 * rows[0]['companions_after']:.0f} % of the solve, "
          f"{rows[0]['where_after']}")
    return 0 if default <= 0.35 else 1


if __name__ == "__main__":
    sys.exit(main())
