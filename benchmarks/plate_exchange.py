"""The cost of a per-node exchange h(P), h(gap), and of wall layers, in the 2-D plate.

(docs/thermal-contact.md §9)

    .venv/bin/python benchmarks/plate_exchange.py [--cells 8] [--repeat 3] [--tau-end 1]

A free plate (H/L = 2, structured, ``cells`` across, as many along z) from rest under walls
at h_T = 2 cos 2τ, BDF2, dt = 2e-3: it lifts off at the corners. The same run with the
paper's exchange (Bi = 5), a constant ``Bi_contact`` (one operator per contact set), a
pressure law and a table h(P) with a gas-gap law at the open nodes (an operator per
iteration); and with a conducting steel layer behind every wall node (η = 0.6, perfect
contact, and on one side only: the per-node wall models of thermal-contact.md §9), and
with the pressure and gas-gap laws inside those layers (h iterated node by node). The
table gives the best of ``repeat`` wall-clock times, their ratio to the
first row in the same run, the heat operators built and the h iterations per step.
"""

from __future__ import annotations

import argparse
import time

from mpi4py import MPI

#: a 1 cm steel wall (its far side at h_T), 32 P1 cells across
STEEL = {"wall": "conducting", "wall_lambda": 21.0, "wall_a": 5.9e-6, "wall_thickness": 0.01}

CASES = (
    ("the paper (Bi = 5)", {}),
    ("Bi_contact = 2 (constant)", {"Bi_contact": 2.0}),
    ("Bi_contact = '2 + 3*p'", {"Bi_contact": "2 + 3*p"}),
    ("Bi_contact = [[0, 5], [1, 6], [3, 8]], Bi_gap_law = '0.5/(g + 0.1)'",
     {"Bi_contact": [[0.0, 5.0], [1.0, 6.0], [3.0, 8.0]], "Bi_gap_law": "0.5/(g + 0.1)"}),
    # a wall model behind every wall node (fe_frog/models/plate2d/layers.py)
    ("steel layers (32 cells), heat_partition = 0.6, Bi_contact = 4", {**STEEL,
     "heat_partition": 0.6, "Bi_contact": 4.0}),
    ("steel layers (32 cells), heat_partition = 'contact'", {**STEEL, "heat_partition": "contact"}),
    ("left: the paper's sink; right: steel layers, 'contact'",
     {"wall_right": {**STEEL, "heat_partition": "contact"}}),
    # the laws inside the layers (an operator per h iteration, as the sink's laws)
    ("steel layers, heat_partition = 0.6, Bi_contact = '2 + 3*p', Bi_gap_law = '0.5/(g + 0.1)'",
     {**STEEL, "heat_partition": 0.6, "Bi_contact": "2 + 3*p", "Bi_gap_law": "0.5/(g + 0.1)"}),
)  # fmt: skip


def run(cells: int, tau_end: float, extra: dict) -> tuple[float, dict, int]:
    """(seconds, describe(), steps) of one run."""
    from fe_frog.config.scene import Scene
    from fe_frog.run import make_model

    kw = {"model": "plate2d", "plate_mesh": "structured", "aspect": 2.0, "cells": cells,
          "mesh_nz": cells, "ends": "free", "h_T": "2*cos(2*tau)", "tau_end": tau_end,
          "dt": 2e-3, "scheme": "bdf2", "outputs": ["series"], "fields": False,
          **extra}  # fmt: skip
    t0 = time.perf_counter()
    m = make_model(MPI.COMM_WORLD, Scene.from_dict(kw))
    for _ in m.evolve():
        pass
    sec = time.perf_counter() - t0
    d = m.fe.describe()
    d["heat_operators_built"] = m.fe.heat.operators_built
    steps = m.counters.steps
    m.destroy()
    return sec, d, steps


def main() -> None:
    """Print the table (Markdown)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--tau-end", type=float, default=1.0)
    a = ap.parse_args()
    rows = []
    for name, extra in CASES:
        best = None
        for _ in range(a.repeat):
            r = run(a.cells, a.tau_end, extra)
            best = r if best is None or r[0] < best[0] else best
        rows.append((name, *best))
    base = rows[0][1]
    print(
        "| exchange | run [s] | ratio | heat operators built | h iterations / step "
        "| lagged stages |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for name, sec, d, steps in rows:
        ex = d.get("exchange", {})
        it = ex.get("iterations", 0) / max(steps, 1)
        print(
            f"| {name} | {sec:.2f} | {sec / base:.2f} | {d['heat_operators_built']} "
            f"| {it:.2f} | {d.get('heat_set_lagged', 0)} |"
        )


if __name__ == "__main__":
    main()
