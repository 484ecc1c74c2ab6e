"""Generalized plane strain as an inexact tier of the free box (fe_frog/analysis/tier_gps.py).

A unilateral box with free sides and ends has no exact cheaper tier. Its x-z section in
generalized plane strain (the W -> ∞ limit, docs/plate3d.md §4) misses the side zones'
lift-off; the planner estimates that error from static solves of the box and the section
at the κ-scaled layer's θ(x) (on each one's own mesh) and takes the section where the
estimate fits its share of accuracy.rtol and the 1-D layer does not. Here the estimate is
checked against the truth: the box and the section run on the same x-z grid and steps.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import run_cli

from fe_frog.analysis import tier_gps
from fe_frog.analysis.planner import limit_cycle_quantities, plan_scene
from fe_frog.analysis.tier_error import SHARE
from fe_frog.analysis.tier_gps import GPS_NAME
from fe_frog.analysis.tiers import _make, cheapest_tier
from fe_frog.config.scene import Scene
from fe_frog.run import lift_off_samples

#: the wide short box: W/L = 20, H/L = 1, every face free, h = L/4 in x, y and z; case 4
#: from rest, τ = 0 .. 1
WIDE = {"model": "auto", "plate_mesh": "structured", "cells": 8, "aspect": 1.0,
        "width_aspect": 20.0, "mesh_ny": 80, "mesh_nz": 4, "scheme": "bdf2", "dt": 0.01,
        "outputs": ["series"], "fields": False, "contact": "unilateral", "tau_end": 1.0,
        "output_dtau": 0.05}  # fmt: skip
#: the narrow box, W/L = 2, the same cells
NARROW = {**WIDE, "width_aspect": 2.0, "mesh_ny": 8}
#: the rtol of the decision tests: 0.5 × rtol = 2.5e-3 lies between the estimates of the
#: wide box (5.2e-4) and of the narrow one (4.6e-3), and below the 1-D layer's (2e-2)
RTOL = 5e-3


def _series(comm, scene: Scene) -> np.ndarray:
    """(τ, P [Pa]) of a run of ``scene`` at every step (dt = 0.01), the initial state too."""
    from fe_frog.run import make_model

    assert scene["model"] != "auto"
    m = make_model(comm, scene)
    P = scene.params.P_star
    rows = [(0.0, m.now.p * P)] + [(i.tau, i.p * P) for i in m.evolve(scene["tau_end"], 0.01)]
    m.destroy()
    return np.array(rows)


@pytest.mark.slow
@pytest.mark.mpi
def test_wide_box_takes_the_section_and_the_box_agrees_to_the_estimate(comm):
    """W/L = 20, H/L = 1: the 1-D layer's estimate (2e-2) does not fit 0.5 × rtol, the
    section's (5.2e-4) does, so the planner takes plate2d in generalized plane strain. The
    box and the section on the same x-z grid and steps differ by less than the estimate in
    P [Pa] over every step: observed 2.32e-4 against est 5.24e-4 (est/true = 2.26; e_g/true
    = 1.13)."""
    over = {**WIDE, "accuracy_rtol": RTOL}
    scene = Scene.from_dict(over)
    plan = plan_scene(scene, comm=comm, lift_off=lift_off_samples)
    t = plan.tier
    assert t["tier"] == GPS_NAME and not t["exact"] and t["full_model"] == "plate3d"
    assert plan.scene["model"] == "plate2d" and plan.scene["plane"] == "generalized"
    assert plan.scene["width_aspect"] is None and plan.scene["mesh_ny"] is None
    gps, layer = t["gps_estimate"], t["estimate"]
    assert layer["est"] > SHARE * RTOL >= gps["est"]  # the layer first: refused
    assert gps["steps_in_tension"] > 0 and gps["samples"] == min(16, gps["steps_in_tension"])
    assert any("the section is taken" in r and f"{gps['est']:.2e}" in r for r in plan.reasoning)
    assert any("the plate model is kept" in r for r in plan.reasoning)
    assert "estimated error against the box" in plan.one_line()
    assert plan.requested["rtol"] == RTOL
    # the section's own discretization: as given here (cells, dt, mesh_nz explicit)
    section = _make(scene, cheapest_tier(scene).gps_keys)[0]
    for k in ("cells", "mesh_nz", "dt", "scheme", "aspect", "ends"):
        assert plan.scene[k] == section[k]
    box = _series(comm, Scene.from_dict({**over, "model": "plate3d"}))
    sec = _series(comm, section)
    np.testing.assert_allclose(box[:, 0], sec[:, 0], rtol=0, atol=1e-12)
    true = float(np.abs(box[:, 1] - sec[:, 1]).max() / np.abs(box[:, 1]).max())
    assert 1e-5 < true <= gps["est"]  # not exact (the side zones lift off), but within it
    assert gps["e_g"] / true == pytest.approx(1.0, abs=0.25)  # observed 1.13


@pytest.mark.mpi
def test_tight_rtol_refuses_the_section_with_the_estimate(comm):
    """The same wide box at rtol = 1e-4: the section's estimate (5.2e-4) > 0.5 × rtol, the
    box is kept, and the reasoning says so with the number (consider() alone: the box's
    own sizing is tests/test_plate_sizing.py's)."""
    scene = Scene.from_dict({**WIDE, "accuracy_rtol": 1e-4})
    tier = cheapest_tier(scene)
    assert tier.gps_keys is not None and tier.layer_keys is not None
    got, est, gps, lines = tier_gps.consider(
        comm, scene, tier, 1e-4, ["p_max"], lift_off_samples, limit_cycle_quantities
    )
    assert got is tier and est is not None and gps is not None
    assert gps["est"] > SHARE * 1e-4
    assert gps["quantities"] == {"p_max": gps["e_g"]}
    assert any("the box is kept" in r and f"{gps['est']:.2e}" in r for r in lines)
    assert any(r.startswith("not taken: plate2d, generalized plane strain") for r in lines)


@pytest.mark.mpi
def test_narrow_box_refuses_the_section_with_the_estimate(comm):
    """W/L = 2 at the same rtol: the side zones are a large part of the wall, the section's
    estimate (4.6e-3) > 0.5 × rtol, and the planner keeps (and sizes) the box."""
    plan = plan_scene(Scene.from_dict({**NARROW, "accuracy_rtol": RTOL}), comm=comm,
                      lift_off=lift_off_samples)  # fmt: skip
    assert plan.scene["model"] == "plate3d" and plan.tier["tier"] == "plate3d"
    gps = plan.tier["gps_estimate"]
    assert gps["est"] > SHARE * RTOL and gps["width_aspect"] == 2.0
    assert any("the box is kept" in r and f"{gps['est']:.2e}" in r for r in plan.reasoning)
    assert "sizing" in plan.tier  # the kept box is sized as before


def test_wide_and_high_box_is_not_offered_the_section(monkeypatch):
    """W, H > WIDE_BOX: neither the layer nor the section is offered, and no estimate is
    computed (the W = H = 20 L box left steady sliding, which no static estimate sees)."""
    calls = []
    monkeypatch.setattr(tier_gps, "estimate_gps_error", lambda *a: calls.append(a))
    from fe_frog.analysis import tier_error

    monkeypatch.setattr(tier_error, "estimate_layer_error", lambda *a: calls.append(a))
    wide = Scene.from_dict({**WIDE, "aspect": 20.0, "accuracy_rtol": 0.5})
    tier = cheapest_tier(wide)
    assert tier.gps_keys is not None
    got, est, gps, lines = tier_gps.consider(None, wide, tier, 0.5, ["p_max"], lift_off_samples,
                                             limit_cycle_quantities)  # fmt: skip
    assert got is tier and est is None and gps is None and not calls
    assert any(f"{GPS_NAME} is not offered either" in r and "both > 8" in r for r in lines)
    assert tier_gps._wide(wide.replace(aspect=4.0)) is None  # 20 × 4: the estimate decides
    # 20 × 8 decays, but inside the stability analysis's margin: kept, as for the layer
    assert "linear stability analysis" in tier_gps._wide(wide.replace(aspect=8.0))


def test_the_section_is_offered_only_where_its_estimate_applies():
    """gps_keys: free sides, unilateral, series only, no friction_shear, no Bi_gap_law, no
    pressure-dependent Bi_contact; the rejection names the reason. Without the hook the
    planner keeps the box and says why."""
    base = Scene.from_dict(WIDE)
    t = cheapest_tier(base)
    assert t.gps_keys["plane"] == "generalized" and t.gps_keys["model"] == "plate2d"
    section = _make(base, t.gps_keys)[0]
    assert (section["aspect"], section["ends"], section["cells"], section["mesh_nz"]) == (
        1.0, "free", 8, 4)  # fmt: skip
    for extra, word in (({"friction_shear": True}, "couple"),
                        ({"Bi_gap_law": "4/(g + 0.5)"}, "Bi_gap_law"),
                        ({"Bi_contact": "2 + 3*p"}, "Bi_contact")):  # fmt: skip
        t = cheapest_tier(Scene.from_dict({**WIDE, **extra}))
        assert t.gps_keys is None
        assert any(r.startswith("plate2d, generalized") and word in r for r in t.rejected)
    fields = cheapest_tier(Scene.from_dict({**WIDE, "outputs": ["series", "fields"],
                                            "fields": True}))  # fmt: skip
    assert fields.gps_keys is None and fields.name == "plate3d"
    held = cheapest_tier(Scene.from_dict({**WIDE, "sides": "constrained"}))
    assert held.exact and held.gps_keys is None  # plane strain is exact there
    plan = plan_scene(Scene.from_dict({**WIDE, "accuracy_rtol": 0.5}))
    assert plan.scene["model"] == "plate3d" and plan.tier["gps_estimate"] is None
    assert any(f"the error of {GPS_NAME} is not estimated here" in r for r in plan.reasoning)


@pytest.mark.serial
def test_cli_plan_prints_the_section_estimate():
    """``fe-frog plan`` names the section, the estimate and the decision."""
    sets = [a for k, v in {**WIDE, "accuracy.rtol": RTOL}.items()
            for a in ("--set", f"{k}={json.dumps(v)}")]  # fmt: skip
    r = run_cli("plan", *sets)
    assert r.returncode == 0, r.stderr
    assert f"estimated error of {GPS_NAME} (the W -> ∞ section)" in r.stdout
    assert "the section is taken" in r.stdout and GPS_NAME in r.stdout
