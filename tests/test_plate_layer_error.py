"""The error model of the inexact tier (fe_frog/analysis/tier_error.py, docs/plate3d.md §6).

A unilateral plate with free ends (or a free box) lifts off at the edges, so the κ-scaled
1-D layer is not exact for it. The planner estimates the layer's error from static plate
solves for the layer's own θ(x) and takes the layer when the estimate fits its share of
accuracy.rtol. Here the estimate is checked against the truth: the full plate model run
on the same mesh and steps, whose p̄ is compared with the layer's κ p (and with the
planned layer's, which is what a user gets).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import run_cli

from fe_frog.analysis.planner import limit_cycle_quantities, plan_scene
from fe_frog.analysis.tier_error import FACTOR, SHARE, _run_scene, estimate_layer_error
from fe_frog.analysis.tiers import _one_d_keys, cheapest_tier, plate_kappa
from fe_frog.config.scene import Scene
from fe_frog.run import lift_off_samples

#: the unilateral cross-section with free ends (case 4 from rest, τ = 0 .. 1)
PLATE2D = {"model": "auto", "plane": "strain", "plate_mesh": "structured", "cells": 8,
           "aspect": 1.0, "scheme": "bdf2", "dt": 0.01, "outputs": ["series"],
           "fields": False, "contact": "unilateral", "tau_end": 1.0,
           "output_dtau": 0.05}  # fmt: skip
#: the unilateral box, every face free, h = L/4
BOX = {**{k: v for k, v in PLATE2D.items() if k != "plane"}, "width_aspect": 1.0,
       "mesh_ny": 4, "mesh_nz": 4}  # fmt: skip


def _p_series(comm, scene: Scene) -> np.ndarray:
    """(τ, P [Pa]) of a run of ``scene`` (no planning), the initial state included."""
    from fe_frog.run import make_model

    assert scene["model"] != "auto"
    m = make_model(comm, scene)
    P = scene.params.P_star
    rows = [(0.0, m.now.p * P)]
    rows += [(i.tau, i.p * P) for i in m.evolve(scene["tau_end"], scene["output_dtau"])]
    m.destroy()
    return np.array(rows)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """max_τ |P_a − P_b| / max P_a, on the same output times."""
    np.testing.assert_allclose(a[:, 0], b[:, 0], rtol=0, atol=1e-12)
    return float(np.abs(a[:, 1] - b[:, 1]).max() / np.abs(a[:, 1]).max())


@pytest.mark.mpi
@pytest.mark.parametrize("over,full", [(PLATE2D, "plate2d"), (BOX, "plate3d")])
def test_loose_rtol_takes_the_layer_and_the_plate_agrees_to_rtol(comm, over, full):
    """rtol = 0.05: the estimate fits, the planner takes the inexact 1-D layer, and the full
    plate model on the same mesh agrees with the planned layer to rtol (and to the
    estimate) in P [Pa] over the run."""
    over = {**over, "accuracy_rtol": 0.05}
    plan = plan_scene(Scene.from_dict(over), comm=comm, lift_off=lift_off_samples)
    t = plan.tier
    assert t["tier"] == "the κ-scaled 1-D layer" and not t["exact"] and t["full_model"] == full
    assert plan.scene["model"] == "fe"
    est = t["estimate"]
    assert est["est"] <= SHARE * over["accuracy_rtol"]
    assert any("the layer is taken" in r for r in plan.reasoning)
    assert "estimated lift-off error" in plan.one_line()
    plate = _p_series(comm, Scene.from_dict({**over, "model": full}))
    # the planned layer (its own discretization: P2 on the 8 cells) against the plate run:
    # observed 1.2e-2 (plate2d), 1.7e-2 (box): lift-off and the plate's P1 error together
    assert _rel(plate, _p_series(comm, plan.scene)) <= over["accuracy_rtol"]
    # the layer on the plate's x-nodes and steps: the model error alone, which the estimate
    # is for; observed 3.9e-3 (est 7.6e-3), box 9.3e-3 (est 1.8e-2)
    scene = Scene.from_dict(over)
    k = plate_kappa(scene)
    plate_tier = cheapest_tier(scene).scene
    rel = _rel(plate, _p_series(comm, _run_scene(scene, _one_d_keys(scene, k, "fe"), plate_tier)))
    assert 1e-4 < rel <= est["est"]  # it does lift off: the layer is not exact here


@pytest.mark.mpi
@pytest.mark.parametrize("extra", [{}, {"theta0": "cosh(5 * x) / cosh(5)"}])
def test_static_estimate_against_the_measured_error_on_the_same_nodes(comm, extra):
    """e_p (before the safety factor) against the measured max_τ |p̄ − κ p_1D| / max p̄ of
    the layer on the plate's x-nodes and steps: the static lift-off term for the layer's
    θ(x) is the error when the exchange is uniform (Bi_gap = Bi). Observed ratio 0.983
    from rest; 1.000 with a wall-heated θ0, which lifts off at τ = 0 only (the initial
    state must be screened too)."""
    scene = Scene.from_dict({**PLATE2D, **extra})
    tier = cheapest_tier(scene)
    k = plate_kappa(scene)
    est = estimate_layer_error(comm, scene, tier.scene, k, ["p_max"], lift_off_samples,
                               limit_cycle_quantities)  # fmt: skip
    plate = _p_series(comm, tier.scene)
    layer = _p_series(comm, _run_scene(scene, _one_d_keys(scene, k, "fe"), tier.scene))
    true = _rel(plate, layer)  # the layer's P [Pa] is the plate's p̄ P*: κ p_1D
    assert est["e_p"] / true == pytest.approx(1.0, abs=0.2)  # observed 0.983, 1.000
    assert est["quantities"]["p_max"] == est["e_p"]
    assert est["est"] == pytest.approx(FACTOR * est["e_p"], rel=1e-14)
    assert est["steps_in_tension"] > 0 and est["samples"] == min(16, est["steps_in_tension"])


@pytest.mark.mpi
def test_tight_rtol_keeps_the_plate_model(comm):
    """rtol = 1e-3 < the estimate / SHARE: the plate model is kept, and the plan says so."""
    over = {**PLATE2D, "accuracy_rtol": 1e-3}
    plan = plan_scene(Scene.from_dict(over), comm=comm, lift_off=lift_off_samples)
    assert plan.scene["model"] == "plate2d" and plan.tier["tier"] == "plate2d"
    est = plan.tier["estimate"]
    assert est["est"] > SHARE * 1e-3
    assert any("the plate model is kept" in r and f"{est['est']:.2e}" in r
               for r in plan.reasoning)  # fmt: skip


def test_no_estimate_without_the_hook_or_with_a_gap_exchange():
    """Without the hook the planner keeps the plate (and says why); with Bi_gap ≠ Bi the
    layer is not offered at all (the open edges exchange differently: not estimated)."""
    plan = plan_scene(Scene.from_dict({**PLATE2D, "accuracy_rtol": 0.05}))
    assert plan.scene["model"] == "plate2d" and plan.tier["estimate"] is None
    assert any("no lift-off hook" in r for r in plan.reasoning)
    tier = cheapest_tier(Scene.from_dict({**PLATE2D, "Bi_gap": 0.0}))
    assert tier.layer_keys is None and "Bi_gap" in tier.rejected[0]
    assert cheapest_tier(Scene.from_dict({**PLATE2D, "Bi_gap": 5.0})).layer_keys is not None


@pytest.mark.serial
def test_cli_plan_prints_the_estimate():
    """``fe-frog plan`` prints the estimate and the decision for a lift-off scene."""
    import json

    sets = [a for k, v in {**PLATE2D, "accuracy.rtol": 0.05}.items()
            for a in ("--set", f"{k}={json.dumps(v)}")]  # fmt: skip
    r = run_cli("plan", *sets)
    assert r.returncode == 0, r.stderr
    assert "estimated lift-off error of the κ-scaled 1-D layer" in r.stdout
    assert "the layer is taken" in r.stdout and "inexact" in r.stdout


def test_a_sweep_chain_does_not_mix_the_inexact_layer_with_the_plate():
    """A continuation chain shares one discretization: where the estimate takes the layer at
    one point (eps1 = 3000: est 1.9e-3) and not at another (eps1 = 200: est 1.2e-2; rtol
    0.01, share 0.005), every point keeps the plate; alone, each point gets its own tier."""
    from mpi4py import MPI

    from fe_frog.studies.sweep import sweep_from_dict

    plate = {k: v for k, v in PLATE2D.items() if k not in ("model", "tau_end")}
    plate.update({"tau_end": 1.0, "accuracy_rtol": 0.01})
    grid = {"eps1": [200.0, 3000.0]}

    def points(initial):
        spec = {"model": "auto", "set": plate, "grid": grid}
        if initial:
            spec.update({"initial": "continue", "along": "eps1"})
        return sweep_from_dict({"sweep": spec}, source="test").points

    chained = points(True)
    assert [pt.scene["model"] for pt in chained] == ["plate2d", "plate2d"]
    assert all(pt.scene["E1"] == Scene.from_dict(PLATE2D)["E1"] for pt in chained)
    alone = points(False)
    assert sorted(pt.scene["model"] for pt in alone) == ["fe", "plate2d"]
    for pt in alone:
        solo = plan_scene(Scene.from_dict({**plate, "model": "auto", "eps1": pt.params["eps1"]}),
                          comm=MPI.COMM_SELF, lift_off=lift_off_samples).scene  # fmt: skip
        assert pt.scene["model"] == solo["model"]


def test_a_box_wide_and_high_keeps_the_plate(monkeypatch):
    """W, H > WIDE_BOX: the layer is not offered (a hot spot at the centre grows at W = H =
    12 L and leaves steady sliding at 20 L, which the static estimate cannot see); the
    estimate is not even computed. W = H = 8 L and W = 20 L, H = 8 L, where it decays, and
    boxes narrow in one direction are left to the estimate."""
    from fe_frog.analysis import tier_error
    from fe_frog.analysis.planner import limit_cycle_quantities

    calls = []
    monkeypatch.setattr(tier_error, "estimate_layer_error", lambda *a: calls.append(a))
    wide = Scene.from_dict({**BOX, "width_aspect": 20.0, "aspect": 20.0, "accuracy_rtol": 0.5})
    tier = cheapest_tier(wide)
    assert tier.layer_keys is not None  # lift-off alone rules the layer out: it is offered
    got, est, lines = tier_error.consider_layer(None, wide, tier, 0.5, ["p_max"],
                                                lift_off_samples, limit_cycle_quantities)
    assert got is tier and est is None and not calls
    assert any("not offered for a box this wide and high" in r for r in lines)
    for W, H in ((20.0, 4.0), (4.0, 20.0), (8.0, 8.0)):
        assert tier_error._wide_box(wide.replace(width_aspect=W, aspect=H)) is None
    for W, H in ((12.0, 12.0), (8.5, 20.0), (20.0, 8.5)):  # both above 8: kept
        assert "both > 8" in tier_error._wide_box(wide.replace(width_aspect=W, aspect=H))
    # 20 × 8 decays (measured −0.18 per unit τ), but the analysis predicts −0.086, inside
    # its margin: the guard keeps the plate, on the safe side
    for W, H in ((20.0, 8.0), (8.0, 20.0)):
        why = tier_error._wide_box(wide.replace(width_aspect=W, aspect=H))
        assert "linear stability analysis" in why and "σ = -0.0862" in why


def test_the_stability_analysis_guards_what_the_measured_rule_misses(monkeypatch):
    """At m0 = 0.2 the centre mode of a 7.5 L × 40 L box is predicted to grow (σ = +0.04),
    though the box is not above WIDE_BOX in both directions; a 4 L × 40 L box decays
    (case 4: σ = −1.06). A plane-strain section has its own base state (κ = 0.571): in
    case 4 its mode decays at H = 40 L (σ = −0.40), so the guard passes it, and with a
    margin of 0.5 it would not."""
    from fe_frog.analysis import tier_error

    box = Scene.from_dict({**BOX, "width_aspect": 7.5, "aspect": 40.0, "m0": 0.2})
    assert "σ = +0.0416" in tier_error._wide_box(box)
    assert tier_error._wide_box(box.replace(width_aspect=4.0, m0=0.14)) is None
    section = Scene.from_dict({"model": "auto", "plane": "strain", "ends": "free",
                               "contact": "unilateral", "aspect": 40.0})  # fmt: skip
    assert tier_error._wide_box(section) is None
    monkeypatch.setattr(tier_error, "TEI_MARGIN", 0.5)
    assert "H/L = 40" in tier_error._wide_box(section) and "σ = -0.404" in tier_error._wide_box(
        section
    )


@pytest.mark.slow
def test_the_plan_of_a_wide_box_sizes_the_plate():
    """The whole plan of the wide box: the plate tier, sized in the plane (its screening
    went past a gap of levels: the bookkeeping that once raised KeyError)."""
    wide = Scene.from_dict({**BOX, "width_aspect": 20.0, "aspect": 20.0, "accuracy_rtol": 0.5})
    plan = plan_scene(wide, lift_off=lift_off_samples)
    assert plan.scene["model"] == "plate3d" and plan.tier["estimate"] is None
    assert any("not offered for a box this wide and high" in r for r in plan.reasoning)
    levels = plan.tier["sizing"]["levels"]  # every level solved, in order, with its cells
    assert len(levels) >= 2 and all(r["cells"] > 0 for r in levels)
    assert [r["cells"] for r in levels] == sorted(r["cells"] for r in levels)
