"""Cost per step of walls that differ (``wall_right``) in the reduced models, walls alike beside.

    .venv/bin/python benchmarks/wall_right_reduced.py [--reps 3] [--tau-end 4]

Case 4 (BDF2, dt = 2e-3, the Python loop; benchmarks/compiled_walls.py times wall_right compiled),
CPU time per step (best of ``reps``), for the modal model (16 modes; 16 + 16 with
``wall_right``), the lumped model and the FE model (P1, 64 cells). The rows with walls
alike are the baseline of the same run. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import time

from mpi4py import MPI

from fe_frog.config.scene import Scene
from fe_frog.models import make_coupler

#: a 1 cm steel layer (docs/thermal-contact.md §7, §11)
STEEL = {"wall": "conducting", "wall_lambda": 21.0, "wall_a": 5.9e-6, "wall_thickness": 0.01}
ROWS = [
    ("modal", "sinks alike, Bi_contact = 5", {"Bi_contact": 5.0}),
    ("modal", "right sink Bi_contact = 1 (wall_right)", {"wall_right": {"Bi_contact": 1.0}}),
    ("modal", "steel layers alike", {**STEEL, "Bi_contact": 5.0}),
    ("modal", "right steel layer (wall_right)", {"wall_right": {**STEEL, "Bi_contact": 5.0}}),
    ("lumped", "steel layers alike", {**STEEL, "Bi_contact": 5.0}),
    ("lumped", "right steel layer (wall_right)", {"wall_right": {**STEEL, "Bi_contact": 5.0}}),
    ("fe", "steel layers alike", {**STEEL, "Bi_contact": 5.0}),
    ("fe", "right steel layer (wall_right)", {"wall_right": {**STEEL, "Bi_contact": 5.0}}),
]


def per_step(model: str, kw: dict, reps: int, tau_end: float) -> float:
    """Best CPU seconds per step over ``reps`` runs."""
    base = {"model": model, "engine": "python", "outputs": ["series"], "fields": False,
            "plots": False, "checkpoint": False, "error_estimate": False,
            "tau_end": tau_end}  # fmt: skip
    best = float("inf")
    for _ in range(reps):
        scene = Scene.from_toml("case4", overrides=list({**base, **kw}.items()))
        m = make_coupler(MPI.COMM_SELF, scene)
        t0 = time.process_time()
        n = sum(1 for _ in m.evolve())
        best = min(best, (time.process_time() - t0) / n)
        m.destroy()
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--tau-end", type=float, default=4.0)
    args = ap.parse_args()
    print("| model | walls | µs / step | against walls alike |")
    print("|---|---|---|---|")
    alike = {}
    for model, name, kw in ROWS:
        t = per_step(model, kw, args.reps, args.tau_end) * 1e6
        walls = kw.get("wall_right", kw)
        key = (model, "steel" if "wall" in walls else "sink")
        ratio = f"{t / alike[key]:.2f}x" if "wall_right" in kw and key in alike else "1 (baseline)"
        if "wall_right" not in kw:
            alike[key] = t
        print(f"| {model} | {name} | {t:.1f} | {ratio} |", flush=True)


if __name__ == "__main__":
    main()
