"""The 3-D plate's elasticity solve: reused MUMPS against CG + GAMG, by size and ranks.

    python benchmarks/plate3d_solvers.py [--quick] [--sizes 14 21 31 45 58 70] [--np 1 2]
                                         [--mem-gib 14] [--max-setup 900] [--textbook-size 31]
    python benchmarks/plate3d_solvers.py --from-json results/benchmarks/plate3d_solvers.json

For each hexahedral box (2 × 2 × 2 in units of L, n cells per side: 3 (n + 1)^3 elastic
dofs, 1e4 at n = 14, 1e5 at n = 31, 1e6 at n = 70) and each solver it builds the 3-D
elasticity of :mod:`fe_frog.models.plate3d.elasticity3d` (every face free: the 3 null
modes; bilateral walls), and measures

* setup: the operator (Dirichlet rows) and the factorization or AMG hierarchy;
* per solve: the mean of ``--solves`` elasticity solves for different θ but the first
  (what a time step costs once the operator is cached: the plate's loop does 1-3 of them
  per step; the first solve also sets up MUMPS's distributed solve phase);
* iterations (CG) and the peak resident memory summed over the ranks (the worker's
  getrusage, and the parent's poll of /proc over the whole process tree).

Solvers: ``mumps`` (Cholesky, factorized once and reused) and ``cg-gamg`` (CG, GAMG with
the six rigid-body modes as near-null space, the exact null space projected, rtol 1e-10
from a zero start). hypre BoomerAMG is not in this PETSc build
(``PETSc.Sys.hasExternalPackage("hypre")`` is printed). Every (size, solver, ranks) runs in
its own process (``mpirun -n NP``), so the memory is that run's. A run is skipped when the
power law through its two previous sizes predicts more than ``--mem-gib`` (and killed by
the parent if its process tree grows past it): "the largest that fits"; or a set-up longer
than ``--max-setup`` seconds (the 3-D factorization's time grows like n^2).

The same run also measures the two yardsticks of the targets:

* **the textbook DOLFINx loop** at ``--textbook-size`` (1e5 dofs): every step builds
  ``dolfinx.fem.petsc.LinearProblem`` for the same bilinear form, the same load
  ∫ θ div w dΩ, the same constraints (u_x = 0 on both walls, the three pins of the null
  space as Dirichlet conditions) and the same solver options (MUMPS Cholesky; or CG, GAMG
  with the rigid-body near-null space, rtol 1e-10), and solves: assembly, factorization or
  AMG set-up and the solve, each step. Target: the plate's step <= 0.2 × the textbook step,
  for the default solver at that size;
* **a STREAM-like triad** a = b + s c with numpy (3 × 2e7 doubles per rank), on 1 rank and
  on 2 ranks at once: the machine's memory-bandwidth ratio. Target at the largest size:
  2-rank time <= 0.65 × the 1-rank time, or the 2-rank speed-up within 10 % of the
  bandwidth ratio (speed-up >= 0.9 × ratio).

Writes results/benchmarks/plate3d_solvers.md and .json. The machine is shared: the load
average (``os.getloadavg``) is printed with each row.
"""

import argparse
import itertools
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOLVERS = ("mumps", "cg-gamg")
SIZES = [14, 21, 31, 45, 58, 70]
QUICK_SIZES = [14, 21]
#: solves a run amortizes one operator set-up over (the crossover rule: setup + S solves)
RUN_SOLVES = 100


def _dofs(n: int) -> int:
    return 3 * (n + 1) ** 3


def _rss_mib(comm) -> float:
    return comm.allreduce(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)


def _box(comm, n):
    from fe_frog.fem._dolfinx import fem, ufl
    from fe_frog.models.plate2d.heat2d import Heat2D
    from fe_frog.models.plate3d.mesh import LEFT, RIGHT, structured_box

    msh, ft = structured_box(comm, 2.0, 2.0, n, n, n)
    W = fem.functionspace(msh, ("Lagrange", 1, (3,)))
    V, v_to_w = W.sub(0).collapse()
    ds = ufl.Measure("ds", domain=msh, subdomain_data=ft)
    heat = Heat2D(V, ds((LEFT, RIGHT)), 0.0, prefix="bench3d_heat_")
    return msh, ft, W, V, v_to_w, heat


def _theta(k):
    import numpy as np

    return lambda x: np.cosh((3.0 + k) * x[0]) * (1.0 + 0.1 * x[2])


def worker_solve(args) -> None:
    """The plate's elasticity: set-up once, then ``--solves`` solves with the cached operator."""
    import numpy as np

    from fe_frog.fem._dolfinx import MPI, fem
    from fe_frog.models.plate3d.elasticity3d import PlateElasticity3D

    comm = MPI.COMM_WORLD
    n, solver = args.size, args.solver
    _, ft, W, V, v_to_w, heat = _box(comm, n)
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
        theta.interpolate(_theta(k))
        el.u_vec.set(0.0)
        it0 = el.iterations
        comm.barrier()
        t0 = time.perf_counter()
        _, st = el.solve(theta.x.petsc_vec)
        comm.barrier()
        times.append(time.perf_counter() - t0)
        its.append(el.iterations - it0)
    rss = _rss_mib(comm)
    if comm.rank == 0:
        row = {"kind": "plate", "n": n, "dofs": int(3 * W.dofmap.index_map.size_global),
               "solver": solver, "np": comm.size, "setup_s": setup,
               "solve_ms": 1e3 * float(np.mean(times[1:] or times)),
               "solve_first_ms": 1e3 * times[0], "solve_min_ms": 1e3 * float(np.min(times)),
               "iterations": int(np.mean(its)), "rss_mib": rss, "pbar": st.pbar}  # fmt: skip
        Path(args.json).write_text(json.dumps(row))
    el.destroy()
    heat.destroy()


def _pins(W, A):
    """The three pins of the free box's null space (u_y, u_z at (−1, 0, 0), u_y at (−1, 0, A))."""
    import numpy as np

    from fe_frog.fem._dolfinx import fem

    out = []
    for comp, pt in ((1, (-1.0, 0.0, 0.0)), (2, (-1.0, 0.0, 0.0)), (1, (-1.0, 0.0, A))):
        Vc, _ = W.sub(comp).collapse()
        d = fem.locate_dofs_geometrical(
            (W.sub(comp), Vc),
            lambda x, pt=pt: np.isclose(x[0], pt[0]) & np.isclose(x[1], pt[1])
            & np.isclose(x[2], pt[2]),
        )  # fmt: skip
        out.append(fem.dirichletbc(0.0, d[0], W.sub(comp)))
    return out


def _near_nullspace(W, A, Wa):
    """The six rigid-body modes of W, orthonormalized (what the plate gives GAMG)."""
    from fe_frog.fem._dolfinx import fem
    from fe_frog.models.plate2d.solvers import orthonormal_nullspace

    x = W.tabulate_dof_coordinates()
    funcs, vecs = [], []  # the Vecs share the Functions' arrays: keep them alive
    for k in range(6):
        f = fem.Function(W)
        funcs.append(f)
        a = f.x.array.reshape(-1, 3)
        if k < 3:
            a[:, k] = 1.0
        else:  # rotations about x, y, z through the box centre
            c = x - [0.0, 0.5 * Wa, 0.5 * A]
            i, j = {3: (1, 2), 4: (2, 0), 5: (0, 1)}[k]
            a[:, i] = -c[:, j]
            a[:, j] = c[:, i]
        vecs.append(f.x.petsc_vec)
    return orthonormal_nullspace(vecs)


def worker_textbook(args) -> None:
    """The textbook loop: a new ``LinearProblem`` (same forms, constraints, options) per step."""
    import numpy as np

    from fe_frog.fem._dolfinx import MPI, fem, ufl
    from fe_frog.models.plate2d.elasticity2d import lame
    from fe_frog.models.plate3d.mesh import LEFT, RIGHT

    comm = MPI.COMM_WORLD
    n, solver = args.size, args.solver
    _, ft, W, V, _, heat = _box(comm, n)
    lam, mu = lame(0.3)
    u, w = ufl.TrialFunction(W), ufl.TestFunction(W)
    theta = fem.Function(V)

    def eps(v):
        return ufl.sym(ufl.grad(v))

    a = (lam * ufl.tr(eps(u)) * ufl.tr(eps(w)) + 2.0 * mu * ufl.inner(eps(u), eps(w))) * ufl.dx
    L = theta * ufl.div(w) * ufl.dx
    walls = np.concatenate([ft.find(LEFT), ft.find(RIGHT)])
    dx0 = fem.locate_dofs_topological(W.sub(0), 2, walls)
    bcs = [fem.dirichletbc(0.0, dx0, W.sub(0)), *_pins(W, 2.0)]
    if solver == "mumps":
        opts = {"ksp_type": "preonly", "pc_type": "cholesky",
                "pc_factor_mat_solver_type": "mumps"}  # fmt: skip
        near = None
    else:
        opts = {"ksp_type": "cg", "pc_type": "gamg", "ksp_rtol": 1e-10, "ksp_atol": 0.0,
                "ksp_norm_type": "unpreconditioned", "ksp_max_it": 5000}  # fmt: skip
        near = _near_nullspace(W, 2.0, 2.0)
    times = []
    for k in range(args.solves):
        theta.interpolate(_theta(k))
        comm.barrier()
        t0 = time.perf_counter()
        problem = fem.petsc.LinearProblem(a, L, bcs=bcs, petsc_options=opts,
                                          petsc_options_prefix=f"textbook_{k}_")  # fmt: skip
        if near is not None:
            problem.A.setNearNullSpace(near)
        uh = problem.solve()
        comm.barrier()
        times.append(time.perf_counter() - t0)
        reason = problem.solver.getConvergedReason()
        if reason <= 0:
            raise RuntimeError(f"textbook solve did not converge: reason {reason}")
        del problem, uh
    rss = _rss_mib(comm)
    steady = times[1:] if len(times) > 1 else times  # the first step also JIT-compiles
    if comm.rank == 0:
        row = {"kind": "textbook", "n": n, "dofs": int(3 * W.dofmap.index_map.size_global),
               "solver": solver, "np": comm.size, "first_ms": 1e3 * times[0],
               "step_ms": 1e3 * float(np.mean(steady)), "rss_mib": rss}  # fmt: skip
        Path(args.json).write_text(json.dumps(row))
    heat.destroy()


def worker_triad(args) -> None:
    """STREAM-like triad a = b + s c on every rank at once: the best of 20, in GB/s per rank."""
    from mpi4py import MPI

    import numpy as np

    comm = MPI.COMM_WORLD
    m = 20_000_000
    b, c = np.random.default_rng(comm.rank).random((2, m))
    a = np.empty(m)
    best = np.inf
    for _ in range(20):
        comm.barrier()
        t0 = time.perf_counter()
        np.multiply(c, 3.0, out=a)
        np.add(a, b, out=a)
        t = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
        best = min(best, t)
    # numpy's two passes move 5 arrays' worth (c, a written; a, b read; a written): count those
    bw = comm.allreduce(5 * 8 * m / best / 1e9)
    if comm.rank == 0:
        Path(args.json).write_text(json.dumps({"kind": "triad", "np": comm.size, "gbs": bw,
                                               "time_s": best}))  # fmt: skip


# ---------------------------------------------------------------------------- parent
def _tree_rss_mib(pid: int) -> float:
    """Resident memory of ``pid`` and all its descendants (Linux /proc)."""
    children: dict[int, list[int]] = {}
    rss: dict[int, float] = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                parts = fh.read().rsplit(")", 1)[1].split()
            children.setdefault(int(parts[1]), []).append(int(d))
            rss[int(d)] = int(parts[21]) * os.sysconf("SC_PAGE_SIZE") / 2**20
        except (OSError, IndexError, ValueError):
            continue
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        total += rss.get(p, 0.0)
        todo.extend(children.get(p, []))
    return total


def _run(cmd, env, budget_mib) -> tuple[int, str, float]:
    """Run ``cmd`` in its own session, killing it if its tree passes ``budget_mib``."""
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True)  # fmt: skip
    peak = 0.0
    while p.poll() is None:
        peak = max(peak, _tree_rss_mib(p.pid))
        if peak > budget_mib:
            os.killpg(p.pid, signal.SIGKILL)  # our own child's process group
            p.wait()
            return -9, f"killed: memory {peak:.0f} MiB > budget {budget_mib:.0f} MiB", peak
        time.sleep(0.2)
    _, err = p.communicate()
    return p.returncode, err, peak


def worker_env() -> tuple[dict, str]:
    """The workers' environment (no inherited PMI connection, one thread) and mpirun."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    env["OMP_NUM_THREADS"] = "1"
    return env, str(Path(sys.executable).parent / "mpirun")


def _predict(prev: list[dict], dofs: int, key: str = "rss_mib") -> float | None:
    """``key`` at ``dofs`` from the power law through the two previous sizes (None: unknown)."""
    import math

    if len(prev) < 2:
        return None
    (d0, r0), (d1, r1) = [(r["dofs"], r[key]) for r in prev[-2:]]
    p = max(1.0, math.log(r1 / r0) / math.log(d1 / d0))
    return r1 * (dofs / d1) ** p


def table(rows: list[dict]) -> str:
    out = ["| elastic dofs | solver | np | setup [s] | solve [ms] (mean, first) | CG its | "
           f"setup + {RUN_SOLVES} solves [s] | peak RSS [MiB, all ranks] | 2-rank speed-up "
           "(solve) | load |",
           "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    one = {(r["n"], r["solver"]): r for r in rows if r["np"] == 1}
    for r in sorted(rows, key=lambda r: (r["n"], r["solver"], r["np"])):
        ref = one.get((r["n"], r["solver"]))
        sp = f"{ref['solve_ms'] / r['solve_ms']:.2f}" if ref and r["np"] > 1 else ""
        its = str(r["iterations"]) if r["solver"] != "mumps" else "–"
        run = r["setup_s"] + RUN_SOLVES * r["solve_ms"] / 1e3
        out.append(f"| {r['dofs']:,} | {r['solver']} | {r['np']} | {r['setup_s']:.2f} | "
                   f"{r['solve_ms']:.1f}, {r['solve_first_ms']:.1f} | {its} | {run:.1f} | "
                   f"{max(r['rss_mib'], r.get('tree_mib', 0.0)):.0f} | {sp} | "
                   f"{r['load']:.1f} |")  # fmt: skip
    return "\n".join(out)


def crossover(rows) -> float | None:
    """Elastic dofs where CG + GAMG overtakes MUMPS for setup + RUN_SOLVES solves (1 rank).

    The cost ratio MUMPS / GAMG is interpolated log-log between the last size where MUMPS
    wins and the next one; None if one solver wins at every size where both ran.
    """
    import math

    cost = {}
    for r in rows:
        if r["np"] == 1:
            cost.setdefault(r["dofs"], {})[r["solver"]] = r["setup_s"] + RUN_SOLVES * r[
                "solve_ms"] / 1e3  # fmt: skip
    both = sorted((d, c["mumps"] / c["cg-gamg"]) for d, c in cost.items() if len(c) == 2)
    for (d0, r0), (d1, r1) in itertools.pairwise(both):
        if r0 <= 1.0 < r1:
            t = -math.log(r0) / (math.log(r1) - math.log(r0))
            return math.exp(math.log(d0) + t * (math.log(d1) - math.log(d0)))
    return None


def verdicts(rows, skipped, textbook, triad) -> list[str]:
    """The fastest solver per size and the two targets, as lines of text."""
    out = []
    plate = [r for r in rows if r["np"] == 1]
    for n in sorted({r["n"] for r in plate}):
        at = {r["solver"]: r for r in plate if r["n"] == n}
        cost = {s: r["setup_s"] + RUN_SOLVES * r["solve_ms"] / 1e3 for s, r in at.items()}
        best = min(cost, key=cost.get)
        per = min(at, key=lambda s: at[s]["solve_ms"]) if len(at) > 1 else f"only {best} ran"
        miss = [s for s in SOLVERS if s not in at]
        out.append(f"- {_dofs(n):,} dofs: fastest per solve {per}; setup + {RUN_SOLVES} solves "
                   f"{best} ({', '.join(f'{s} {c:.1f} s' for s, c in cost.items())})"
                   + (f"; not run: {', '.join(miss)} ({skipped.get((n, miss[0]), '?')})"
                      if miss else ""))  # fmt: skip
    x = crossover(rows)
    if x is not None:
        out.append(f"- crossover (setup + {RUN_SOLVES} solves, 1 rank): {x:,.0f} elastic dofs")
    for t in textbook:
        ref = next((r for r in plate if r["n"] == t["n"] and r["solver"] == t["solver"]), None)
        if ref:
            ratio = ref["solve_ms"] / t["step_ms"]
            out.append(f"- textbook target at {t['dofs']:,} dofs, {t['solver']}: plate step "
                       f"{ref['solve_ms']:.0f} ms / LinearProblem step {t['step_ms']:.0f} ms "
                       f"(first {t['first_ms']:.0f} ms) = {ratio:.3f} "
                       f"({'met' if ratio <= 0.2 else 'MISSED'}: <= 0.2)")  # fmt: skip
    if len(triad) == 2:
        bw = triad[2]["gbs"] / triad[1]["gbs"]
        out.append(f"- STREAM-like triad: {triad[1]['gbs']:.1f} GB/s on 1 rank, "
                   f"{triad[2]['gbs']:.1f} GB/s on 2: bandwidth ratio {bw:.2f}")  # fmt: skip
        for s in SOLVERS:
            both = {r["np"]: r for r in rows if r["solver"] == s}
            big = max((r["n"] for r in rows if r["solver"] == s and r["np"] == 2), default=None)
            pair = [r for r in rows if r["solver"] == s and r["n"] == big]
            if big is None or len(pair) < 2 or not both:
                continue
            r1 = next(r for r in pair if r["np"] == 1)
            r2 = next(r for r in pair if r["np"] == 2)
            t = r2["solve_ms"] / r1["solve_ms"]
            ok = t <= 0.65 or 1.0 / t >= 0.9 * bw
            out.append(f"- scaling target, {s} at its largest size {r1['dofs']:,}: 2-rank / "
                       f"1-rank solve time {t:.2f} (speed-up {1.0 / t:.2f}, bandwidth ratio "
                       f"{bw:.2f}): {'met' if ok else 'MISSED'} (<= 0.65, or speed-up >= "
                       f"0.9 × {bw:.2f} = {0.9 * bw:.2f})")  # fmt: skip
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two small meshes only")
    ap.add_argument("--sizes", type=int, nargs="+", default=None, help="cells per side")
    ap.add_argument("--solvers", nargs="+", default=list(SOLVERS), choices=list(SOLVERS))
    ap.add_argument("--np", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--solves", type=int, default=4)
    ap.add_argument("--mem-gib", type=float, default=14.0, help="memory budget of one run")
    ap.add_argument("--max-setup", type=float, default=900.0,
                    help="skip a run whose predicted set-up takes longer [s]")  # fmt: skip
    ap.add_argument("--textbook-size", type=int, default=31, help="0: no textbook loop")
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks"))
    ap.add_argument("--from-json", default=None, help="re-render the table of a saved run")
    ap.add_argument("--worker", choices=("solve", "textbook", "triad"), help=argparse.SUPPRESS)
    ap.add_argument("--size", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--solver", help=argparse.SUPPRESS)
    ap.add_argument("--json", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        {"solve": worker_solve, "textbook": worker_textbook, "triad": worker_triad}[args.worker](
            args
        )
        return 0
    if args.from_json:
        d = json.loads(Path(args.from_json).read_text())
        skipped = {(int(k.split()[0]), k.split()[1]): v for k, v in d["skipped"].items()}
        triad = {t["np"]: t for t in d["triad"]}
        print(table(d["rows"]) + "\n\n" + "\n".join(verdicts(d["rows"], skipped,
                                                              d["textbook"], triad)))  # fmt: skip
        return 0
    sizes = args.sizes or (QUICK_SIZES if args.quick else SIZES)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env, mpirun = worker_env()
    budget = 1024.0 * args.mem_gib
    import dolfinx_solver  # noqa: F401  (before petsc4py, as fe_frog.fem._dolfinx does)
    from petsc4py import PETSc

    hypre = PETSc.Sys.hasExternalPackage("hypre")
    print(f"hypre in this PETSc build: {hypre}", flush=True)
    load0 = os.getloadavg()[0]

    def launch(kind, np_, n=0, solver="", solves=args.solves):
        js = out / f".plate3d_{kind}_{n}_{solver}_{np_}.json"
        cmd = [mpirun, "-n", str(np_), sys.executable, __file__, "--worker", kind, "--size",
               str(n), "--solver", solver, "--solves", str(solves), "--json", str(js)]  # fmt: skip
        load = os.getloadavg()[0]
        rc, err, peak = _run(cmd, env, budget)
        if rc != 0:
            print(f"{kind} n = {n} {solver} np = {np_} failed:\n{err[-2000:]}", flush=True)
            return None, err
        row = json.loads(js.read_text())
        js.unlink()
        row.update(tree_mib=peak, load=load)
        return row, ""

    triad = {}
    for np_ in (1, 2):
        r, _ = launch("triad", np_)
        if r:
            triad[np_] = r
            print(f"triad np {np_}: {r['gbs']:.1f} GB/s", flush=True)
    rows, skipped, textbook = [], {}, []
    for n in sizes:
        for solver in args.solvers:
            for np_ in args.np:
                prev = [r for r in rows if r["solver"] == solver and r["np"] == np_]
                pred = _predict(prev, _dofs(n))
                t_pred = _predict(prev, _dofs(n), "setup_s")
                if pred is not None and pred > budget:
                    skipped[(n, solver)] = f"predicted {pred / 1024:.1f} GiB > {args.mem_gib:g}"
                elif t_pred is not None and t_pred > args.max_setup:
                    skipped[(n, solver)] = (f"predicted {pred / 1024:.1f} GiB, set-up "
                                            f"{t_pred:.0f} s > {args.max_setup:g} s")  # fmt: skip
                if (n, solver) in skipped:
                    print(f"n = {n} {solver} np = {np_}: skipped, {skipped[(n, solver)]}")
                    continue
                row, err = launch("solve", np_, n, solver)
                if row is None:
                    skipped[(n, solver)] = err.splitlines()[-1] if err else "failed"
                    continue
                rows.append(row)
                print(f"dofs {row['dofs']:>9,} {solver:8s} np {np_}: setup {row['setup_s']:.2f} s,"
                      f" solve {row['solve_ms']:.1f} ms, its {row['iterations']},"
                      f" rss {row['rss_mib']:.0f} MiB (tree {row['tree_mib']:.0f}),"
                      f" load {row['load']:.1f}", flush=True)  # fmt: skip
            if n == args.textbook_size:
                row, _ = launch("textbook", 1, n, solver)
                if row:
                    textbook.append(row)
                    print(f"textbook {solver}: step {row['step_ms']:.0f} ms "
                          f"(first {row['first_ms']:.0f} ms)", flush=True)  # fmt: skip
    for np_ in (1, 2):  # the triad again at the end: the load moves
        r, _ = launch("triad", np_)
        if r and np_ in triad and r["gbs"] > triad[np_]["gbs"]:
            triad[np_] = r
    lines = verdicts(rows, skipped, textbook, triad)
    text = (f"# plate3d elasticity solvers\n\nload average at start: {load0:.1f}, at the end: "
            f"{os.getloadavg()[0]:.1f} ({os.cpu_count()} cores); hypre in this PETSc build: "
            f"{hypre}; memory budget {args.mem_gib:g} GiB per run\n\n{table(rows)}\n\n"
            + "\n".join(lines) + "\n")  # fmt: skip
    (out / "plate3d_solvers.md").write_text(text)
    (out / "plate3d_solvers.json").write_text(
        json.dumps({"rows": rows, "textbook": textbook, "triad": list(triad.values()),
                    "skipped": {f"{k[0]} {k[1]}": v for k, v in skipped.items()}}, indent=1)
    )  # fmt: skip
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
