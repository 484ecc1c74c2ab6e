"""The dynamic quarter box of the converged case-4 regime study (§6).

benchmarks/plate3d_regime_converged.py runs the unilateral box with every face free on its
quarter y < W/2, z < H/2 (rollers on the symmetry planes, the mesh put into the plate3d
model by ``quarter_mesh``). That relies on the whole box's run staying symmetric through
the contact-set changes of the lift-off, checked here against the whole box itself, on a
run that does lift off (its p̄ departs from the bilateral box's κ θ̄).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from fe_frog.config.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
RUN = {"model": "plate3d", "plate_mesh": "structured", "cells": 4, "dt": 0.01,
       "scheme": "bdf2", "tau_end": 0.1, "output_dtau": 0.05, "fields": False,
       "outputs": ["series"]}  # fmt: skip


def _p(comm, scene: Scene) -> np.ndarray:
    from fe_frog.run import make_model

    m = make_model(comm, scene)
    p = [m.now.p] + [i.p for i in m.evolve(scene["tau_end"], scene["output_dtau"])]
    m.destroy()
    return np.array(p)


def test_the_quarter_run_is_the_whole_box_run(comm):
    """Case 4 from rest, τ ≤ 0.1 (the layer's error peaks at τ = 0.03), W = H = L, 4 cells
    in x, the whole box 4 × 4 in y, z against its quarter 2 × 2 on the benchmark's hook:
    p̄ agrees to round-off (observed 1.4e-15 of max p̄) while the lift-off moves p̄ off the
    bilateral κ θ̄ (observed 3.3e-2 of max p̄ over τ ≤ 0.1)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from plate3d_regime_converged import quarter_mesh
    finally:
        sys.path.pop(0)
    whole = Scene.from_dict({**RUN, "contact": "unilateral", "width_aspect": 1.0,
                             "aspect": 1.0, "mesh_ny": 4, "mesh_nz": 4})  # fmt: skip
    p_whole = _p(comm, whole)
    p_bil = _p(comm, whole.replace(contact="bilateral"))
    quarter = whole.replace(width_aspect=0.5, aspect=0.5, mesh_ny=2, mesh_nz=2,
                            sides="constrained", ends="constrained")  # fmt: skip
    line = np.linspace(0.0, 0.5, 3)
    with quarter_mesh(np.linspace(-1.0, 1.0, 5), line, line):
        p_quarter = _p(comm, quarter)
    scale = np.abs(p_whole).max()
    assert np.abs(p_quarter - p_whole).max() <= 1e-13 * scale
    assert np.abs(p_whole - p_bil).max() >= 3e-3 * scale  # it lifts off
