"""The cost of Bi_gap at the open wall nodes of the 2-D plate (docs/plate2d.md §2).

    .venv/bin/python benchmarks/plate2d_gap.py [--cells 8] [--repeat 3]

A free plate (H/L = 2, structured, ``cells`` across, as many along z per unit) starts
cold (θ0 = −1) under walls at h_T = 2 cos 2τ, τ ∈ [0, 6], BDF2, dt = 2e-3: it closes,
lifts off at the corners, leaves both walls and comes back. The same run with
``Bi_gap = Bi`` (the constant heat operator) and ``Bi_gap = 1`` (a Robin operator per
active set); the table gives the best of ``repeat`` wall-clock times, their ratio in the
same run, and the heat operators assembled and factorized.
"""

from __future__ import annotations

import argparse
import time

from mpi4py import MPI


def run(cells: int, Bi_gap: float | None) -> tuple[float, dict, list]:
    """(seconds, describe(), the contact events) of one run."""
    from fe_frog.config.scene import Scene
    from fe_frog.run import make_model

    kw = {"model": "plate2d", "plate_mesh": "structured", "aspect": 2.0, "cells": cells,
          "mesh_nz": cells, "ends": "free", "theta0": -1.0, "h_T": "2*cos(2*tau)",
          "tau_end": 6.0, "dt": 2e-3, "scheme": "bdf2", "outputs": ["series"],
          "fields": False}  # fmt: skip
    if Bi_gap is not None:
        kw["Bi_gap"] = Bi_gap
    t0 = time.perf_counter()
    m = make_model(MPI.COMM_WORLD, Scene.from_dict(kw))
    events = [(round(i.tau, 4), i.event) for i in m.evolve() if i.event]
    sec = time.perf_counter() - t0
    d = m.describe()
    d["heat_operators_built"] = m.fe.heat.operators_built
    m.destroy()
    return sec, d, events


def main() -> None:
    """Print the table (Markdown)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    rows = []
    for Bi_gap in (None, 1.0):
        best = None
        for _ in range(a.repeat):
            r = run(a.cells, Bi_gap)
            best = r if best is None or r[0] < best[0] else best
        rows.append((Bi_gap, *best))
    base = rows[0][1]
    print("| Bi_gap | run [s] | ratio | heat operators built | open-set assemblies "
          "| lagged stages | events |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for Bi_gap, sec, d, ev in rows:
        built = d.get("heat_operators_built", "")
        print(f"| {'Bi' if Bi_gap is None else Bi_gap:} | {sec:.2f} | {sec / base:.2f} "
              f"| {built} | {d.get('open_heat_operators', 0)} | {d.get('heat_set_lagged', 0)} "
              f"| {', '.join(e for _, e in ev)} |")


if __name__ == "__main__":
    main()
