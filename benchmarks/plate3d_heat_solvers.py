"""The 3-D plate's heat solve: MUMPS against CG + GAMG and CG + Jacobi, by size, c and ranks.

    python benchmarks/plate3d_heat_solvers.py [--sizes 21 31 45 58 70] [--np 1 2]
                                              [--c 1.333e-3 1.54e-2] [--solves 6]
                                              [--elastic-sizes 21 31]
    python benchmarks/plate3d_heat_solvers.py \
        --from-json results/benchmarks/plate3d_heat_solvers.json

The heat operator of the plate is A = M_lumped + c Kt (Kt = K + Bi B on both walls,
:class:`fe_frog.models.plate2d.heat2d.Heat2D`), built and set up once per c (per step
size) and per open set, and then reused. For the 2 × 2 × 2 hexahedral box of
benchmarks/plate3d_solvers.py (n cells per side: (n + 1)^3 heat dofs, a third of the
elastic ones: 1.1e4 at n = 21, 9.7e4 at n = 45, 3.6e5 at n = 70) and each solver of
``heat_solver`` it measures, per c:

* setup: A = M + c Kt and its factorization (MUMPS Cholesky) or AMG hierarchy (GAMG) or
  diagonal (Jacobi): ``Heat2D._build``, what a new step size or open set costs;
* setup is the min of up to 3 (while they take under 10 s together);
* per solve: the min (and the mean) of ``--solves`` backward-Euler steps but the first,
  (M + c Kt) θ_k+1 = M θ_k + c Bi h_T b from a smooth θ_0, each started from the previous
  θ (the plate's stage buffers hold the nearby state: the iterative kinds start from it),
  and the CG iterations; and one zero-start solve of the unit wall response,
  (M + c Kt) u = c b (``zero its``);
* the peak resident memory summed over the ranks (getrusage; the parent's poll of the
  process tree if larger; both over the run's c values, one operator alive at a time);
* break-even: the solves an operator must serve for MUMPS's dearer set-up to pay for its
  cheaper solves against each iterative kind, (S_M − S_I) / (s_I − s_M) ("never" where
  the iterative kind's solve is the cheaper too, "always" where MUMPS is cheaper in both).

The c values are a case-4 3-D run's (the default scene's groups, ``model = "plate3d"``):
BDF2 at the default dt = 2e-3 solves with c = (2/3) dt = 1.333e-3 (its first, backward
Euler, step with c = dt); adaptive SDIRK2 from dt = 2e-3 up to τ = 6 used 49 values of c
from 1.8e-5 to 1.54e-2, most solves at 2.7e-3 to 9.2e-3 (printed by a short run that
records Heat2D._op's c). Relative to the mesh, c/h² with h = 2/n sets the conditioning.

**Heat against elasticity.** The same run times the elasticity solve at
``--elastic-sizes`` (benchmarks/plate3d_solvers.py's worker, MUMPS, the ``auto`` rule's
choice there), and at every size the table quotes the measured elastic costs of
:mod:`fe_frog.core.solver_costs` (the quiet power laws, docs/plate3d.md §7) under the rule's
choice: so the heat/elastic ratio per solve is printed both ways. A case-4 step does about
2 heat solves and 1-3 elastic solves (``heat_solves``, ``elastic_solves`` of a run's
summary.json).

Every (size, solver, ranks) runs in its own ``mpirun -n NP`` process. Writes
results/benchmarks/plate3d_heat_solvers.md and .json, and docs/img/plate3d_heat_solvers.csv.
The machine is shared: the load average is printed with each row; compare ratios within a
run.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from plate3d_solvers import _box, _predict, _rss_mib, _run, worker_env

ROOT = Path(__file__).resolve().parents[1]
SOLVERS = ("mumps", "cg-gamg", "cg-jacobi")
SIZES = [21, 31, 45, 58, 70]
#: the case-4 3-D run's c: BDF2 at dt = 2e-3, and the largest of an adaptive SDIRK2 run
C_VALUES = [2e-3 * 2.0 / 3.0, 1.54e-2]
BI = 5.0  # case 4
CSV_PATH = ROOT / "docs" / "img" / "plate3d_heat_solvers.csv"


def _heat_dofs(n: int) -> int:
    return (n + 1) ** 3


def worker_heat(args) -> None:
    """Per c: build and set up the operator, then ``--solves`` steps and a unit response."""
    import numpy as np

    from fe_frog.fem._dolfinx import MPI, fem

    comm = MPI.COMM_WORLD
    n, solver = args.size, args.solver
    from fe_frog.fem._dolfinx import ufl
    from fe_frog.models.plate2d.heat2d import Heat2D
    from fe_frog.models.plate3d.mesh import LEFT, RIGHT

    msh, ft, _, V, _, heat0 = _box(comm, n)
    heat0.destroy()
    ds = ufl.Measure("ds", domain=msh, subdomain_data=ft)
    heat = Heat2D(V, ds((LEFT, RIGHT)), BI, solver=solver, rtol=args.rtol,
                  prefix="bench3d_heat_")  # fmt: skip
    theta0 = fem.Function(V)
    theta0.interpolate(lambda x: np.cosh(3.0 * x[0]) * (1.0 + 0.1 * x[1] + 0.2 * x[2]))
    prev, out = theta0.x.petsc_vec.copy(), theta0.x.petsc_vec.copy()
    rows = []
    for c in args.c:
        setups = []
        while True:  # the min of up to 3 set-ups while they are short (the machine is shared)
            heat._ops.clear()
            comm.barrier()
            t0 = time.perf_counter()
            op = heat._op(c, keep=True)  # A = M + c Kt and its factorization / hierarchy
            comm.barrier()
            setups.append(time.perf_counter() - t0)
            if len(setups) == 3 or sum(setups) > 10.0:
                break
        setup = comm.bcast(min(setups))
        theta0.x.petsc_vec.copy(prev)
        times, its = [], []
        for _ in range(args.solves):
            prev.copy(out)  # the stage buffer holds the previous state
            comm.barrier()
            t0 = time.perf_counter()
            heat.solve_stage(c, prev, BI * 1.0, out)
            comm.barrier()
            times.append(time.perf_counter() - t0)
            its.append(op.ksp.getIterationNumber())
            out.copy(prev)
        comm.barrier()
        t0 = time.perf_counter()
        heat.response(c, heat.b, out)  # zero start
        comm.barrier()
        t_unit = time.perf_counter() - t0
        rows.append({"c": c, "setup_s": setup, "solve_ms": 1e3 * float(np.min(times[1:] or times)),
                     "solve_mean_ms": 1e3 * float(np.mean(times[1:] or times)),
                     "solve_first_ms": 1e3 * times[0], "iterations": float(np.mean(its)),
                     "unit_ms": 1e3 * t_unit, "unit_its": op.ksp.getIterationNumber(),
                     "h": 2.0 / n, "c_over_h2": c / (2.0 / n) ** 2})  # fmt: skip
        heat._ops.clear()  # one operator alive at a time
    rss = _rss_mib(comm)
    if comm.rank == 0:
        out_rows = [{"kind": "heat", "n": n, "dofs": int(V.dofmap.index_map.size_global),
                     "solver": solver, "np": comm.size, "rss_mib": rss, **r}
                    for r in rows]  # fmt: skip
        Path(args.json).write_text(json.dumps(out_rows))
    for v in (prev, out):
        v.destroy()
    heat.destroy()


def rule_elastic_s(elastic_dofs: int) -> tuple[str, float]:
    """The ``auto`` rule's elastic solver at this size and its measured solve time [s]."""
    from fe_frog.config.spec import PLATE3D_MUMPS_MAX_DOFS
    from fe_frog.core.solver_costs import SolverCosts, choose

    ch = choose(elastic_dofs, mumps_max=PLATE3D_MUMPS_MAX_DOFS)
    c = SolverCosts(elastic_dofs)
    # switched operators end on MUMPS: the long-lived ones' solve is MUMPS's
    kind = "mumps" if ch.kind == "mumps" or ch.switch_after is not None else "cg-gamg"
    return kind, c.mumps_solve if kind == "mumps" else c.gamg_solve


def setup_s(r: dict) -> float:
    """Set-up [s] with what the first solve costs beyond a later one.

    On 2 ranks the small MUMPS operators are factorized redundantly (PCREDUNDANT), and the
    factorization then happens in the first solve, not in KSPSetUp.
    """
    return r["setup_s"] + max(0.0, r["solve_first_ms"] - r["solve_ms"]) / 1e3


def break_even(m: dict, it: dict) -> str:
    """Solves per operator beyond which MUMPS beats the iterative kind ``it``."""
    ds, dS = it["solve_ms"] / 1e3 - m["solve_ms"] / 1e3, setup_s(m) - setup_s(it)
    if ds > 0.0:
        return "always" if dS <= 0.0 else f"{math.ceil(dS / ds)}"
    if dS >= 0.0:
        return "never"
    return f"only below {math.ceil(dS / ds)}"  # cheaper set-up, dearer solves


def sigma(c: float, n: int) -> float:
    """The box's stiffness number c max_i (Kt_ii / m_i): c (8 / (3 h²) + 8 Bi / (9 h)), h = 2/n.

    Q1 hexahedra, lumped mass: K_ii / m_i = 8 / (3 h²) in every row, plus Bi B_ii / m_i =
    8 Bi / (9 h) on the walls (tests/test_plate3d_heat_solver.py checks it on Heat2D).
    """
    h = 2.0 / n
    return c * (8.0 / (3.0 * h * h) + 8.0 * BI / (9.0 * h))


def _groups(rows: list[dict]) -> dict:
    """Rows by (n, c, np) and solver; MUMPS stands in from another c where it did not run.

    MUMPS's factorization and solve do not depend on c (the same pattern, SPD, no
    pivoting): the fastest MUMPS row of the same size and ranks is used (``"stand_in"``).
    """
    by = {}
    for r in rows:
        by.setdefault((r["n"], r["c"], r["np"]), {})[r["solver"]] = r
    for (n, _, np_), at in by.items():
        if "mumps" not in at:
            ms = [r for r in rows if r["solver"] == "mumps" and r["n"] == n and r["np"] == np_]
            if ms:
                at["mumps"] = {**min(ms, key=lambda r: r["solve_ms"]), "stand_in": True}
    return by


def table(rows: list[dict], elastic: dict) -> tuple[str, list[dict]]:
    """The markdown table and the CSV rows (one per size, c, ranks, solver)."""
    out = ["| heat dofs | c | σ | np | solver | setup [s] | solve [ms] | CG its (warm, zero) "
           "| peak RSS [MiB] | MUMPS pays after (vs GAMG, vs Jacobi) | heat / elastic solve "
           "(rule's, measured here) | load |",
           "|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    by = _groups(rows)
    csv_rows = []
    for (n, c, np_), at in sorted(by.items()):
        m = at.get("mumps")
        kind, el_s = rule_elastic_s(3 * _heat_dofs(n))
        el_here = elastic.get((n, np_))
        for s in SOLVERS:
            r = at.get(s)
            if r is None or r.get("stand_in"):
                continue
            be = ""
            if s == "mumps":
                be = ", ".join(break_even(m, at[k]) for k in SOLVERS[1:] if k in at)
            its = "–" if s == "mumps" else f"{r['iterations']:.0f}, {r['unit_its']}"
            ratio = r["solve_ms"] / 1e3 / el_s
            here = f"{r['solve_ms'] / el_here['solve_ms']:.3f}" if el_here else "–"
            out.append(f"| {r['dofs']:,} | {c:.3g} | {sigma(c, n):.3g} | {np_} | {s} | "
                       f"{setup_s(r):.3f} | {r['solve_ms']:.2f} | {its} | {r['rss_mib']:.0f} "
                       f"| {be} | {ratio:.3f} ({kind}), {here} | {r['load']:.1f} |")  # fmt: skip
            csv_rows.append({
                "heat_dofs": r["dofs"], "elastic_dofs": 3 * r["dofs"], "c": c,
                "sigma": sigma(c, n), "np": np_, "solver": s, "setup_s": setup_s(r),
                "solve_ms": r["solve_ms"], "iterations_warm": r["iterations"],
                "iterations_zero_start": r["unit_its"], "unit_ms": r["unit_ms"],
                "peak_rss_mib": max(r["rss_mib"], r.get("tree_mib", 0.0)),
                "mumps_break_even_vs_gamg": break_even(m, at["cg-gamg"])
                if m and "cg-gamg" in at and s == "mumps" else "",
                "mumps_break_even_vs_jacobi": break_even(m, at["cg-jacobi"])
                if m and "cg-jacobi" in at and s == "mumps" else "",
                "elastic_rule_solver": kind, "elastic_rule_solve_ms": 1e3 * el_s,
                "heat_over_elastic_rule": ratio,
                "elastic_measured_solve_ms": el_here["solve_ms"] if el_here else "",
                "load": r["load"],
            })  # fmt: skip
    return "\n".join(out), csv_rows


def verdicts(rows: list[dict]) -> list[str]:
    """The fastest kind per (size, c, ranks) for a fixed step (many solves) and per new c."""
    by = _groups(rows)
    out = []
    for (n, c, np_), at in sorted(by.items()):
        per = min(at, key=lambda s: at[s]["solve_ms"])
        one = min(at, key=lambda s: setup_s(at[s]) + at[s]["solve_ms"] / 1e3)
        m = at.get("mumps")
        speed = (f"; MUMPS / {per} per solve {m['solve_ms'] / at[per]['solve_ms']:.2f}"
                 if m and per != "mumps" else "")  # fmt: skip
        out.append(f"- {_heat_dofs(n):,} heat dofs, c = {c:.3g} (σ {sigma(c, n):.3g}), np {np_}: "
                   "fastest per solve "
                   f"{per}{speed}; set-up + 1 solve {one}")  # fmt: skip
    return out


def _write_csv(path, csv_rows) -> None:
    if csv_rows:
        with open(path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(csv_rows[0]))
            w.writeheader()
            w.writerows(csv_rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=SIZES, help="cells per side")
    ap.add_argument("--solvers", nargs="+", default=list(SOLVERS), choices=list(SOLVERS))
    ap.add_argument("--np", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--c", type=float, nargs="+", default=C_VALUES)
    ap.add_argument("--solves", type=int, default=6)
    ap.add_argument("--rtol", type=float, default=1e-10, help="ksp_rtol of the CG kinds")
    ap.add_argument("--elastic-sizes", type=int, nargs="*", default=[21, 31],
                    help="sizes whose elastic solve (MUMPS) is timed in the same run")  # fmt: skip
    ap.add_argument("--mem-gib", type=float, default=14.0, help="memory budget of one run")
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks"))
    ap.add_argument("--csv", default=str(CSV_PATH))
    ap.add_argument("--from-json", nargs="+", default=None,
                    help="re-render the table of saved runs (merged)")  # fmt: skip
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--size", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--solver", help=argparse.SUPPRESS)
    ap.add_argument("--json", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker_heat(args)
        return 0
    if args.from_json:  # several: one table (a run in parts); --csv is written too
        rows, els = [], []
        for f in args.from_json:
            d = json.loads(Path(f).read_text())
            rows += d["rows"]
            els += d["elastic"]
        text, csv_rows = table(rows, {(e["n"], e["np"]): e for e in els})
        print(text + "\n\n" + "\n".join(verdicts(rows)))
        _write_csv(args.csv, csv_rows)
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env, mpirun = worker_env()
    budget = 1024.0 * args.mem_gib
    load0 = os.getloadavg()[0]
    rows, elastic = [], {}
    partial = out / "plate3d_heat_solvers.partial.json"  # --from-json renders a run in progress
    for n in args.sizes:
        for np_ in args.np:
            for solver in args.solvers:
                prev = [r for r in rows if r["solver"] == solver and r["np"] == np_
                        and r["c"] == args.c[0]]  # fmt: skip
                pred = _predict(prev, _heat_dofs(n))
                if pred is not None and pred > budget:
                    print(f"n = {n} {solver} np {np_}: skipped, predicted {pred:.0f} MiB")
                    continue
                js = out / f".plate3d_heat_{n}_{solver}_{np_}.json"
                cmd = [mpirun, "-n", str(np_), sys.executable, __file__, "--worker", "--size",
                       str(n), "--solver", solver, "--solves", str(args.solves), "--rtol",
                       str(args.rtol), "--json", str(js), "--c", *map(str, args.c)]  # fmt: skip
                load = os.getloadavg()[0]
                rc, err, peak = _run(cmd, env, budget)
                if rc != 0:
                    print(f"n = {n} {solver} np {np_} failed:\n{err[-2000:]}", flush=True)
                    continue
                got = json.loads(js.read_text())
                js.unlink()
                for r in got:
                    r.update(tree_mib=peak, load=load)
                    rows.append(r)
                    partial.write_text(json.dumps({"rows": rows, "elastic": [*elastic.values()]}))
                    print(f"heat dofs {r['dofs']:>8,} c {r['c']:.3g} {solver:9s} np {np_}: "
                          f"setup {r['setup_s']:.3f} s, solve {r['solve_ms']:.2f} ms, its "
                          f"{r['iterations']:.0f} (zero start {r['unit_its']}), rss "
                          f"{r['rss_mib']:.0f} MiB, load {load:.1f}", flush=True)  # fmt: skip
            if n in args.elastic_sizes:
                js = out / f".plate3d_heat_el_{n}_{np_}.json"
                cmd = [mpirun, "-n", str(np_), sys.executable,
                       str(Path(__file__).with_name("plate3d_solvers.py")), "--worker", "solve",
                       "--size", str(n), "--solver", "mumps", "--solves", str(args.solves),
                       "--json", str(js)]  # fmt: skip
                rc, err, _ = _run(cmd, env, budget)
                if rc == 0:
                    elastic[(n, np_)] = e = json.loads(js.read_text())
                    js.unlink()
                    print(f"elastic dofs {e['dofs']:>8,} mumps np {np_}: setup "
                          f"{e['setup_s']:.2f} s, solve {e['solve_ms']:.1f} ms", flush=True)
                else:
                    print(f"elastic n = {n} np {np_} failed:\n{err[-2000:]}", flush=True)
    text, csv_rows = table(rows, elastic)
    lines = verdicts(rows)
    md = (f"# plate3d heat solvers\n\nload average at start: {load0:.1f}, at the end: "
          f"{os.getloadavg()[0]:.1f} ({os.cpu_count()} cores); c = "
          f"{', '.join(f'{c:.4g}' for c in args.c)}; Bi = {BI:g}\n\n{text}\n\n"
          + "\n".join(lines) + "\n")  # fmt: skip
    (out / "plate3d_heat_solvers.md").write_text(md)
    (out / "plate3d_heat_solvers.json").write_text(json.dumps(
        {"rows": rows, "elastic": list(elastic.values())}, indent=1))  # fmt: skip
    _write_csv(args.csv, csv_rows)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
