"""The planner learns the plate tiers (fe_frog.analysis.tiers, docs/plate3d.md §6).

A ``model = "auto"`` scene with plate geometry gets the cheapest model that is exact for
it. Where the planner picks a cheaper tier, the test runs it against the full plate model
on the same (tensor) mesh and requires agreement to round-off: the identities behind it
(docs/plate3d.md §3: reciprocity for bilateral walls; a θ and u independent of y (z) when
the sides (ends) are held) hold discretely, so any error in the mapping (κ, the E1 → κE1
scaling, the rotated cross-section, the mesh counts) shows as an O(1) difference. Where
no cheaper tier is exact (unilateral contact with a free face pair: lift-off), the test
checks that the planner keeps the plate model and that the 1-D layer it rejected does
differ from the plate by more than the scene's rtol.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest
from conftest import run_cli

from fe_frog.analysis.planner import plan_scene
from fe_frog.analysis.tiers import cheapest_tier, is_plate_scene
from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError

NU = 0.3
K_ONE = (1.0 - 2.0 * NU) / (1.0 - NU)
K_TWO = 1.0 - 2.0 * NU

#: a small hexahedral box, series only; the explicit discretization keys are kept by the
#: planner, so the 1-D layer runs on the same x-nodes, scheme and step as the plate
BOX = {"model": "auto", "plate_mesh": "structured", "cells": 8, "degree": 1,
       "width_aspect": 1.0, "aspect": 1.0, "mesh_ny": 2, "mesh_nz": 2, "scheme": "bdf2",
       "dt": 0.01, "outputs": ["series"], "fields": False, "accuracy_rtol": 0.05}  # fmt: skip
TAU_END = 0.5


def _series(comm, scene: Scene, tau_end: float = TAU_END) -> np.ndarray:
    """(τ, ż, P [Pa], θ_wall) at the output times of a run of ``scene`` (no planning)."""
    from fe_frog.run import make_model

    assert scene["model"] != "auto"
    m = make_model(comm, scene)
    P_star = scene.params.P_star
    rows = [(i.tau, i.zdot, i.p * P_star, i.theta_wall) for i in m.evolve(tau_end, 0.125)]
    counters = getattr(getattr(m, "fe", None), "contact_updates", None)
    m.destroy()
    return np.array(rows), counters


def _full(over: dict, model: str) -> Scene:
    return Scene.from_dict({**over, "model": model})


def _close(a: np.ndarray, b: np.ndarray, rtol: float = 1e-9) -> None:
    np.testing.assert_allclose(a[:, 0], b[:, 0], rtol=0, atol=1e-12)
    for j in (1, 2, 3):
        np.testing.assert_allclose(a[:, j], b[:, j], rtol=rtol,
                                   atol=rtol * np.abs(b[:, j]).max())  # fmt: skip


@pytest.mark.mpi
@pytest.mark.parametrize("sides,ends,contact,kappa",
                         [("free", "free", "bilateral", K_TWO),
                          ("constrained", "free", "bilateral", K_ONE),
                          ("constrained", "constrained", "bilateral", 1.0),
                          ("constrained", "constrained", "unilateral", 1.0)])  # fmt: skip
def test_box_is_planned_to_the_kappa_scaled_1d_layer(comm, sides, ends, contact, kappa):
    """Bilateral walls (or every face pair held): the planner picks the 1-D layer (E1 → κE1),
    and its run is the box's in SI (ż, P [Pa], θ_wall) to round-off."""
    over = {**BOX, "contact": contact, "sides": sides, "ends": ends}
    plan = plan_scene(Scene.from_dict(over))
    assert plan.tier["tier"] == "the κ-scaled 1-D layer" and plan.tier["full_model"] == "plate3d"
    assert plan.scene["model"] == "fe" and plan.scene["cells"] == 8
    assert plan.tier["p_factor"] == pytest.approx(kappa, rel=1e-15)
    assert plan.scene.params.P_star == pytest.approx(kappa * _full(over, "plate3d").params.P_star)
    assert ("bilateral" if contact == "bilateral" else "every face pair held") in plan.one_line()
    one_d, _ = _series(comm, plan.scene)
    box, _ = _series(comm, _full(over, "plate3d"))
    assert np.ptp(box[:, 1]) > 1.0  # the plate slides: a transient, not a rest state
    _close(one_d, box)


@pytest.mark.mpi
@pytest.mark.parametrize("plane,kappa", [("strain", 1.0), ("generalized", K_ONE)])
def test_unilateral_cross_section_with_ends_held_is_the_1d_layer(comm, plane, kappa):
    """plate2d with the ends held and unilateral walls: θ stays θ(x), P is uniform, and the
    plate is the κ-scaled 1-D layer, unilateral contact included (κ = 1 in plane strain,
    (1 − 2ν)/(1 − ν) in generalized plane strain, whose width strain is uniform)."""
    over = {**BOX, "contact": "unilateral", "ends": "constrained", "plane": plane}
    for k in ("width_aspect", "mesh_ny"):
        over.pop(k)
    plan = plan_scene(Scene.from_dict(over))
    assert plan.tier["full_model"] == "plate2d" and plan.scene["model"] == "fe"
    assert plan.tier["p_factor"] == pytest.approx(kappa, rel=1e-15)
    assert "every face pair held" in plan.one_line()
    one_d, _ = _series(comm, plan.scene)
    plate, _ = _series(comm, _full(over, "plate2d"))
    _close(one_d, plate)


@pytest.mark.mpi
def test_unilateral_box_with_sides_held_is_planned_to_plane_strain(comm):
    """Unilateral, sides held, ends free: the plate lifts off at the ends, yet the box is its
    x-z cross-section exactly; the planner picks plate2d in plane strain on that grid."""
    over = {**BOX, "contact": "unilateral", "sides": "constrained", "mesh_nz": 4}
    plan = plan_scene(Scene.from_dict(over))
    assert plan.scene["model"] == "plate2d" and plan.scene["plane"] is None
    assert plan.tier["tier"] == "plate2d in plane strain"
    assert any("κ-scaled 1-D layer: unilateral" in r for r in plan.reasoning)
    two_d, updates = _series(comm, plan.scene)
    box, _ = _series(comm, _full(over, "plate3d"))
    assert updates > 0  # the contact set changed: lift-off happened
    _close(two_d, box)


@pytest.mark.mpi
def test_unilateral_box_with_ends_held_is_planned_to_the_rotated_cross_section(comm):
    """Ends held, sides free: the box is its x-y cross-section (aspect = W/L, the sides as its
    ends); W ≠ H, so a mix-up of the two shows."""
    over = {**BOX, "contact": "unilateral", "ends": "constrained", "width_aspect": 2.0,
            "mesh_ny": 8, "aspect": 0.5, "mesh_nz": 1}  # fmt: skip
    plan = plan_scene(Scene.from_dict(over))
    assert plan.scene["model"] == "plate2d" and plan.scene["aspect"] == 2.0
    assert plan.scene["ends"] == "free" and plan.scene["mesh_nz"] == 8
    two_d, updates = _series(comm, plan.scene)
    box, _ = _series(comm, _full(over, "plate3d"))
    assert updates > 0
    _close(two_d, box)


@pytest.mark.mpi
def test_unilateral_plate_with_a_free_pair_keeps_the_plate_model(comm):
    """Unilateral contact with free ends lifts off at the edges: no cheaper tier is exact, the
    planner keeps plate2d, and the 1-D layer it did not take differs by more than rtol."""
    over = {"model": "auto", "plane": "strain", "plate_mesh": "structured", "cells": 8,
            "aspect": 1.0, "scheme": "bdf2", "dt": 0.01, "outputs": ["series"], "fields": False,
            "contact": "unilateral", "accuracy_rtol": 1e-3}  # fmt: skip
    plan = plan_scene(Scene.from_dict(over))
    assert plan.scene["model"] == "plate2d" and plan.tier["tier"] == "plate2d"
    # the kept keys (8 cells, bdf2, dt = 0.01) miss the 1-D plan's half of rtol, and without
    # the lift-off hook the in-plane mesh is not sized (tests/test_plate_sizing.py)
    assert any("accuracy.rtol is not met: time and thickness" in w for w in plan.warnings)
    assert any("in-plane mesh is not sized" in w for w in plan.warnings)
    layer = cheapest_tier(Scene.from_dict({**over, "contact": "bilateral"}))
    assert layer.name == "the κ-scaled 1-D layer"  # the tier the lift-off rules out
    one_d, _ = _series(comm, layer.scene.replace(model="fe"), tau_end=1.0)
    plate, updates = _series(comm, plan.scene, tau_end=1.0)
    assert updates > 0
    rel = np.abs(plate[1:, 2] - one_d[1:, 2]).max() / np.abs(plate[1:, 2]).max()
    assert rel > over["accuracy_rtol"]
    # the 3-D box with every face free and unilateral walls is kept too
    box = plan_scene(Scene.from_dict({**BOX, "contact": "unilateral"}))
    assert box.scene["model"] == "plate3d"
    assert any("generalized plane strain" in r for r in box.reasoning)


def test_tier_decisions_and_bad_input(tmp_path):
    """The decision table of docs/plate3d.md §6 and the keys that make a plate scene."""
    assert not is_plate_scene(Scene.from_dict({"model": "auto"}))
    assert is_plate_scene(Scene.from_dict({"model": "auto", "plane": "strain"}))
    # aspect and ends have defaults and `fe-frog scene` writes them for every scene: alone
    # they do not make a plate scene, so a written-out 1-D scene loads back as one
    assert not is_plate_scene(Scene.from_dict({"model": "auto", "aspect": 2.0, "ends": "free"}))
    (tmp_path / "s.toml").write_text(Scene.from_toml("default").to_toml())
    again = Scene.from_toml(tmp_path / "s.toml")
    assert again["model"] == "auto" and "aspect" in again.explicit
    assert not is_plate_scene(again)
    fields = {"model": "auto", "width_aspect": 2.0, "contact": "bilateral"}  # fields default on
    assert cheapest_tier(Scene.from_dict(fields)).scene["model"] == "plate3d"
    gps = {"model": "auto", "plane": "generalized", "ends": "constrained", "outputs": ["series"]}
    t = cheapest_tier(Scene.from_dict(gps))  # unilateral, every pair held: exact 1-D layer
    assert t.p_factor == pytest.approx(K_ONE) and t.scene["model"] == "auto"
    assert t.scene.groups["eps1"] == pytest.approx(K_ONE * 800.0)
    assert t.scene.groups["m0"] == pytest.approx(0.14 / K_ONE)
    # SI inputs scale with E1 by themselves: the groups come out the same
    si = cheapest_tier(Scene.from_dict({**gps, "m": 1.0, "F_star": 2e6}))
    base = Scene.from_dict({**gps, "m": 1.0, "F_star": 2e6}).groups
    assert si.scene.groups["eps1"] == pytest.approx(K_ONE * base["eps1"])
    assert si.scene.groups["m0"] == pytest.approx(base["m0"] / K_ONE)
    assert si.scene.groups["gamma"] == pytest.approx(K_ONE * base["gamma"])
    with pytest.raises(ParameterError, match="describe different plates"):
        Scene.from_dict({"model": "auto", "plane": "strain", "sides": "free"})
    with pytest.raises(ParameterError, match="sides"):
        Scene.from_dict({"model": "fe", "sides": "free"})


@pytest.mark.serial
def test_cli_plan_and_run_say_which_tier(tmp_path):
    """``fe-frog plan`` names the tier and the reason; ``fe-frog run`` prints the one-line plan
    and records the tier in summary.json."""
    import json

    sets = ["--set", "model='auto'", "--set", "width_aspect=1.0", "--set", "contact='bilateral'",
            "--set", "outputs=['series']", "--set", "accuracy.rtol=0.05", "--set",
            "tau_end=1.0", "--set", "plots=false"]  # fmt: skip
    r = run_cli("plan", *sets)
    assert r.returncode == 0, r.stderr
    assert "κ-scaled 1-D layer" in r.stdout and "reciprocity" in r.stdout
    assert "width_aspect removed from the scene" in r.stdout
    r = run_cli("run", *sets, "--out", str(tmp_path / "run"))
    assert r.returncode == 0, r.stderr
    assert "planned: the κ-scaled 1-D layer (κ = 0.4) for the plate3d scene" in r.stderr
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["planner"]["tier"]["full_model"] == "plate3d"
    assert s["planner"]["tier"]["p_factor"] == pytest.approx(K_TWO)


def test_a_sweep_chain_of_plate_scenes_keeps_each_points_own_scaled_physics():
    # a chain shares one discretization (its costliest point's), but the κ-scaled layer's
    # E1 and groups belong to each point: sharing them would run every point at one eps1
    from fe_frog.studies.sweep import sweep_from_dict

    plate = {"width_aspect": 2.0, "contact": "bilateral", "outputs": ["series"],
             "fields": False, "tau_end": 5.0}  # fmt: skip
    spec = sweep_from_dict({"sweep": {"model": "auto", "set": plate, "initial": "continue",
                                      "along": "eps1", "grid": {"eps1": [400.0, 700.0]}}},
                           source="test")  # fmt: skip
    assert len(spec.points) == 2
    for pt in spec.points:
        alone = plan_scene(Scene.from_dict({**plate, "model": "auto", "eps1": pt.params["eps1"]}),
                           comm=MPI.COMM_SELF).scene  # fmt: skip
        assert pt.scene["model"] != "auto" and pt.scene.groups == pytest.approx(alone.groups)
        assert pt.scene["E1"] == pytest.approx(alone["E1"])
    dts = {pt.scene["dt"] for pt in spec.points}
    assert len(dts) == 1  # the chain's one discretization
