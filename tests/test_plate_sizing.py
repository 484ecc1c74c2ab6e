"""Sizing the plate tier to accuracy.rtol (fe_frog/analysis/plate_sizing.py, docs/plate3d.md §6).

Where the planner keeps a plate model, it plans the time and thickness discretization as the
κ-scaled 1-D layer's (half of rtol) and refines the in-plane mesh by static lift-off solves
until their estimate fits the other half. Checked here against the truth: the planned plate
run against finer plate runs (2× in-plane and dt / 4; and 2× cells as well), the in-plane
estimate against the measured difference of the two in-plane meshes, a coarse mesh given
by the user reported as not meeting rtol, and the keys the user set kept.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_plate_layer_error import _p_series

from fe_frog.analysis.planner import plan_scene
from fe_frog.analysis.plate_sizing import FACTOR, SHARE_IN
from fe_frog.config.scene import Scene
from fe_frog.run import lift_off_samples

#: the unilateral cross-section with free ends, a wall-heated θ0 (it lifts off at τ = 0),
#: fields asked for (so the plate model is kept: the local P is the answer)
PLATE = {"model": "auto", "plane": "strain", "plate_mesh": "structured", "aspect": 1.0,
         "outputs": ["series", "fields"], "fields": True, "contact": "unilateral",
         "tau_end": 1.0, "output_dtau": 0.05, "theta0": "cosh(5 * x) / cosh(5)",
         "accuracy_rtol": 0.02, "accuracy_quantities": ["p_max"]}  # fmt: skip


def _max_p(a: np.ndarray, ref: np.ndarray) -> float:
    return abs(a[:, 1].max() - ref[:, 1].max()) / ref[:, 1].max()


def _series(a: np.ndarray, ref: np.ndarray) -> float:
    """max_τ |P_a − P_ref| / max P_ref at a's times (ref's steps divide a's)."""
    sel = np.isin(np.round(ref[:, 0], 9), np.round(a[:, 0], 9))
    assert sel.sum() == len(a)
    return float(np.abs(a[:, 1] - ref[sel, 1]).max() / ref[:, 1].max())


@pytest.mark.mpi
def test_the_sized_plate_meets_rtol_against_finer_runs(comm):
    """The planned plate2d run's max p agrees with finer runs to rtol, and the in-plane
    estimate is the measured in-plane difference (the lift-off sits at τ = 0, a static
    state). Observed: max p 1.0e-6 against 2× mesh_nz and dt / 4, 2.0e-3 with 2× cells as
    well (rtol 0.02); in-plane: measured 5.41e-4 against e = 5.41e-4 (ratio 1.000)."""
    plan = plan_scene(Scene.from_dict(PLATE), comm=comm, lift_off=lift_off_samples)
    sc = plan.scene
    assert sc["model"] == "plate2d" and "sizing" in plan.tier
    assert not any("not met" in w for w in plan.warnings), plan.warnings
    assert "sized to rtol = 0.02" in plan.one_line()
    assert all(np.isfinite(e) and e <= PLATE["accuracy_rtol"]
               for e in plan.predicted_error.values())  # fmt: skip
    # the plan set what the scene left open: cells, scheme, dt (the 1-D plan), mesh_nz
    assert {"cells", "scheme", "dt", "mesh_nz"} <= set(plan.choice)
    nz, dt = sc["mesh_nz"], sc["dt"]
    a = _p_series(comm, sc)
    finer = _p_series(comm, sc.replace(mesh_nz=2 * nz, dt=dt / 4))
    assert _max_p(a, finer) <= PLATE["accuracy_rtol"]  # observed 1.0e-6
    finest = _p_series(comm, sc.replace(mesh_nz=2 * nz, cells=2 * sc["cells"], dt=dt / 4))
    assert _max_p(a, finest) <= PLATE["accuracy_rtol"]  # observed 2.0e-3
    assert _series(a, finest) <= PLATE["accuracy_rtol"]  # observed 4.2e-3
    # the in-plane estimate against the same runs on the next in-plane mesh
    e = plan.tier["sizing"]["levels"][0]["e"]
    true = _series(a, _p_series(comm, sc.replace(mesh_nz=2 * nz)))
    assert 0.5 * e <= true <= FACTOR * e  # observed ratio 1.000


@pytest.mark.mpi
def test_a_coarse_mesh_given_by_the_user_is_reported_and_kept(comm):
    """mesh_nz = 1 as given (and cells, scheme, dt): the plan keeps every key the scene set,
    says that rtol is not met in the plane with the number, and the run's in-plane error is
    indeed above what the budget admits. Observed: e = 5.9e-4 (FACTOR × e = 1.2e-3 > 5e-4),
    measured 5.9e-4 (mesh_nz 1 against 4)."""
    over = {**PLATE, "accuracy_rtol": 1e-3, "mesh_nz": 1, "cells": 16, "scheme": "sdirk2",
            "dt": 0.05}  # fmt: skip
    plan = plan_scene(Scene.from_dict(over), comm=comm, lift_off=lift_off_samples)
    sc = plan.scene
    assert (sc["mesh_nz"], sc["cells"], sc["scheme"], sc["dt"]) == (1, 16, "sdirk2", 0.05)
    budget = SHARE_IN * over["accuracy_rtol"]
    est = plan.tier["sizing"]["estimate"]
    assert est > budget
    assert any("accuracy.rtol is not met in the plane" in w and f"{est:.2e}" in w
               and "as given" in w for w in plan.warnings)  # fmt: skip
    assert "NOT met" in plan.one_line()
    assert any("kept as given: mesh_nz" in r for r in plan.reasoning)
    true = _series(_p_series(comm, sc), _p_series(comm, sc.replace(mesh_nz=4)))
    assert true > budget / FACTOR  # observed 5.9e-4 > 2.5e-4


def test_where_the_sizing_does_not_apply_the_plan_says_so():
    """Bi_gap ≠ Bi: the layer's discretization does not carry over, the scene's is kept and
    the warning says why; without the lift-off hook the in-plane mesh is not sized."""
    plan = plan_scene(Scene.from_dict({**PLATE, "Bi_gap": 0.0, "cells": 8}))
    assert plan.scene["model"] == "plate2d" and plan.scene["cells"] == 8
    assert plan.scene["dt"] == Scene.from_dict(PLATE)["dt"]  # the scene's (default) step
    assert any("not sized with Bi_gap" in w and "not checked" in w for w in plan.warnings)
    assert "not sized" in plan.one_line()
    plan = plan_scene(Scene.from_dict(PLATE))  # no hook
    assert plan.scene["model"] == "plate2d" and "mesh_nz" not in plan.choice
    assert any("in-plane mesh is not sized (no lift-off hook" in w for w in plan.warnings)
    assert plan.choice["dt"] != Scene.from_dict(PLATE)["dt"]  # time + x are still sized


@pytest.mark.slow
def test_the_box_refines_its_in_plane_mesh_until_the_estimate_fits(comm):
    """The unilateral box, every face free (W = H = L), cells, scheme, dt as given: the scene's
    4 × 4 in-plane cells miss the budget (observed 2 × 5.3e-3 > 0.01), 8 × 8 fit (2 × 1.8e-3),
    and the runs on 8 × 8 and 16 × 16 differ by e (observed 1.81e-3 against e = 1.81e-3).
    The kept time and thickness keys miss their half of rtol, and the plan says so. Slow:
    26 s on the loaded 2-core machine (the plan 8 s, the 16 × 16 run 7-14 s)."""
    over = {**{k: v for k, v in PLATE.items() if k != "plane"}, "width_aspect": 1.0,
            "cells": 8, "scheme": "bdf2", "dt": 0.01}  # fmt: skip
    plan = plan_scene(Scene.from_dict(over), comm=comm, lift_off=lift_off_samples)
    sc = plan.scene
    assert sc["model"] == "plate3d" and (sc["cells"], sc["scheme"], sc["dt"]) == (8, "bdf2", 0.01)
    levels = plan.tier["sizing"]["levels"]
    budget = SHARE_IN * over["accuracy_rtol"]
    assert (levels[0]["mesh_ny"], levels[0]["mesh_nz"]) == (4, 4)
    assert FACTOR * levels[0]["e"] > budget and FACTOR * levels[1]["e"] <= budget
    assert (sc["mesh_ny"], sc["mesh_nz"]) == (8, 8)
    assert not any("not met in the plane" in w for w in plan.warnings)
    assert any("not met: time and thickness" in w for w in plan.warnings)
    true = _series(_p_series(comm, sc), _p_series(comm, sc.replace(mesh_ny=16, mesh_nz=16)))
    assert 0.5 * levels[1]["e"] <= true <= FACTOR * levels[1]["e"]  # observed ratio 1.00


def test_the_keys_given_for_the_box_are_the_sections_given_keys():
    """The sizing keeps the in-plane keys the scene set, as the tier's mesh sees them:
    the box's mesh_ny is not a key of its x-z sections (sides held, or the generalized
    plane-strain section), and it is the x-y section's mesh_nz (ends held)."""
    from fe_frog.analysis.plate_sizing import given_in_plane
    from fe_frog.analysis.tiers import _make, cheapest_tier

    box = {"model": "auto", "width_aspect": 2.0, "contact": "unilateral", "mesh_ny": 6,
           "plate_mesh": "structured", "fields": False, "outputs": ["series"]}  # fmt: skip
    sides_held = Scene.from_dict({**box, "sides": "constrained", "ends": "free"})
    tier = cheapest_tier(sides_held)
    assert tier.scene["model"] == "plate2d" and tier.scene["mesh_ny"] is None
    assert given_in_plane(sides_held, tier.keys) == []
    both = Scene.from_dict({**box, "sides": "constrained", "ends": "free", "mesh_nz": 3})
    assert given_in_plane(both, cheapest_tier(both).keys) == ["mesh_nz"]
    ends_held = Scene.from_dict({**box, "sides": "free", "ends": "constrained"})
    tier = cheapest_tier(ends_held)
    assert tier.scene["model"] == "plate2d" and tier.scene["mesh_nz"] == 6
    assert given_in_plane(ends_held, tier.keys) == ["mesh_nz"]
    free = Scene.from_dict({**box, "sides": "free", "ends": "free"})
    tier = cheapest_tier(free)
    assert tier.gps_keys is not None
    assert given_in_plane(free, _make(free, tier.gps_keys)[1]) == []
    assert given_in_plane(free, tier.keys) == ["mesh_ny"]  # the box itself
    plate = Scene.from_dict({**PLATE, "mesh_nz": 2})
    assert given_in_plane(plate, cheapest_tier(plate).keys) == ["mesh_nz"]
