"""Time per step of the 2-D plate model against the number of dofs, solvers and ranks.

    python benchmarks/plate2d_scaling.py [--quick] [--steps 10] [--np 1 2]

For each mesh (structured triangles on the 2 × 2 cross-section, H/L = 2, elastic dofs from
1e4 to 1e6) and each solver configuration it runs the default scene (paper case 4, free
ends, bilateral contact) on the plate model serially and on 2 ranks, and reports

* setup: mesh, assembly, and the first steps (factorizations / AMG set-up included);
* per step: the time in the heat and elasticity KSP solves, and the whole step;
* the 2-rank speed-up of the solve and of the whole step, separately.

Configurations (heat solver, elasticity solver): ``direct`` = (MUMPS, MUMPS), factorization
reused; ``iterative`` = (CG + Jacobi, CG + GAMG with the rigid-body near-null space);
``gamg`` = (CG + GAMG, CG + GAMG); ``mixed`` = (CG + Jacobi, MUMPS).
The driver starts one ``mpirun -n NP`` worker per rank count (timings on a loaded
machine are noisy: rerun on a quiet one) and writes results/benchmarks/plate2d_scaling.md
and .json.
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {
    "direct": ("mumps", "mumps"),
    "iterative": ("cg-jacobi", "cg-gamg"),
    "gamg": ("cg-gamg", "cg-gamg"),
    "mixed": ("cg-jacobi", "mumps"),
}
#: cells per side of the 2 x 2 square: elastic dofs 2 (n + 1)^2 ≈ 1e4 ... 1.06e6
SIZES = [70, 122, 223, 387, 727]
QUICK_SIZES = [70, 122]


def worker(args) -> None:
    from fe_frog.config.scene import Scene
    from fe_frog.fem._dolfinx import MPI
    from fe_frog.models.plate2d.model import FrogSlider2D

    comm = MPI.COMM_WORLD
    rows = []
    for n in args.sizes:
        for name in args.configs:
            heat, elastic = CONFIGS[name]
            scene = Scene.from_dict({
                "model": "plate2d", "contact": "bilateral", "aspect": 2.0,
                "plate_mesh": "structured",
                "mesh_cell": "triangle", "cells": n, "mesh_nz": n,
                "heat_solver": heat, "elastic_solver": elastic,
                "outputs": ["series"], "fields": False, "plots": False, "checkpoint": False,
            })  # fmt: skip
            comm.barrier()
            t0 = time.perf_counter()
            model = FrogSlider2D(comm, scene)
            t_build = time.perf_counter() - t0
            dt = scene["dt"]
            run = model.evolve(tau_end=1e6, output_dtau=1e6)
            t0 = time.perf_counter()
            for _ in range(args.warm):
                next(run)
            comm.barrier()
            t_warm = time.perf_counter() - t0
            fe = model.fe
            s0 = (fe.heat.solve_time, fe.el.solve_time, fe.heat.solves, fe.el.solves,
                  fe.heat.iterations, fe.el.iterations)  # fmt: skip
            comm.barrier()
            steps = args.steps
            if name in ("iterative", "gamg") and n >= args.large_n:
                steps = args.steps_large  # tens of seconds per step: fewer samples
            t0 = time.perf_counter()
            for _ in range(steps):
                next(run)
            comm.barrier()
            t_steps = time.perf_counter() - t0
            s1 = (fe.heat.solve_time, fe.el.solve_time, fe.heat.solves, fe.el.solves,
                  fe.heat.iterations, fe.el.iterations)  # fmt: skip
            d = [b - a for a, b in zip(s0, s1, strict=True)]
            heat_t = comm.allreduce(d[0], op=MPI.MAX) / steps
            el_t = comm.allreduce(d[1], op=MPI.MAX) / steps
            step_t = comm.allreduce(t_steps, op=MPI.MAX) / steps
            row = {
                "n": n, "config": name, "heat": heat, "elastic": elastic, "np": comm.size,
                "dofs_heat": int(fe.V.dofmap.index_map.size_global),
                "dofs_elastic": int(2 * fe.W.dofmap.index_map.size_global),
                "build_s": comm.allreduce(t_build, op=MPI.MAX),
                "warm_s": comm.allreduce(t_warm, op=MPI.MAX),
                "step_s": step_t, "heat_solve_s": heat_t, "elastic_solve_s": el_t,
                "solve_s": heat_t + el_t,
                "steps": steps,
                "heat_solves_per_step": d[2] / steps,
                "elastic_solves_per_step": d[3] / steps,
                "heat_its_per_solve": d[4] / max(d[2], 1),
                "elastic_its_per_solve": d[5] / max(d[3], 1),
                "p": model.now.p, "dt": dt,
            }  # fmt: skip
            rows.append(row)
            if comm.rank == 0:
                print(json.dumps(row), flush=True)
            model.destroy()
            del model, run
    if comm.rank == 0:
        Path(args.json).write_text(json.dumps(rows, indent=1))


def table(rows: list[dict]) -> str:
    by = {(r["n"], r["config"], r["np"]): r for r in rows}
    nps = sorted({r["np"] for r in rows})
    lines = [
        "| elastic dofs | heat dofs | config (heat / elasticity) | np | setup [s] | heat solve "
        "[ms/step] | elast. solve [ms/step] | solve [ms/step] | step [ms] | its heat/elast "
        "| speed-up solve | speed-up step |",
        "|---:|---:|---|---:|---:|---:|---:|---:|---:|---|---:|---:|",
    ]
    for n in sorted({r["n"] for r in rows}):
        for cfg in CONFIGS:
            for np_ in nps:
                r = by.get((n, cfg, np_))
                if r is None:
                    continue
                r1 = by.get((n, cfg, 1))
                su_solve = su_step = ""
                if np_ > 1 and r1 is not None:
                    su_solve = f"{r1['solve_s'] / r['solve_s']:.2f}"
                    su_step = f"{r1['step_s'] / r['step_s']:.2f}"
                lines.append(
                    f"| {r['dofs_elastic']:,} | {r['dofs_heat']:,} | {cfg} ({r['heat']} / "
                    f"{r['elastic']}) | {np_} | {r['build_s'] + r['warm_s']:.2f} | "
                    f"{1e3 * r['heat_solve_s']:.1f} | {1e3 * r['elastic_solve_s']:.1f} | "
                    f"{1e3 * r['solve_s']:.1f} | {1e3 * r['step_s']:.1f} | "
                    f"{r['heat_its_per_solve']:.0f}/{r['elastic_its_per_solve']:.0f} | "
                    f"{su_solve} | {su_step} |"
                )
    return "\n".join(lines)


def best(rows: list[dict]) -> str:
    n_max = max(r["n"] for r in rows)
    np_max = max(r["np"] for r in rows)
    cand = [r for r in rows if r["n"] == n_max and r["np"] == np_max]
    r = min(cand, key=lambda r: r["step_s"])
    return (f"fastest whole step at {r['dofs_elastic']:,} elastic dofs on {np_max} rank(s): "
            f"{r['config']} ({r['heat']} / {r['elastic']}), "
            f"{1e3 * r['step_s']:.1f} ms/step")  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two small meshes only")
    ap.add_argument("--steps", type=int, default=10, help="timed steps per run")
    ap.add_argument("--warm", type=int, default=3, help="untimed first steps (set-up)")
    ap.add_argument("--large-n", type=int, default=387, help="iterative configs: from this n")
    ap.add_argument("--steps-large", type=int, default=3, help="... time this many steps")
    ap.add_argument("--np", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--sizes", type=int, nargs="+", default=None, help="cells per side")
    ap.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks"))
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.sizes is None:
        args.sizes = QUICK_SIZES if args.quick else SIZES
    if args.worker:
        worker(args)
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    vbin = Path(sys.executable).parent
    for np_ in args.np:
        js = out / f"plate2d_scaling_np{np_}.json"
        cmd = [str(vbin / "mpirun"), "-n", str(np_), sys.executable, __file__, "--worker",
               "--json", str(js), "--steps", str(args.steps), "--warm", str(args.warm),
               "--large-n", str(args.large_n), "--steps-large", str(args.steps_large),
               "--sizes", *map(str, args.sizes), "--configs", *args.configs]  # fmt: skip
        print(" ".join(cmd), flush=True)
        subprocess.run(cmd, check=True, env=env)
        rows += json.loads(js.read_text())
    text = table(rows)
    print(text)
    print(best(rows))
    load = os.getloadavg()
    md = [
        "# plate2d scaling (benchmarks/plate2d_scaling.py)",
        "",
        f"Date {time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores, load average "
        f"{load[0]:.2f} at the end (a shared machine: rerun on a quiet one). Default scene "
        f"(paper case 4, free ends, bilateral), structured triangles, H/L = 2, dt = 2e-3, "
        f"{args.warm} untimed + {args.steps} timed BDF2 steps ({args.steps_large} for the "
        f"iterative configurations from n = {args.large_n} cells per side). "
        "Solve = time in KSPSolve "
        "(heat + elasticity, max over ranks); step = the whole coupled step.",
        "",
        text,
        "",
        best(rows),
        "",
    ]
    (out / "plate2d_scaling.md").write_text("\n".join(md))
    (out / "plate2d_scaling.json").write_text(json.dumps(rows, indent=1))
    print(f"wrote {out / 'plate2d_scaling.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
