"""Accuracy against cost of every model, and of the NumPy/SciPy baseline a user would write.

For each stick-slip scene (the default scene = paper case 4; a bistable one below ε̃,
paper notes §13; a faster one at other Bi, m0) it runs

* the 1-D FE model over cells × degree, and over schemes × dt (and adaptive tolerances),
* the modal model over the number of modes M, and over schemes (including the
  exponential etd1/etd2) × dt,
* the lumped model,
* the method-of-lines baseline (:mod:`mol_baseline`: FD + LSODA) over N × rtol,

and measures the relative errors of the period, max ż and max p over the final cycles
against a converged reference (the finest FE run, cross-checked with the finest modal
and baseline runs). Solve time is the in-process time of the time loop only (no
imports, no form JIT, no set-up); each run is repeated, interleaved with the others,
and the minimum is kept, because the machine is shared. Whole-process times come from
``fe-frog run`` / ``python mol_baseline.py`` subprocesses.

Writes ``results/benchmarks/accuracy_vs_cost.{md,csv,json}``, ``pareto.png``, and (full
mode) the planner's error and cost models ``fe_frog/analysis/data/error_models.json``::

    python benchmarks/accuracy_vs_cost.py            # full, ~15 min on 2 cores
    python benchmarks/accuracy_vs_cost.py --quick    # smoke test, ~1-2 min
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import mol_baseline  # noqa: E402

from fe_frog.analysis.planner import N_CYCLES, limit_cycle_quantities, relative_errors  # noqa: E402
from fe_frog.analysis.planner_fit import (  # noqa: E402
    QUANTITIES,
    cost_models,
    error_models,
    error_models_data,
    family,
)
from fe_frog.config.scene import Scene  # noqa: E402

LEVELS = (1e-2, 1e-3, 1e-4)
#: the scenes: overrides of the default scene and what each shows
SCENES = {
    "case4": ({}, 40.0, "paper case 4: eps1 = 800, Bi = 5, m0 = 0.14 (the default scene)"),
    "bistable": (
        {"eps1": 500.0},
        80.0,
        "eps1 = 500 < eps~ = 586.5: bistable, from rest on the stick-slip cycle (paper notes §13)",
    ),
    "fast": (
        {"eps1": 1200.0, "Bi": 4.0, "m0": 0.15},
        40.0,
        "eps1 = 1200, Bi = 4, m0 = 0.15: shorter period, larger p",
    ),
}
#: the reference: the finest FE run; cross-checks: the finest modal and baseline runs
REFERENCE = {"model": "fe", "degree": 2, "cells": 64, "scheme": "sdirk2", "dt": 1.25e-3}
CROSS_CHECKS = [
    {"model": "modal", "modes": 48, "scheme": "sdirk2", "dt": 1.25e-3},
    {"model": "baseline", "N": 128, "rtol": 1e-9},
]


# ------------------------------------------------------------------ metrics
def metrics(tau, zdot, p) -> dict:
    """Period, max ż, max p over the last cycles (the planner's definition)."""
    return limit_cycle_quantities(tau, zdot, p, n_cycles=N_CYCLES)


def rel_errors(m: dict, ref: dict) -> dict:
    """Relative errors per quantity and their max."""
    return relative_errors(m, ref, QUANTITIES)


# ------------------------------------------------------------------ runs
#: the keys of a configuration that are scene keys (the rest are benchmark bookkeeping)
_SCENE_KEYS = ("model", "cells", "degree", "modes", "scheme", "dt", "adaptive", "rtol",
               "friction", "pressure", "engine")  # fmt: skip


def run_keys(over: dict, tau_end: float, cfg: dict) -> dict:
    """Scene keys of a run (in process or as ``fe-frog run --set``): series only, no files
    beyond it, the Python loop unless the configuration asks for the compiled one."""
    ov = {**over, "tau_end": tau_end, "outputs": ["series"], "fields": False, "plots": False,
          "checkpoint": False, "engine": "python"}  # fmt: skip
    for k in _SCENE_KEYS:
        if k in cfg:
            ov[k] = cfg[k]
    if cfg.get("adaptive"):
        ov.setdefault("dt_max", 0.5)
    return ov


def make_scene(scene_name: str, cfg: dict, tau_end: float | None = None) -> Scene:
    """The scene of a benchmark run: series only, milestones only at the end."""
    over, t_end, _ = SCENES.get(scene_name, ({}, 40.0, ""))
    if scene_name.startswith("custom:"):
        over, t_end = json.loads(scene_name[7:]), 40.0
    t_end = tau_end or cfg.get("tau_end") or t_end
    return Scene.from_dict({**run_keys(over, t_end, cfg), "output_dtau": t_end})


def run_inprocess(scene: Scene, *, static_correction: bool = True) -> dict:
    """Build the model (not timed), run the time loop (timed); samples at every step."""
    from mpi4py import MPI

    from fe_frog.engine.coupler import Coupler, RunStopped
    from fe_frog.models import make_coupler

    comm = MPI.COMM_SELF
    if scene["model"] == "modal" and not static_correction:
        from fe_frog.models.modal import ModalThermal

        model = Coupler(comm, scene, ModalThermal(comm, scene, static_correction=False))
    else:
        model = make_coupler(comm, scene)
    t, zd, p = [model.tau], [model.now.zd], [model.now.p]
    ta, za, pa = t.append, zd.append, p.append
    status = "completed"
    t0 = time.perf_counter()
    try:
        for info in model.evolve():
            ta(info.tau)
            za(info.zdot)
            pa(info.p)
    except RunStopped as exc:  # e.g. a fixed step longer than the frictional heating time
        status = exc.status
        t, zd, p = [0.0, scene["tau_end"]], [math.nan] * 2, [math.nan] * 2
    el = time.perf_counter() - t0
    out = {
        "status": status,
        "tau": np.array(t),
        "zdot": np.array(zd),
        "p": np.array(p),
        "solve_s": el,
        "steps": model.counters.steps,
        "rejected": model.counters.rejected,
        "unknowns": _unknowns(model),
    }
    model.destroy()
    return out


def _unknowns(model) -> int:
    d = model.describe()
    return int(d.get("dofs", d.get("modes", 1)))


def run_config(scene_name: str, cfg: dict) -> dict:
    """One run of a model or of the baseline."""
    tau_end = cfg.get("tau_end") or SCENES[scene_name][1]
    if cfg["model"] == "baseline":
        over = SCENES[scene_name][0]
        prob = _baseline_problem(over)
        r = mol_baseline.solve(prob, cfg["N"], cfg["rtol"], tau_end=tau_end)
        r["unknowns"] = cfg["N"] + 3
        r["rejected"] = 0
        r["status"] = "completed" if r["status"] == 0 else r["message"]
        return r
    sc = make_scene(scene_name, cfg, tau_end)
    return run_inprocess(sc, static_correction=cfg.get("static_correction", True))


def _baseline_problem(over: dict) -> mol_baseline.MOLProblem:
    g = Scene.from_dict(dict(over)).groups
    return mol_baseline.MOLProblem(eps1=g["eps1"], m0=g["m0"], Bi=g["Bi"], gamma=g["gamma"])


def label(cfg: dict) -> str:
    """A short name of a configuration."""
    m = cfg["model"]
    if m == "baseline":
        return f"MOL N={cfg['N']} rtol={cfg['rtol']:g}"
    if m == "fe":
        disc = f"FE P{cfg.get('degree', 1)} {cfg.get('cells', 64)}c"
    elif m == "modal":
        disc = f"modal M={cfg.get('modes', 16)}" + (
            "" if cfg.get("static_correction", True) else " nocorr"
        )
    else:
        disc = "lumped"
    tstep = f"rtol={cfg['rtol']:g}" if cfg.get("adaptive") else f"dt={cfg['dt']:g}"
    fr = " set-valued" if cfg.get("friction") == "set-valued" else ""
    pr = " reaction-p" if cfg.get("pressure") == "reaction" else ""
    loop = " compiled" if cfg.get("engine") == "compiled" else ""
    return f"{disc} {cfg['scheme']} {tstep}{fr}{pr}{loop}"


# ------------------------------------------------------------------ grids
DT_LADDER = [0.5 / 2**k for k in range(0, 7)]  # 0.5 ... 0.0078: divides output times


def grid(quick: bool) -> list[dict]:
    """Every configuration run on every scene (study tags say what each is for)."""
    cfgs: list[dict] = []
    fine_dt = 0.005 if not quick else 0.01

    def add(study, **c):
        cfgs.append({"study": study, **c})

    if quick:
        for cells in (8, 32):
            add("space", model="fe", degree=1, cells=cells, scheme="sdirk2", dt=fine_dt)
        for M in (2, 8):
            add("space", model="modal", modes=M, scheme="sdirk2", dt=fine_dt)
        add("space", model="lumped", scheme="sdirk2", dt=fine_dt)
        for dt in (0.125, 0.0625):
            add("time", model="fe", degree=1, cells=16, scheme="sdirk2", dt=dt)
            add("time", model="modal", modes=8, scheme="sdirk2", dt=dt)
            add("time", model="modal", modes=8, scheme="etd2", dt=dt)
            add("combo", model="modal", modes=8, scheme="sdirk2", dt=dt, engine="compiled")
        for N, rtol in ((16, 1e-4), (32, 1e-4), (32, 1e-5)):
            add("baseline", model="baseline", N=N, rtol=rtol)
        return cfgs
    # space convergence (dt small enough that the time error is ~1e-6)
    for cells in (4, 8, 16, 32, 64, 128):
        add("space", model="fe", degree=1, cells=cells, scheme="sdirk2", dt=fine_dt)
    for cells in (2, 4, 8, 16, 32):
        add("space", model="fe", degree=2, cells=cells, scheme="sdirk2", dt=fine_dt)
    for M in (1, 2, 3, 4, 6, 8, 12, 16, 24, 32):
        add("space", model="modal", modes=M, scheme="sdirk2", dt=fine_dt)
    add("space", model="lumped", scheme="sdirk2", dt=fine_dt)
    for M in (2, 4, 8, 16, 32):  # the plain truncation, for docs/models.md
        add(
            "space-nocorr",
            model="modal",
            modes=M,
            scheme="sdirk2",
            dt=fine_dt,
            static_correction=False,
        )
    # model only what is needed: the same FE runs with the elasticity solve every stage
    for dt in (0.125, 0.03125):
        add("pressure", model="fe", degree=1, cells=32, scheme="sdirk2", dt=dt, pressure="reaction")
    # time convergence per scheme (space fixed; errors against the same space at small dt)
    for dt in DT_LADDER[1:]:
        for scheme in ("be", "bdf2", "sdirk2"):
            add("time", model="fe", degree=1, cells=32, scheme=scheme, dt=dt)
        for scheme in ("be", "bdf2", "sdirk2", "etd1", "etd2"):
            add("time", model="modal", modes=16, scheme=scheme, dt=dt)
    for dt in DT_LADDER[2:5]:
        add("time", model="modal", modes=16, scheme="sdirk2", dt=dt, friction="set-valued")
    # practical combinations (the candidates of the Pareto front)
    for cells in (4, 8, 16):
        for dt in DT_LADDER[1:5]:
            add("combo", model="fe", degree=1, cells=cells, scheme="sdirk2", dt=dt)
    for cells in (2, 4, 8):
        for dt in DT_LADDER[1:5]:
            add("combo", model="fe", degree=2, cells=cells, scheme="sdirk2", dt=dt)
    for M in (2, 4, 8):
        for dt in DT_LADDER[1:5]:
            add("combo", model="modal", modes=M, scheme="sdirk2", dt=dt)
    # the same modal runs on the compiled loop (same results to round-off, other cost)
    for M in (2, 4, 8, 16, 32):
        for dt in DT_LADDER[1:7]:
            add("combo", model="modal", modes=M, scheme="sdirk2", dt=dt, engine="compiled")
    for dt in DT_LADDER[1:5]:
        add("combo", model="modal", modes=8, scheme="be", dt=dt, engine="compiled")
        add("combo", model="lumped", scheme="sdirk2", dt=dt, engine="compiled")
    for rtol in (1e-2, 3e-3, 1e-3, 3e-4, 1e-4):
        add(
            "tolerance",
            model="fe",
            degree=1,
            cells=16,
            scheme="sdirk2",
            adaptive=True,
            rtol=rtol,
            dt=0.01,
        )
        add("tolerance", model="modal", modes=4, scheme="sdirk2", adaptive=True, rtol=rtol, dt=0.01)
    # the baseline: N x rtol
    for N in (8, 12, 16, 24, 32, 48, 64, 96, 128):
        for rtol in (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 1e-7):
            add("baseline", model="baseline", N=N, rtol=rtol)
    return cfgs


TIME_REF = {"scheme": "sdirk2", "dt": 1.25e-3}


def time_reference(cfg: dict) -> dict | None:
    """The same semi-discrete system, integrated finely: sdirk2 at dt = 1.25e-3.

    The time error of a run is its difference from this (the space error cancels);
    the etd schemes integrate the same M-mode system, so they share the reference.
    """
    if cfg["study"] != "time":
        return None
    keep = {k: v for k, v in cfg.items() if k not in ("study", "dt", "scheme")}
    return {**keep, **TIME_REF}


# ------------------------------------------------------------------ study
def run_study(scene_name: str, cfgs: list[dict], repeats: int, log, *,
              whole: bool = True) -> tuple[dict, list[dict]]:  # fmt: skip
    """Reference, cross-checks and every configuration of one scene.

    ``whole``: also time every configuration once as a subprocess (``fe-frog run`` or
    the baseline script); the plain modal truncation (``static_correction=False``) is
    not a scene setting and gets no whole-process time.
    """
    log(f"[{scene_name}] reference {label(REFERENCE)}")
    ref_run = run_config(scene_name, REFERENCE)
    ref = metrics(ref_run["tau"], ref_run["zdot"], ref_run["p"])
    checks = []
    for c in CROSS_CHECKS:
        r = run_config(scene_name, c)
        m = metrics(r["tau"], r["zdot"], r["p"])
        checks.append({"label": label(c), **m, "err": rel_errors(m, ref)})
    ref_info = {"label": label(REFERENCE), **ref, "solve_s": ref_run["solve_s"], "checks": checks}
    # time-study references (same space, dt/4 of the smallest dt)
    tref_cache: dict[str, dict] = {}
    rows = [dict(c) for c in cfgs]
    for rep in range(repeats):
        for row, cfg in zip(rows, cfgs, strict=True):
            t_run = time.perf_counter()
            r = run_config(scene_name, cfg)
            if time.perf_counter() - t_run > 20.0:
                log(f"[{scene_name}] slow run: {label(cfg)}: {time.perf_counter() - t_run:.1f} s")
            if rep == 0:
                m = metrics(r["tau"], r["zdot"], r["p"])
                row.update(
                    m=m,
                    err=rel_errors(m, ref),
                    steps=r["steps"],
                    rejected=r["rejected"],
                    status=r["status"],
                    unknowns=r["unknowns"],
                    solve_s=r["solve_s"],
                )
                tr = time_reference(cfg)
                if tr is not None:
                    key = json.dumps(tr, sort_keys=True)
                    if key not in tref_cache:
                        rr = run_config(scene_name, tr)
                        tref_cache[key] = metrics(rr["tau"], rr["zdot"], rr["p"])
                    row["err_time"] = rel_errors(m, tref_cache[key])
            else:
                row["solve_s"] = min(row["solve_s"], r["solve_s"])
        log(f"[{scene_name}] repeat {rep + 1}/{repeats} done")
    if whole:  # every completed run once more as a whole process: imports, JIT, set-up, I/O
        for row, cfg in zip(rows, cfgs, strict=True):
            ok = row["status"] == "completed" and cfg.get("static_correction", True)
            row["whole_s"] = whole_process(scene_name, cfg, 1) if ok else None
        log(f"[{scene_name}] whole-process times done")
    for row in rows:
        row["label"] = label(row)
        row["family"] = family(row)
    return ref_info, rows


# ------------------------------------------------------------------ analysis
def cheapest(rows: list[dict], level: float, fam: str | None = None, *, exclude=()) -> dict | None:
    """The cheapest run (by solve time) meeting ``level`` in all three quantities."""
    ok = [
        r
        for r in rows
        if r["err"]["max"] <= level
        and (fam is None or r["family"] == fam)
        and r["family"] not in exclude
    ]
    return min(ok, key=lambda r: r["solve_s"]) if ok else None


def ratios(rows: list[dict]) -> dict:
    """Per accuracy level: the cheapest run of each family and its ratio to the baseline's."""
    out = {}
    fams = sorted({r["family"] for r in rows})
    for level in LEVELS:
        base = cheapest(rows, level, "baseline")
        d = {"baseline": _brief(base)}
        for fam in fams:
            if fam == "baseline":
                continue
            best = cheapest(rows, level, fam)
            b = _brief(best)
            if b and base:
                b["ratio_to_baseline"] = best["solve_s"] / base["solve_s"]
            d[fam] = b
        out[f"{level:g}"] = d
    return out


def _brief(r: dict | None) -> dict | None:
    if r is None:
        return None
    return {
        "label": r["label"],
        "solve_s": r["solve_s"],
        "err_max": r["err"]["max"],
        "steps": r["steps"],
    }


def pressure_savings(all_rows: dict[str, list[dict]]) -> list[dict]:
    """FE runs with the reaction pressure against the same runs with eq. (9)."""
    out = []
    for sc, rows in all_rows.items():
        for r in rows:
            if r["study"] != "pressure":
                continue
            twin = [
                o
                for o in rows
                if o["study"] == "time"
                and o["model"] == "fe"
                and o["cells"] == r["cells"]
                and o["scheme"] == r["scheme"]
                and o["dt"] == r["dt"]
            ]
            if not twin:
                continue
            t = twin[0]
            diff = max(abs(r["m"][q] - t["m"][q]) / abs(t["m"][q]) for q in QUANTITIES)
            out.append(
                {
                    "scene": sc,
                    "label": f"{sc}: {t['label']}",
                    "reaction_s": r["solve_s"],
                    "eq9_s": t["solve_s"],
                    "diff": diff,
                }
            )
    return out


# ------------------------------------------------------------------ whole process
def whole_process(scene_name: str, cfg: dict, repeats: int) -> float:
    """Min wall time of a subprocess run: ``fe-frog run`` or the baseline script."""
    over, tau_end, _ = SCENES[scene_name]
    bindir = Path(sys.executable).parent
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    env["OMP_NUM_THREADS"] = "1"
    best = math.inf
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            if cfg["model"] == "baseline":
                g = Scene.from_dict(dict(over)).groups
                cmd = [
                    sys.executable,
                    str(HERE / "mol_baseline.py"),
                    "--N",
                    str(cfg["N"]),
                    "--rtol",
                    repr(cfg["rtol"]),
                    "--tau-end",
                    repr(tau_end),
                ]
                for k in ("eps1", "m0", "Bi", "gamma"):
                    cmd += [f"--{k}", repr(g[k])]
            else:
                cmd = [str(bindir / "fe-frog"), "run", "--out", tmp, "--no-progress"]
                for k, v in run_keys(over, tau_end, cfg).items():
                    cmd += ["--set", f"{k}={json.dumps(v)}"]
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
            el = time.perf_counter() - t0
            if proc.returncode != 0:
                raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr[-2000:]}")
            best = min(best, el)
    return best


def tau_scaling(scene_name: str, cfg: dict, repeats: int) -> dict:
    """Solve time at τ_end, 2τ_end, 4τ_end and the log-log slope (1 = linear cost)."""
    base = SCENES[scene_name][1]
    taus = [base, 2 * base, 4 * base]
    times = [math.inf] * len(taus)
    keys = ("model", "cells", "degree", "modes", "scheme", "dt", "N", "rtol", "engine")
    for _ in range(max(repeats, 3)):  # interleaved, min kept
        for i, t in enumerate(taus):
            c = {k: v for k, v in cfg.items() if k in keys}
            c["tau_end"] = t
            times[i] = min(times[i], run_config(scene_name, c)["solve_s"])
    slope = float(np.polyfit(np.log(taus), np.log(times), 1)[0])
    return {"tau_end": taus, "solve_s": times, "slope": slope}


# ------------------------------------------------------------------ output
def _fmt(x: float) -> str:
    if x is None or not math.isfinite(x):
        return "—"
    return f"{x:.2e}"


def write_outputs(out: Path, report: dict, all_rows: dict[str, list[dict]]) -> Path:
    """Markdown table, CSV, JSON and the Pareto PNG."""
    out.mkdir(parents=True, exist_ok=True)
    # CSV of every run
    with (out / "accuracy_vs_cost.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "scene",
                "study",
                "family",
                "label",
                "steps",
                "unknowns",
                "solve_s",
                "whole_s",
                "err_period",
                "err_zdot_max",
                "err_p_max",
                "err_max",
            ]
        )
        for sc, rows in all_rows.items():
            for r in rows:
                e = r["err"]
                w.writerow(
                    [
                        sc,
                        r["study"],
                        r["family"],
                        r["label"],
                        r["steps"],
                        r["unknowns"],
                        f"{r['solve_s']:.6f}",
                        "" if r.get("whole_s") is None else f"{r['whole_s']:.4f}",
                        e["period"],
                        e["zdot_max"],
                        e["p_max"],
                        e["max"],
                    ]
                )
    (out / "accuracy_vs_cost.json").write_text(json.dumps(report, indent=1, default=float))
    md = markdown(report, all_rows)
    (out / "accuracy_vs_cost.md").write_text(md)
    pareto_png(out / "pareto.png", all_rows)
    return out / "accuracy_vs_cost.md"


def markdown(report: dict, all_rows: dict[str, list[dict]]) -> str:
    """The benchmark report as Markdown."""
    L = ["# Accuracy against cost", ""]
    prov = report["provenance"]
    L.append(
        f"Machine: {prov['machine']}; {prov['date']}; command `{prov['command']}`; "
        f"repeats {prov['repeats']} (min kept)."
    )
    L.append("")
    L.append(
        "Errors: relative, against the reference, over the last "
        f"{N_CYCLES} cycles. Solve time: the in-process time loop only."
    )
    L.append("")
    L.append(
        "## Ratios to the baseline at equal accuracy (solve time of the cheapest run "
        "meeting the accuracy in all three quantities)"
    )
    for sc, rat in report["ratios"].items():
        L.append("")
        L.append(f"### {sc}: {SCENES[sc][2]}")
        L.append("")
        L.append("| accuracy | family | cheapest run | solve [s] | max err | ratio to baseline |")
        L.append("|---|---|---|---|---|---|")
        for level, d in rat.items():
            for fam, b in d.items():
                if b is None:
                    L.append(f"| {level} | {fam} | not reached | — | — | — |")
                    continue
                ratio = b.get("ratio_to_baseline")
                L.append(
                    f"| {level} | {fam} | {b['label']} | {b['solve_s']:.4f} | "
                    f"{_fmt(b['err_max'])} | {'' if ratio is None else f'{ratio:.2f}'} |"
                )
    if report.get("targets"):
        L += ["", "## Targets (accuracy 1e-3, all scenes)", ""]
        for k, v in report["targets"].items():
            L.append(f"- {k}: {v}")
    if report.get("whole_process"):
        L += ["", "## Whole-process time (subprocess, min of repeats) vs solve time", ""]
        L.append("| scene | run | whole process [s] | solve [s] |")
        L.append("|---|---|---|---|")
        for w in report["whole_process"]:
            L.append(f"| {w['scene']} | {w['label']} | {w['whole_s']:.3f} | {w['solve_s']:.4f} |")
    if report.get("tau_scaling"):
        L += ["", "## Cost against τ_end (slope of log solve time vs log τ_end)", ""]
        L.append("| run | τ_end | solve [s] | slope |")
        L.append("|---|---|---|---|")
        for s in report["tau_scaling"]:
            L.append(
                f"| {s['label']} | {s['tau_end']} | "
                f"{[round(x, 4) for x in s['solve_s']]} | {s['slope']:.3f} |"
            )
    pr = report.get("pressure_savings")
    if pr:
        L += ["", "## Model only what is needed: FE pressure from the reaction vs eq. (9)", ""]
        L.append("| run | solve, reaction [s] | solve, eq. (9) [s] | saved | max rel. diff |")
        L.append("|---|---|---|---|---|")
        for x in pr:
            L.append(
                f"| {x['label']} | {x['reaction_s']:.4f} | {x['eq9_s']:.4f} | "
                f"{1 - x['eq9_s'] / x['reaction_s']:.0%} | {_fmt(x['diff'])} |"
            )
    L += ["", "## References", ""]
    L.append("| scene | reference | period | zdot_max | p_max | cross-check | max rel. diff |")
    L.append("|---|---|---|---|---|---|---|")
    for sc, ref in report["references"].items():
        for c in ref["checks"]:
            L.append(
                f"| {sc} | {ref['label']} | {ref['period']:.7g} | {ref['zdot_max']:.7g} | "
                f"{ref['p_max']:.7g} | {c['label']} | {_fmt(c['err']['max'])} |"
            )
    if report.get("error_models"):
        L += ["", "## Fitted orders (envelope fits err ≤ C h^k)", ""]
        L.append("| kind | model/scheme | k period | k zdot_max | k p_max |")
        L.append("|---|---|---|---|---|")
        for kind in ("time", "space"):
            for key, d in report["error_models"][kind].items():
                L.append(
                    f"| {kind} | {key} | "
                    + " | ".join(f"{d[q]['k']:.2f}" for q in QUANTITIES)
                    + " |"
                )
    L += ["", "## Every run", ""]
    for sc, rows in all_rows.items():
        L += ["", f"### {sc}", ""]
        L.append(
            "| study | run | steps | solve [s] | whole process [s] "
            "| err period | err zdot_max | err p_max |"
        )
        L.append("|---|---|---|---|---|---|---|---|")
        for r in rows:
            e = r["err"]
            whole = "—" if r.get("whole_s") is None else f"{r['whole_s']:.3f}"
            L.append(
                f"| {r['study']} | {r['label']} | {r['steps']} | {r['solve_s']:.4f} | {whole} | "
                f"{_fmt(e['period'])} | {_fmt(e['zdot_max'])} | {_fmt(e['p_max'])} |"
            )
    return "\n".join(L) + "\n"


def pareto_png(path: Path, all_rows: dict[str, list[dict]]) -> None:
    """Max relative error against solve time, per scene; Pareto fronts as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(all_rows)
    fig, axes = plt.subplots(1, len(scenes), figsize=(5.2 * len(scenes), 4.6), squeeze=False)
    style = {
        "baseline": ("k", "s"),
        "fe P1": ("tab:blue", "o"),
        "fe P2": ("tab:cyan", "D"),
        "modal": ("tab:red", "^"),
        "lumped": ("tab:green", "v"),
        "modal compiled": ("tab:purple", "*"),
        "lumped compiled": ("tab:olive", "v"),
    }
    for ax, sc in zip(axes[0], scenes, strict=True):
        rows = all_rows[sc]
        for fam in sorted({r["family"] for r in rows}):
            pts = sorted(
                (r["solve_s"], r["err"]["max"])
                for r in rows
                if r["family"] == fam and math.isfinite(r["err"]["max"])
            )
            if not pts:
                continue
            col, mk = style.get(fam, ("gray", "x"))
            x, y = zip(*pts, strict=True)
            ax.loglog(x, y, mk, color=col, alpha=0.35, ms=4)
            front, best = [], math.inf
            for a, b in pts:
                if b < best:
                    front.append((a, b))
                    best = b
            fx, fy = zip(*front, strict=True)
            ax.loglog(fx, fy, "-", marker=mk, color=col, label=fam, ms=5)
        for level in LEVELS:
            ax.axhline(level, color="gray", lw=0.5, ls=":")
        ax.set_xlabel("solve time [s] (in-process, min of repeats)")
        ax.set_ylabel("max rel. error (period, max zdot, max p)")
        ax.set_title(sc, fontsize=10)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------ main
def main(argv: list[str] | None = None) -> int:
    """Run the benchmark."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke test: one scene, few runs")
    ap.add_argument("--out", default=None, help="default: results/benchmarks[/quick]")
    ap.add_argument("--repeats", type=int, default=None, help="timing repeats (min is kept)")
    ap.add_argument("--scenes", nargs="*", default=None)
    ap.add_argument(
        "--error-models",
        default=None,
        help="write the planner's error models here (full mode default: "
        "fe_frog/analysis/data/error_models.json)",
    )
    a = ap.parse_args(argv)
    quick = a.quick
    repeats = a.repeats or (1 if quick else 3)
    scenes = a.scenes or (["case4"] if quick else list(SCENES))
    t_start = time.perf_counter()

    def log(msg):
        print(f"{time.perf_counter() - t_start:7.1f}s  {msg}", flush=True)

    global REFERENCE, CROSS_CHECKS
    if quick:
        REFERENCE = {"model": "fe", "degree": 2, "cells": 16, "scheme": "sdirk2", "dt": 5e-3}
        CROSS_CHECKS = [{"model": "modal", "modes": 24, "scheme": "sdirk2", "dt": 5e-3}]
    cfgs = grid(quick)
    all_rows, refs, rats = {}, {}, {}
    for sc in scenes:
        ref, rows = run_study(sc, cfgs, repeats, log)
        refs[sc], all_rows[sc] = ref, rows
        rats[sc] = ratios(rows)
    report = {
        "provenance": {
            "command": " ".join(
                ["python", "benchmarks/accuracy_vs_cost.py", *(argv or sys.argv[1:])]
            ),
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} cores, "
            f"Python {platform.python_version()}",
            "repeats": repeats,
            "quick": quick,
        },
        "references": refs,
        "ratios": rats,
    }
    # the targets at 1e-3
    targets = {}
    for sc in scenes:
        r = rats[sc]["0.001"]
        fe = [
            r[f]["ratio_to_baseline"]
            for f in ("fe P1", "fe P2")
            if r.get(f) and "ratio_to_baseline" in r[f]
        ]
        red = [
            r[f]["ratio_to_baseline"]
            for f in ("modal", "lumped", "modal compiled", "lumped compiled")
            if r.get(f) and "ratio_to_baseline" in r[f]
        ]
        targets[f"{sc}: 1-D FE / baseline (target <= 1.0)"] = (
            f"{min(fe):.2f}" if fe else "not reached"
        )
        targets[f"{sc}: best reduced / baseline (target <= 0.05)"] = (
            f"{min(red):.2f}" if red else "not reached"
        )
    report["targets"] = targets
    report["pressure_savings"] = pressure_savings(all_rows)
    # whole-process times and tau_end scaling of the cheapest 1e-3 runs (first scene)
    sc0 = scenes[0]
    wp, ts = [], []
    for fam in ("baseline", "fe P1", "fe P2", "modal", "modal compiled"):
        best = cheapest(all_rows[sc0], 1e-3 if not quick else 1e-2, fam)
        if best is None:
            continue
        log(f"whole process + tau scaling: {best['label']}")
        w = whole_process(sc0, best, repeats)
        wp.append({"scene": sc0, "label": best["label"], "whole_s": w, "solve_s": best["solve_s"]})
        s = tau_scaling(sc0, best, repeats)
        ts.append({"label": best["label"], **s})
    report["whole_process"] = wp
    report["tau_scaling"] = ts
    if not quick:
        em = error_models(all_rows)
        cm = cost_models(all_rows)
        report["error_models"] = em
        report["cost_models"] = cm
        dest = (
            Path(a.error_models)
            if a.error_models
            else ROOT / "fe_frog" / "analysis" / "data" / "error_models.json"
        )
        write_error_models(dest, report, scenes)
        log(f"wrote {dest}")
    out = Path(a.out) if a.out else ROOT / "results" / "benchmarks" / ("quick" if quick else "")
    md = write_outputs(out, report, all_rows)
    print(markdown(report, {})[:6000])
    log(f"wrote {md}, {out / 'pareto.png'}")
    return 0


def write_error_models(path: Path, report: dict, scenes: list[str]) -> None:
    """The planner's data file: error and cost models with provenance."""
    fitted = {}
    for sc in scenes:
        g = Scene.from_dict(dict(SCENES[sc][0])).groups
        fitted[sc] = {
            "eps1": g["eps1"],
            "Bi": g["Bi"],
            "m0": g["m0"],
            "tau_end": SCENES[sc][1],
            "reference": report["references"][sc]["label"],
        }
    data = error_models_data(fitted, report["error_models"], report["cost_models"],
                             report["provenance"])  # fmt: skip
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    raise SystemExit(main())
