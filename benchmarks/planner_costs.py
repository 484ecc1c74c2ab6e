"""The planner's cost of the compiled FE loop, measured as accuracy_vs_cost.py measures costs.

The planner (:mod:`fe_frog.analysis.planner`) costs a candidate as steps x (a + b n) per
``model|scheme[|compiled]`` from ``fe_frog/analysis/data/error_models.json``. Until the FE model
ran on the compiled loop (:mod:`fe_frog.models.fe.banded`) the table had only its PETSc costs
(``fe|be`` ...). This script measures ``fe|be|compiled``, ``fe|bdf2|compiled`` and
``fe|sdirk2|compiled`` with ``accuracy_vs_cost.run_config`` (in process, the time loop
alone, on the benchmark's scenes) and fits them with its ``cost_models``. In the same
run, for the same-run ratios, it re-measures

* the PETSc FE loop (``engine = "python"``) on the same configurations, and
* the compiled modal loop (``modal|sdirk2|compiled``) at comparable unknowns,

and prints each stored entry against today's measurement (the drift of the machine
since the table was written). ``--write`` puts the three ``fe|*|compiled`` entries, and
a note of how they were measured, into the data file; nothing else in it changes. The
entries written are today's fits scaled by the same-run ratio of the stored PETSc entry
``fe|<scheme>`` to today's (at the median n of the runs): the planner compares costs
measured at different times, so what carries over from a loaded machine is the ratio of
the two FE loops measured side by side, not today's absolute times (``--raw`` writes
today's fits unscaled).

    python benchmarks/planner_costs.py [--repeats 3] [--scenes case4 fast] [--write]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import accuracy_vs_cost as avc  # noqa: E402

from fe_frog.analysis.planner import DATA_FILE  # noqa: E402

#: the FE configurations: the planner's small sizes (P1 4..64 cells, P2 2..32), each
#: scheme, and two steps of the benchmark's ladder (sdirk2: four, as its combo study)
FE_SIZES = [(1, c) for c in (4, 8, 16, 32, 64)] + [(2, c) for c in (2, 4, 8, 16, 32)]
DTS = {"be": avc.DT_LADDER[2:4], "bdf2": avc.DT_LADDER[2:4], "sdirk2": avc.DT_LADDER[1:5]}
MODAL_MODES = (2, 8, 32)


def configs() -> list[dict]:
    """The runs: compiled FE, PETSc FE on the same configurations, compiled modal."""
    out = []
    for scheme, dts in DTS.items():
        for degree, cells in FE_SIZES:
            for dt in dts:
                for engine in ("compiled", "python"):
                    out.append({"study": "combo", "model": "fe", "degree": degree, "cells": cells,
                                "scheme": scheme, "dt": dt, "engine": engine})  # fmt: skip
    for M in MODAL_MODES:
        for dt in DTS["sdirk2"]:
            out.append({"study": "combo", "model": "modal", "modes": M, "scheme": "sdirk2",
                        "dt": dt, "engine": "compiled"})  # fmt: skip
    return out


def measure(scenes: list[str], repeats: int) -> list[dict]:
    """Every configuration on every scene; the best solve time of ``repeats``, alternating."""
    rows = {}
    for _ in range(repeats):  # whole sweeps alternate: the machine's load hits all alike
        for sc in scenes:
            for k, cfg in enumerate(configs()):
                r = avc.run_config(sc, cfg)
                row = rows.setdefault((sc, k), {**cfg, "scene": sc, "solve_s": float("inf")})
                row.update(status=r["status"], steps=r["steps"], unknowns=r["unknowns"])
                row["solve_s"] = min(row["solve_s"], r["solve_s"])
    return list(rows.values())


def fit(rows: list[dict]) -> dict:
    """accuracy_vs_cost.cost_models of the rows, the PETSc FE rows keyed ``fe|<scheme>``."""
    keyed = [{**r, "engine": r["engine"] if r["engine"] == "compiled" else None} for r in rows]
    return avc.cost_models({"all": keyed})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenes", nargs="+", default=["case4", "fast"])
    ap.add_argument("--write", action="store_true", help="write fe|*|compiled into the data file")
    ap.add_argument("--raw", action="store_true", help="write today's fits, not scaled")
    a = ap.parse_args()
    t0 = time.perf_counter()
    rows = measure(a.scenes, a.repeats)
    today = fit(rows)
    stored = json.loads(DATA_FILE.read_text())
    print(f"cost per step a + b n (µs), scenes {a.scenes}, best of {a.repeats}, "
          f"{time.perf_counter() - t0:.0f} s")  # fmt: skip
    print(f"{'key':24s} {'points':>6s} {'a today':>9s} {'b today':>9s} {'a stored':>9s} "
          f"{'b stored':>9s}")  # fmt: skip
    for key in sorted(today):
        t, s = today[key], stored["cost"].get(key)
        st = f"{1e6 * s['a_s']:9.3f} {1e6 * s['b_s']:9.5f}" if s else f"{'-':>9s} {'-':>9s}"
        print(f"{key:24s} {t['points']:6d} {1e6 * t['a_s']:9.3f} {1e6 * t['b_s']:9.5f} {st}")
    print("\nsame-run ratios, per step at n unknowns (today's fits)")
    print(f"{'scheme':>7s} {'n':>5s} {'FE compiled':>12s} {'FE PETSc':>9s} {'PETSc/compiled':>15s} "
          f"{'modal compiled':>15s} {'FE/modal':>9s}")  # fmt: skip
    for scheme in DTS:
        for n in (9, 33, 65):
            c, p = today[f"fe|{scheme}|compiled"], today[f"fe|{scheme}"]
            m = today["modal|sdirk2|compiled"]
            tc, tp, tm = (x["a_s"] + x["b_s"] * n for x in (c, p, m))
            print(f"{scheme:>7s} {n:5d} {1e6 * tc:12.3f} {1e6 * tp:9.2f} {tp / tc:15.1f} "
                  f"{1e6 * tm:15.3f} {tc / tm:9.2f}")  # fmt: skip
    failed = [r for r in rows if r["status"] != "completed"]
    if failed:
        print(f"\n{len(failed)} runs did not complete (not fitted): "
              + ", ".join(avc.label(r) for r in failed[:6]))  # fmt: skip
    n_mid = float(statistics.median(r["unknowns"] for r in rows if r["model"] == "fe"))
    scale = {}
    for scheme in DTS:
        s, t = stored["cost"][f"fe|{scheme}"], today[f"fe|{scheme}"]
        ratio = (s["a_s"] + s["b_s"] * n_mid) / (t["a_s"] + t["b_s"] * n_mid)
        scale[scheme] = 1.0 if a.raw else ratio
    print(f"\nstored / today's PETSc FE cost at n = {n_mid:g}: "
          + ", ".join(f"{k} {v:.3f}" for k, v in scale.items()))  # fmt: skip
    if a.write:
        for scheme in DTS:
            key = f"fe|{scheme}|compiled"
            t = today[key]
            stored["cost"][key] = {"a_s": scale[scheme] * t["a_s"], "b_s": scale[scheme] * t["b_s"],
                                   "points": t["points"]}  # fmt: skip
        factors = ", ".join(f"{k} {v:.3f}" for k, v in scale.items())
        stored["provenance"]["cost_fe_compiled"] = {
            "command": "python benchmarks/planner_costs.py " + " ".join(sys.argv[1:]),
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "machine": f"{platform.machine()}, Python {platform.python_version()}",
            "how": "accuracy_vs_cost.run_config (the time loop alone) of the FE model on "
                   "the compiled loop, fitted by accuracy_vs_cost.cost_models"
                   + ("" if a.raw else ", scaled by the stored/today ratio of the PETSc FE "
                      f"cost measured in the same run ({factors})")
                   + "; the other entries are accuracy_vs_cost.py's",
        }  # fmt: skip
        DATA_FILE.write_text(json.dumps(stored, indent=1) + "\n")
        print(f"\nwrote {', '.join(f'fe|{s}|compiled' for s in DTS)} into {DATA_FILE}")


if __name__ == "__main__":
    main()
