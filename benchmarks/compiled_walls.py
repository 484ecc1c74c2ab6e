"""The thermal-contact options on the compiled loop against the Python loop.

Case 4 from rest (m0 = 0.14, Bi = 5, ε1 = 800), BDF2, dt = 2e-3, τ = 0 .. ``--tau-end``
(outputs every 0.5), for each model (lumped; modal, 8 modes; fe, 16 P1 cells) and each
wall option: the paper's walls (the baseline), ``heat_partition = 0.8``, ``Bi_contact =
"1 + 4*p**0.95"`` (the secant iteration on h(p)), the table ``[[0, 1], [1, 5], [3, 8]]``,
a gas gap ``Bi_gap_law = "0.3/(g + 0.1)"`` with h_T = 2 cos 2τ (located contact loss
and closure), and conducting steel walls (32 cells) behind ``Bi_contact = "2 + 3*p"`` with
η = 0.6, and in perfect contact (``heat_partition = "contact"``), and walls that differ
(``wall_right``: the paper's sink on the left, §11's 1 cm steel layer behind Bi_contact = 5
on the right; and h(p) = 2 + 3 p on the left with a steel layer behind h(p) = 1 + 4 p,
η = 0.6, on the right: two layers' worth of work and the joint secant). Each run is timed on
both engines in the same process (the whole ``evolve``, best of ``--repeats``). The
table gives the time per step, the compiled loop against the Python loop on that scene
(both through ``evolve``, a StepInfo per step), the compiled run through
``evolve_blocks`` (the rows as arrays: the loop's own cost), and that against the
paper's walls of the same model (what the wall stage costs in C).

    python benchmarks/compiled_walls.py [--repeats 3] [--tau-end 8] [--models lumped modal fe]
"""

from __future__ import annotations

import argparse
import time

from mpi4py import MPI

from fe_frog.config.scene import Scene
from fe_frog.models import make_coupler
from fe_frog.models.compiled import CompiledCoupler

BASE = {"scheme": "bdf2", "dt": 2e-3, "output_dtau": 0.5, "modes": 8, "cells": 16,
        "outputs": ["series"], "plots": False, "checkpoint": False}  # fmt: skip
#: steel walls as thick as L, 32 cells (docs/thermal-contact.md §7)
WALL = {"wall": "conducting", "wall_lambda": 50.0, "wall_a": 1.2e-5, "wall_thickness": 0.01}
#: §11's steel: λ = 21 W/(m K), a = 5.9e-6 m²/s, 1 cm (the right wall of a brake)
STEEL = {"wall": "conducting", "wall_lambda": 21.0, "wall_a": 5.9e-6, "wall_thickness": 0.01}
OPTIONS = {
    "the paper's walls": {},
    "heat_partition = 0.8": {"heat_partition": 0.8},
    "Bi_contact = 1 + 4*p**0.95": {"Bi_contact": "1 + 4*p**0.95"},
    "Bi_contact = table": {"Bi_contact": [[0.0, 1.0], [1.0, 5.0], [3.0, 8.0]]},
    "Bi_gap_law, loss/closure": {"h_T": "2*cos(2*tau)", "Bi_gap_law": "0.3/(g + 0.1)",
                                 "Bi_contact": 4.0},
    "conducting, h(p), 0.6": {**WALL, "Bi_contact": "2 + 3*p", "heat_partition": 0.6},
    "conducting, contact": {**WALL, "heat_partition": "contact"},
    "wall_right: sink | steel": {"wall_right": {**STEEL, "Bi_contact": 5.0}},
    "wall_right: h(p) | steel h(p)": {"Bi_contact": "2 + 3*p", "heat_partition": 0.8,
                                      "wall_right": {**STEEL, "Bi_contact": "1 + 4*p",
                                                     "heat_partition": 0.6}},
}  # fmt: skip


def timed(model: str, engine: str, kw: dict, repeats: int, blocks: bool = False):
    """(best time of evolve [s], steps, h(p) iterations per step) of one scene.

    ``blocks``: ``evolve_blocks`` (the rows as arrays, no StepInfo per step: the loop's
    own cost) instead of ``evolve``.
    """
    best, steps, its = float("inf"), 0, 0.0
    for _ in range(repeats):
        m = make_coupler(MPI.COMM_SELF, Scene.from_dict({**BASE, "model": model, **kw,
                                                         "engine": engine}))  # fmt: skip
        assert isinstance(m, CompiledCoupler) == (engine == "compiled")
        t = time.perf_counter()
        for _ in m.evolve_blocks(columns=[0]) if blocks else m.evolve():
            pass
        best = min(best, time.perf_counter() - t)
        steps = m.counters.steps
        its = m.counters.extra.get("exchange_iterations", 0) / max(steps, 1)
    return best, steps, its


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tau-end", type=float, default=8.0)
    ap.add_argument("--models", nargs="+", default=["lumped", "modal", "fe"])
    args = ap.parse_args()
    BASE["tau_end"] = args.tau_end
    print(f"{'model':7s} {'option':30s} {'steps':>6s} {'it/step':>7s} {'python':>9s} "
          f"{'compiled':>9s} {'speed-up':>9s} {'blocks':>9s} {'vs paper':>9s}")  # fmt: skip
    print(f"{'':7s} {'':30s} {'':>6s} {'':>7s} {'[µs/step]':>9s} {'[µs/step]':>9s} {'':>9s} "
          f"{'[µs/step]':>9s}")  # fmt: skip
    for model in args.models:
        paper = None
        for name, kw in OPTIONS.items():
            tp, steps, its = timed(model, "python", kw, args.repeats)
            tc, steps_c, _ = timed(model, "compiled", kw, args.repeats)
            tb, steps_b, _ = timed(model, "compiled", kw, args.repeats, blocks=True)
            assert steps == steps_c == steps_b
            paper = tb if paper is None else paper
            print(f"{model:7s} {name:30s} {steps:6d} {its:7.2f} {1e6 * tp / steps:9.2f} "
                  f"{1e6 * tc / steps:9.3f} {tp / tc:8.1f}x {1e6 * tb / steps:9.3f} "
                  f"{tb / paper:8.2f}x", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
