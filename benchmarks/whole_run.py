"""The whole user path against a bare SciPy script: `fe-frog run` and `make demo`, whole process.

    python benchmarks/whole_run.py [--quick] [--repeat N] [--before DIR]

Measured in the same run, on this machine:

* the baseline: ``python benchmarks/mol_baseline.py --N 16 --rtol 1e-6 --tau-end 60``
  (SciPy BDF on the method of lines, equal accuracy in the period);
* ``fe-frog run --set tau_end=60`` (the default scene: fields, plots, summary, error
  estimate), whole process, and its parts from ``summary.json``;
* ``mpirun -n 2 fe-frog run`` (``make demo``; forms, the C loop and the FE operators cached);
* with ``--before DIR`` (a checkout of an earlier commit, e.g. made with
  ``git worktree add DIR COMMIT``) the same run of that code, for a before/after table;
* the import times of the heavy libraries (``python -X importtime``);
* the CPU time (user + system) of each command's whole process tree (the worker, its
  forked children and MPI ranks included): the run's CPU over the machine's cores is a
  lower bound of its wall time however well the work overlaps.

Targets (the speed issue): the default run at most 1.0x the baseline, the demo at most
1.5x. Tables go to results/benchmarks/whole_run.{csv,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
PARTS = ("startup_s", "setup_s", "solve_s", "output_s", "error_estimate_s", "stability_s",
         "plots_s", "wall_s")  # fmt: skip
IMPORTS = {
    "scipy.integrate": "import scipy.integrate",
    "matplotlib Figure + Agg": "import matplotlib.figure, matplotlib.backends.backend_agg",
    "dolfinx + petsc4py": "import dolfinx_solver, dolfinx, petsc4py.PETSc",
    "h5py": "import h5py",
    "fe_frog.cli": "import fe_frog.cli",
}


def _env(pythonpath: str | None = None) -> dict:
    # a user's Python caches bytecode: PYTHONDONTWRITEBYTECODE (set in some CI shells)
    # would recompile every module of the package in every run, baseline and run alike
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("PMI_", "PMIX_", "HYDRA")) and k != "PYTHONDONTWRITEBYTECODE"}
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    return env


#: the CPU seconds (user + system) of the last :func:`_timed` command's whole process tree
_CPU = [0.0]


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _timed(cmd: list[str], env: dict, cwd: Path = ROOT) -> float:
    """The wall time of ``cmd``; its process tree's CPU time goes to ``_CPU[0]``.

    RUSAGE_CHILDREN counts every descendant that was waited for: the run's worker, its
    forked children and the MPI launcher's ranks all are.
    """
    c0 = _children_cpu()
    t0 = time.perf_counter()
    res = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    _CPU[0] = _children_cpu() - c0
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {res.returncode}:\n{res.stderr[-2000:]}")
    return dt


def _run(out: Path, env: dict, *extra: str, cwd: Path = ROOT) -> tuple[float, dict]:
    cmd = [sys.executable, "-m", "fe_frog.cli", "run", "--no-progress", "--out", str(out),
           "--set", "tau_end=60", *extra]  # fmt: skip
    wall = _timed(cmd, env, cwd=cwd)  # python -m puts cwd first on sys.path
    return wall, json.loads((out / "summary.json").read_text())


def _import_time(stmt: str) -> float:
    res = subprocess.run([sys.executable, "-X", "importtime", "-c", stmt], env=_env(),
                         capture_output=True, text=True)  # fmt: skip
    total = 0
    for line in res.stderr.splitlines():  # top-level imports: no leading spaces in the name
        parts = line.split("|")
        if len(parts) == 3 and not parts[2].startswith("  ") and parts[1].strip().isdigit():
            total += int(parts[1])
    return total / 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one repetition, no demo")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions (median)")
    ap.add_argument("--before", help="checkout of an earlier commit to compare with")
    args = ap.parse_args()
    rep = 1 if args.quick else args.repeat
    env = _env()
    base = [sys.executable, str(ROOT / "benchmarks" / "mol_baseline.py"), "--N", "16",
            "--rtol", "1e-6", "--tau-end", "60"]  # fmt: skip
    rows, parts = [], {}  # rows: (command, median wall [s], median CPU [s])
    load0 = os.getloadavg()[0]

    def median_of(walls, cpus):
        return statistics.median(walls), statistics.median(cpus)

    def runs(label, out_stem, renv, cwd=ROOT):
        walls, cpus, sums = [], [], []
        for k in range(rep):
            w, s = _run(tmp / f"{out_stem}{k}", renv, cwd=cwd)
            walls.append(w)
            cpus.append(_CPU[0])
            sums.append(s)
        rows.append((label, *median_of(walls, cpus)))
        return sums, {p: statistics.median(s["timing"].get(p, 0.0) for s in sums) for p in PARTS}

    def timed(label, cmd):
        walls, cpus = [], []
        for _ in range(rep):
            walls.append(_timed(cmd, env))
            cpus.append(_CPU[0])
        rows.append((label, *median_of(walls, cpus)))

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        _run(tmp / "warm", env)  # JIT, the C loop and the FE operators cached, fonts loaded
        # the baseline and the run alternate, so a drift of the machine's speed during the
        # benchmark (seen: 20 % within minutes) moves both alike
        bw, bc, walls, cpus, sums = [], [], [], [], []
        for k in range(rep):
            bw.append(_timed(base, env))
            bc.append(_CPU[0])
            w, s = _run(tmp / f"run{k}", env)
            walls.append(w)
            cpus.append(_CPU[0])
            sums.append(s)
        rows.append(("baseline: mol_baseline.py --N 16 --rtol 1e-6 --tau-end 60",
                     *median_of(bw, bc)))  # fmt: skip
        rows.append(("fe-frog run --set tau_end=60 (default scene)", *median_of(walls, cpus)))
        parts["now"] = {p: statistics.median(s["timing"].get(p, 0.0) for s in sums)
                        for p in PARTS}  # fmt: skip
        period = sums[0]["diagnostics"].get("period")
        if args.before:
            before = Path(args.before).resolve()
            _, parts["before"] = runs(f"before ({args.before}): fe-frog run --set tau_end=60",
                                      "before", _env(str(before)), cwd=before)  # fmt: skip
        if not args.quick:
            demo = [str(BIN / "mpirun"), "-n", "2", str(BIN / "fe-frog"), "run", "--no-progress",
                    "--out", str(tmp / "demo")]  # fmt: skip
            _timed(demo, env)  # its operators cached for 2 ranks (as the JIT is)
            timed("make demo: mpirun -n 2 fe-frog run (default scene, tau_end 40)", demo)
    t_base, c_base = rows[0][1], rows[0][2]
    t_run, c_run = rows[1][1], rows[1][2]
    imports = {name: _import_time(stmt) for name, stmt in IMPORTS.items()}
    lines = ["| command | wall [s] | / baseline | CPU [s] | CPU / baseline's wall |",
             "|---|---|---|---|---|"]  # fmt: skip
    lines += [f"| {name} | {t:.2f} | {t / t_base:.2f} | {c:.2f} | {c / t_base:.2f} |"
              for name, t, c in rows]  # fmt: skip
    lines += ["", "| part of the default run [s] | " + " | ".join(parts) + " |",
              "|---|" + "---|" * len(parts)]  # fmt: skip
    for p in PARTS:
        lines.append(f"| {p} | " + " | ".join(f"{parts[k][p]:.3f}" for k in parts) + " |")
    lines += ["", "| import | s |", "|---|---|"]
    lines += [f"| {k} | {v:.2f} |" for k, v in imports.items()]
    lines += ["", f"period of the default run: {period}",
              f"load average (1 min) at the start and the end: {load0:.2f}, "
              f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"]  # fmt: skip
    text = "\n".join(lines)
    out = ROOT / "results" / "benchmarks"
    out.mkdir(parents=True, exist_ok=True)
    (out / "whole_run.md").write_text(text + "\n")
    (out / "whole_run.json").write_text(json.dumps({"rows": rows, "parts": parts,
                                                    "imports": imports}, indent=1))  # fmt: skip
    print(text)
    ok = t_run <= 1.0 * t_base
    print(f"default run / baseline = {t_run / t_base:.2f} (target <= 1.0): "
          + ("met" if ok else "NOT met"))
    ncpu = os.cpu_count() or 1
    print(f"CPU of the default run (every process) {c_run:.2f} s, of the baseline {c_base:.2f} s: "
          f"on {ncpu} cores the run cannot take less than {c_run / ncpu:.2f} s of wall time, "
          f"{c_run / ncpu / t_base:.2f}x the baseline's wall, unless its CPU work shrinks")
    return 0


if __name__ == "__main__":
    sys.exit(main())
