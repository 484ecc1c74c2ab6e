"""Core benchmark: wall time of the default scene, per step, and where it goes.

For 1 and 2 ranks it runs ``fe-frog run`` (the default scene: case 4, tau in [0, 40],
dt = 2e-3, 20000 steps) twice: once with an empty JIT cache (cold) and once warm, and
reports process start-up + imports, JIT (cold setup − warm setup), the remaining
set-up, the time loop and output separately, from the run's own summary.json.

In the same run it times a baseline: the textbook loop a first FEniCSx script would
write, with ``LinearProblem`` re-assembling and re-factorizing the heat and
elasticity operators every step (backward Euler, lagged flux), against fe_frog's loop
(same scheme, same mesh) over the same steps.

    python benchmarks/bench_core.py [--quick] [--out results/benchmarks]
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
BIN = Path(sys.executable).parent


def _env(cache: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "HYDRA"))}
    env["OMP_NUM_THREADS"] = "1"
    if cache:
        env["XDG_CACHE_HOME"] = cache
    return env


def run_cli(np: int, out: Path, sets: list[str], cache: str | None) -> dict:
    cmd = [str(BIN / "fe-frog"), "run", "--out", str(out), "--no-progress"]
    for s in sets:
        cmd += ["--set", s]
    if np > 1:
        cmd = [str(BIN / "mpirun"), "-n", str(np), *cmd]
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env=_env(cache))
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(res.stderr)
    summary = json.loads((out / "summary.json").read_text())
    summary["timing"]["process_s"] = wall
    return summary


def baseline_loop(n_steps: int) -> tuple[float, float]:
    """µs/step of the naive LinearProblem loop and of fe_frog's loop (BE, same steps)."""
    code = f"""
import time, json
import numpy as np
from fe_frog.fem._dolfinx import MPI, PETSc, fem, ufl
import dolfinx.fem.petsc as fp
from fe_frog.fem.mesh import interval, LEFT, RIGHT
from fe_frog.config.scene import Scene
from fe_frog.physics.body import RigidBody
from fe_frog.models.fe.problem import FrogSlider1D
N = {n_steps}
sc = Scene.default([("scheme", "be"), ("tau_end", N * 2e-3), ("output_dtau", 1e9),
                    ("pressure", "reaction"), ("outputs", ["series"])])
g = sc.groups
comm = MPI.COMM_WORLD
msh, ft = interval(comm, 64)
V = fem.functionspace(msh, ("Lagrange", 1))
ds = ufl.Measure("ds", domain=msh, subdomain_data=ft)
th, th_n, u = fem.Function(V), fem.Function(V), fem.Function(V)
v, w = ufl.TestFunction(V), ufl.TrialFunction(V)
dt, q = fem.Constant(msh, 2e-3), fem.Constant(msh, 0.0)
Bi = g["Bi"]
a = w * v * ufl.dx + dt * ufl.inner(ufl.grad(w), ufl.grad(v)) * ufl.dx + dt * Bi * w * v * ds
L = th_n * v * ufl.dx + dt * (Bi + q) * v * ds
heat = fp.LinearProblem(a, L, u=th, petsc_options_prefix="naive_heat_",
                        petsc_options={{"ksp_type": "preonly", "pc_type": "lu"}})
dofs = fem.locate_dofs_topological(V, 0, np.concatenate([ft.find(LEFT), ft.find(RIGHT)]))
bc = fem.dirichletbc(0.0, dofs, V)
ae = ufl.inner(ufl.grad(w), ufl.grad(v)) * ufl.dx
Le = th * v.dx(0) * ufl.dx
el = fp.LinearProblem(ae, Le, u=u, bcs=[bc], petsc_options_prefix="naive_el_",
                      petsc_options={{"ksp_type": "preonly", "pc_type": "lu"}})
right = ufl.Measure("ds", domain=msh, subdomain_data=ft)(RIGHT)
p_form = fem.form(-(u.dx(0) - th) * right)  # the textbook (pointwise) wall stress
body = RigidBody(g["eps1"], g["m0"], g["gamma"], sc.friction)
zd = p = 0.0
t0 = time.perf_counter()
for n in range(N):
    q.value = g["gamma"] * sc.friction(zd) * zd * p   # lagged frictional flux
    heat.solve()
    th_n.x.array[:] = th.x.array
    el.solve()
    p = comm.allreduce(fem.assemble_scalar(p_form))
    zd = body.solve_stage(zd, 2e-3, 1.0, p, 0.0, zd, P_fixed=p).w
naive = (time.perf_counter() - t0) / N
pb = FrogSlider1D(comm, sc)
t0 = time.perf_counter()
steps = sum(1 for _ in pb.evolve())
ours = (time.perf_counter() - t0) / steps
if comm.rank == 0:
    print(json.dumps([naive * 1e6, ours * 1e6]))
"""
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=_env(None)
    )
    if res.returncode != 0:
        raise RuntimeError(res.stderr)
    return tuple(json.loads(res.stdout.strip().splitlines()[-1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tau_end = 4 instead of 40")
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks"))
    args = ap.parse_args()
    sets = ["tau_end=4"] if args.quick else []
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for np_ in (1, 2):
            cold_cache = Path(tmp) / f"cache{np_}"
            cold = run_cli(np_, Path(tmp) / f"cold{np_}", sets, str(cold_cache))
            warm = run_cli(np_, Path(tmp) / f"warm{np_}", sets, str(cold_cache))
            tc, tw = cold["timing"], warm["timing"]
            steps = warm["stepping"]["steps"]
            rows.append(
                {
                    "ranks": np_,
                    "steps": steps,
                    "process_cold_s": tc["process_s"],
                    "process_warm_s": tw["process_s"],
                    "startup_import_s": tw["startup_s"] + tw["import_s"],
                    "jit_s": tc["setup_s"] - tw["setup_s"],
                    "setup_warm_s": tw["setup_s"],
                    "solve_s": tw["solve_s"],
                    "output_s": tw["output_s"],
                    "post_s": tw.get("plots_s", 0.0) + tw.get("stability_s", 0.0),
                    "us_per_step": 1e6 * tw["solve_s"] / steps,
                    "regime": warm["diagnostics"]["regime"],
                }
            )
    naive, ours = baseline_loop(2000)
    lines = [
        "# Core benchmark: the default scene (paper case 4)",
        "",
        f"tau in [0, {4 if args.quick else 40}], dt = 2e-3, 64 P1 cells, BDF2, reaction pressure.",
        "JIT = set-up with an empty FFCx cache minus set-up with a warm one. The process time",
        "also holds the interpreter start and the entry point's imports (not timed inside).",
        "",
        "| ranks | steps | process cold [s] | process warm [s] | start-up + imports [s] "
        "| JIT [s] | set-up (warm) [s] | time loop [s] | output [s] | plots + analysis [s] "
        "| per step [us] | regime |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['ranks']} | {r['steps']} | {r['process_cold_s']:.2f} | "
            f"{r['process_warm_s']:.2f} | {r['startup_import_s']:.2f} | {r['jit_s']:.2f} | "
            f"{r['setup_warm_s']:.3f} | {r['solve_s']:.2f} | {r['output_s']:.2f} | "
            f"{r['post_s']:.2f} | {r['us_per_step']:.1f} | {r['regime']} |"
        )
    lines += [
        "",
        "Baseline in the same run (serial, backward Euler, 2000 steps):",
        "",
        "| loop | per step [us] | ratio |",
        "|---|---:|---:|",
        f"| textbook: LinearProblem re-assembles + re-factorizes each step | {naive:.1f} | 1.00 |",
        f"| fe_frog: matrices once, LU per step size, affine coupling | {ours:.1f} | "
        f"{ours / naive:.3f} |",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "core.md").write_text(text)
    (out / "core.json").write_text(json.dumps({"rows": rows, "baseline_us": naive,
                                               "fe_frog_us": ours}, indent=2))


if __name__ == "__main__":
    main()
