"""The 3-D plate's elasticity solve: reused MUMPS against CG + GAMG, by size and ranks.

    python benchmarks/plate3d_solvers.py [--quick] [--sizes 14 21 31] [--np 1 2]

For each hexahedral box (2 × 2 × 2 in units of L, n cells per side: 3 (n + 1)^3 elastic
dofs, 1e4 at n = 14, 1e5 at n = 31) and each solver it builds the 3-D elasticity of
:mod:`fe_frog.models.plate3d.elasticity3d` (every face free: the 3 null modes; bilateral walls),
and measures

* setup: the operator (Dirichlet rows) and the factorization or AMG hierarchy;
* per solve: the mean of ``--solves`` elasticity solves for different θ (what a time step
  costs once the operator is cached: the plate's loop does 1-3 of them per step);
* iterations (CG) and the peak resident memory summed over the ranks.

Solvers: ``mumps`` (Cholesky, factorized once and reused: the default) and ``cg-gamg``
(CG, GAMG with the six rigid-body modes as near-null space, the exact null space
projected, rtol 1e-10 from a zero start). Every (size, solver, ranks) runs in its own
process (``mpirun -n NP``), so the memory is that run's. Writes
results/benchmarks/plate3d_solvers.md and .json. Timings on a loaded machine are noisy.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOLVERS = ("mumps", "cg-gamg")
SIZES = [14, 21, 31, 45]
QUICK_SIZES = [14, 21]


def worker(args) -> None:
    import numpy as np

    from fe_frog.fem._dolfinx import MPI, fem, ufl
    from fe_frog.models.plate2d.heat2d import Heat2D
    from fe_frog.models.plate3d.elasticity3d import PlateElasticity3D
    from fe_frog.models.plate3d.mesh import LEFT, RIGHT, structured_box

    comm = MPI.COMM_WORLD
    n, solver = args.size, args.solver
    msh, ft = structured_box(comm, 2.0, 2.0, n, n, n)
    W = fem.functionspace(msh, ("Lagrange", 1, (3,)))
    V, v_to_w = W.sub(0).collapse()
    ds = ufl.Measure("ds", domain=msh, subdomain_data=ft)
    heat = Heat2D(V, ds((LEFT, RIGHT)), 0.0, prefix="bench3d_heat_")
    comm.barrier()
    t0 = time.perf_counter()
    el = PlateElasticity3D(W, V, np.asarray(v_to_w), ft, heat.b, aspect=2.0, width=2.0, nu=0.3,
                           solver=solver, rtol=1e-10)  # fmt: skip
    el._op()  # the operator and its factorization / AMG hierarchy
    comm.barrier()
    setup = time.perf_counter() - t0
    theta = fem.Function(V)
    times, its = [], []
    for k in range(args.solves):
        theta.interpolate(lambda x, k=k: np.cosh((3.0 + k) * x[0]) * (1.0 + 0.1 * x[2]))
        el.u_vec.set(0.0)
        it0 = el.iterations
        comm.barrier()
        t0 = time.perf_counter()
        _, st = el.solve(theta.x.petsc_vec)
        comm.barrier()
        times.append(time.perf_counter() - t0)
        its.append(el.iterations - it0)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # MiB (Linux: KiB)
    rss = comm.allreduce(rss)
    if comm.rank == 0:
        row = {"n": n, "dofs": int(3 * W.dofmap.index_map.size_global), "solver": solver,
               "np": comm.size, "setup_s": setup, "solve_ms": 1e3 * float(np.mean(times)),
               "solve_min_ms": 1e3 * float(np.min(times)), "iterations": int(np.mean(its)),
               "rss_mib": rss, "pbar": st.pbar}  # fmt: skip
        Path(args.json).write_text(json.dumps(row))
    el.destroy()
    heat.destroy()


def table(rows: list[dict]) -> str:
    out = ["| elastic dofs | solver | np | setup [s] | solve [ms] (mean, min) | CG its | peak RSS "
           "[MiB, all ranks] | 2-rank speed-up (solve) |",
           "|---:|---|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    one = {(r["n"], r["solver"]): r for r in rows if r["np"] == 1}
    for r in sorted(rows, key=lambda r: (r["n"], r["solver"], r["np"])):
        ref = one.get((r["n"], r["solver"]))
        sp = f"{ref['solve_ms'] / r['solve_ms']:.2f}" if ref and r["np"] > 1 else ""
        its = str(r["iterations"]) if r["solver"] != "mumps" else "–"
        out.append(f"| {r['dofs']:,} | {r['solver']} | {r['np']} | {r['setup_s']:.2f} | "
                   f"{r['solve_ms']:.1f}, {r['solve_min_ms']:.1f} | {its} | {r['rss_mib']:.0f} "
                   f"| {sp} |")  # fmt: skip
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two small meshes only")
    ap.add_argument("--sizes", type=int, nargs="+", default=None, help="cells per side")
    ap.add_argument("--solvers", nargs="+", default=list(SOLVERS), choices=list(SOLVERS))
    ap.add_argument("--np", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--solves", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks"))
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--size", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--solver", help=argparse.SUPPRESS)
    ap.add_argument("--json", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args)
        return 0
    sizes = args.sizes or (QUICK_SIZES if args.quick else SIZES)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    env["OMP_NUM_THREADS"] = "1"
    mpirun = str(Path(sys.executable).parent / "mpirun")
    rows = []
    load = os.getloadavg()[0]
    for n in sizes:
        for solver in args.solvers:
            for np_ in args.np:
                js = out / f".plate3d_{n}_{solver}_{np_}.json"
                cmd = [mpirun, "-n", str(np_), sys.executable, __file__, "--worker",
                       "--size", str(n), "--solver", solver, "--solves", str(args.solves),
                       "--json", str(js)]  # fmt: skip
                r = subprocess.run(cmd, env=env, capture_output=True, text=True)
                if r.returncode != 0:
                    print(f"n = {n} {solver} np = {np_} failed:\n{r.stderr[-2000:]}")
                    continue
                row = json.loads(js.read_text())
                js.unlink()
                rows.append(row)
                print(f"dofs {row['dofs']:>9,} {solver:8s} np {np_}: setup {row['setup_s']:.2f} s,"
                      f" solve {row['solve_ms']:.1f} ms, its {row['iterations']},"
                      f" rss {row['rss_mib']:.0f} MiB", flush=True)  # fmt: skip
    text = (f"# plate3d elasticity solvers\n\nload average at start: {load:.1f} "
            f"({os.cpu_count()} cores)\n\n{table(rows)}\n")  # fmt: skip
    (out / "plate3d_solvers.md").write_text(text)
    (out / "plate3d_solvers.json").write_text(json.dumps(rows, indent=1))
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
