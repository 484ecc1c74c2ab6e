"""What the inexact-tier benchmarks share: a row's estimate columns and the scene loop.

``plate_layer_error.py`` (the κ-scaled 1-D layer) and ``plate_gps_error.py`` (the
generalized plane-strain section) each compare a planner estimate with the truth of a
real plate run per scene; this module holds the columns they both write and their
``main``.
"""

import argparse
import math
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
QUANTITIES = ("p_max", "zdot_max", "period")


def run_series(comm, scene, every: str) -> tuple[np.ndarray, float]:
    """(τ, ż, p̄) of a plate run from rest, one row per ``scene[every]`` (its wall time)."""
    from fe_frog.run import make_model

    t0 = time.perf_counter()
    m = make_model(comm, scene)
    rows = [(0.0, m.now.zd, m.now.p)]
    rows += [(i.tau, i.zdot, i.p) for i in m.evolve(scene["tau_end"], scene[every])]
    m.destroy()
    return np.array(rows), time.perf_counter() - t0


def estimate_columns(est: dict, true: dict, true_key: str, t_run: float, run_key: str) -> dict:
    """est_/true_ per quantity, the estimate and its ratio to the truth, the cost.

    ``true_key``: the truth the estimate is held against (``true[true_key]``); ``t_run``:
    the plate run's wall time, saved as ``run_key``.
    """
    row = {}
    for q in QUANTITIES:
        e = est["quantities"][q]
        row[f"est_{q}"] = math.nan if e is None else e
        row[f"true_{q}"] = true[q]
    row.update({"est": est["est"], "est_over_true_p": est["est"] / true[true_key],
                "seconds_estimate": est["seconds"], run_key: t_run,
                "cost_ratio": est["seconds"] / t_run})  # fmt: skip
    return row


def main(compare, scenes: dict, base: dict, cols: tuple, csv_name: str, doc: str) -> None:
    """Run ``compare(comm, scene)`` per scene, print a row each, write ``csv_name``."""
    from mpi4py import MPI

    from fe_frog.output.series import write_records

    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="*", default=list(scenes))
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks"))
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    rows = []
    if comm.rank == 0:
        print("scene", *cols, sep=" | ")
    for name in args.scenes:
        row = {"scene": name, **compare(comm, {**base, **scenes[name]})}
        rows.append(row)
        if comm.rank == 0:
            print(name, *(f"{row[c]:.3g}" for c in cols), sep=" | ", flush=True)
    if comm.rank == 0:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_records(out / csv_name, rows)
        print(f"wrote {out / csv_name}")
