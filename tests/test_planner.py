"""The accuracy–cost planner: the planned run meets the requested accuracy.

The error models (fe_frog/analysis/data/error_models.json) were fitted by
benchmarks/accuracy_vs_cost.py on the scenes listed in the file; the hold-out scenes
below are not among them. Their reference is a converged modal run made here, checked
against a second, coarser converged run.
"""

from __future__ import annotations

import json
import math

from mpi4py import MPI

import pytest
from conftest import run_cli

from fe_frog.analysis.planner import (
    limit_cycle_quantities,
    load_error_models,
    plan_scene,
    relative_errors,
)
from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.models import make_coupler

SELF = MPI.COMM_SELF
#: stick-slip scenes the error models were not fitted on (inside the fitted ranges)
HOLDOUT = {
    "eps1_650": {"eps1": 650.0, "tau_end": 60.0},
    "eps1_1000_Bi_4.5": {"eps1": 1000.0, "Bi": 4.5, "m0": 0.145, "tau_end": 40.0},
}
SERIES = {"outputs": ["series"], "plots": False, "checkpoint": False}


def _run(scene: Scene) -> dict:
    model = make_coupler(SELF, scene)
    t, zd, p = [model.tau], [model.now.zd], [model.now.p]
    for info in model.evolve():
        t.append(info.tau)
        zd.append(info.zdot)
        p.append(info.p)
    return limit_cycle_quantities(t, zd, p)


def _reference(over: dict) -> dict:
    """Modal M = 48, sdirk2, dt = 1.25e-3; checked against M = 32, dt = 2.5e-3."""
    fine = {**SERIES, **over, "model": "modal", "scheme": "sdirk2"}
    ref = _run(Scene.from_dict({**fine, "modes": 48, "dt": 1.25e-3}))
    check = _run(Scene.from_dict({**fine, "modes": 32, "dt": 2.5e-3}))
    err = relative_errors(check, ref)
    assert err["max"] < 1e-5, f"reference not converged: {err}"
    return ref


@pytest.fixture(scope="module")
def references():
    return {name: _reference(over) for name, over in HOLDOUT.items()}


def test_holdout_scenes_were_not_fitted():
    fitted = load_error_models()["fitted_scenes"]
    for over in HOLDOUT.values():
        g = Scene.from_dict(over).groups
        for f in fitted.values():
            assert (g["eps1"], g["Bi"], g["m0"]) != (f["eps1"], f["Bi"], f["m0"])


@pytest.mark.parametrize("rtol", [1e-2, 1e-3])
@pytest.mark.parametrize("name", list(HOLDOUT))
def test_planned_run_meets_the_requested_accuracy(references, name, rtol):
    scene = Scene.from_dict({**SERIES, **HOLDOUT[name], "model": "auto", "accuracy_rtol": rtol})
    plan = plan_scene(scene)
    assert not plan.warnings, plan.warnings  # inside the fitted ranges
    got = _run(plan.scene)
    err = relative_errors(got, references[name])
    for q in plan.requested["quantities"]:
        assert err[q] <= rtol, f"{q}: {err[q]:.2e} > {rtol:g} with {plan.choice}"


def test_plan_for_a_single_quantity_is_no_dearer(references):
    name = "eps1_650"
    base = {**SERIES, **HOLDOUT[name], "model": "auto", "accuracy_rtol": 1e-3}
    all3 = plan_scene(Scene.from_dict(base))
    one = plan_scene(Scene.from_dict({**base, "accuracy_quantities": ["p_max"]}))
    assert one.predicted_solve_s <= all3.predicted_solve_s
    err = relative_errors(_run(one.scene), references[name], ["p_max"])
    assert err["p_max"] <= 1e-3


def test_planner_logic_is_monotone_and_records_reasoning():
    base = {**SERIES, "model": "auto"}
    costs = []
    for rtol in (3e-2, 1e-2, 3e-3, 1e-3, 3e-4):
        plan = plan_scene(Scene.from_dict({**base, "accuracy_rtol": rtol}))
        assert max(plan.predicted_error.values()) <= rtol / plan.requested["safety"]
        assert plan.reasoning and plan.alternatives
        costs.append(plan.predicted_solve_s)
        assert plan.scene["model"] == plan.choice["model"] != "auto"
        assert plan.scene["adaptive"] is False
        assert math.isclose(
            plan.scene["output_dtau"] / plan.scene["dt"],
            round(plan.scene["output_dtau"] / plan.scene["dt"]),
        )  # dt divides the output interval: no shortened steps
    assert costs == sorted(costs)


def test_fields_require_the_fe_model():
    plan = plan_scene(Scene.from_dict({"model": "auto", "accuracy_rtol": 1e-2}))
    assert plan.choice["model"] == "fe"
    assert any("fields" in r for r in plan.reasoning)


def test_extrapolation_is_flagged():
    plan = plan_scene(Scene.from_dict({**SERIES, "model": "auto", "Bi": 20.0}))
    assert any("Bi" in w for w in plan.warnings)


@pytest.mark.mpi
def test_auto_run_records_the_plan(comm, shared_tmp):
    from fe_frog.run import run_scene

    scene = Scene.from_dict({**SERIES, "model": "auto", "accuracy_rtol": 1e-2, "tau_end": 10.0})
    s = run_scene(comm, scene, shared_tmp / "auto", progress=False)
    assert s["status"] == "completed"
    pl = s["planner"]
    assert pl["choice"]["model"] == s["model"]["name"]
    assert s["scene"]["model"]["model"] == pl["choice"]["model"]
    assert pl["reasoning"] and pl["error_models"]["command"]


@pytest.mark.serial
def test_plan_command_shows_the_choice_without_running(tmp_path):
    r = run_cli("plan", "--set", 'outputs=["series"]', "--set", "accuracy.rtol=1e-3", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "choice:" in r.stdout and "reasoning:" in r.stdout
    assert list(tmp_path.iterdir()) == []  # nothing was run or written
    j = run_cli("plan", "--json", "--set", 'outputs=["series"]', cwd=tmp_path)
    rep = json.loads(j.stdout)
    assert rep["choice"]["model"] in ("fe", "modal", "lumped")
    assert rep["requested"]["rtol"] == 1e-3  # the default when accuracy_rtol is not given


@pytest.mark.parametrize("model", ["plate2d", "plate3d"])
def test_plan_of_a_plate_model_given_by_name_says_why_nothing_is_planned(model, tmp_path):
    # a plate model given by name runs as given; the planner used to fail with
    # "no model is allowed for this scene", which named neither the key nor the way out
    with pytest.raises(ParameterError, match=rf"model = '{model}' is given.*model = 'auto'"):
        plan_scene(Scene.from_dict({"model": model}))
    r = run_cli("plan", "--set", f"model={model}", cwd=tmp_path)
    assert r.returncode == 2 and "model = 'auto'" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_no_allowed_model_names_the_filters():
    with pytest.raises(ParameterError, match=r"no model is allowed.*only the FE model writes"):
        plan_scene(Scene.from_dict({"model": "modal", "outputs": ["series", "fields"]}))


def test_keys_the_scene_gives_are_kept():
    """model = "auto" chooses only what the scene leaves open; a given key stays, even at
    its default value (cells = 64 is the default)."""
    base = {"model": "auto", "accuracy_rtol": 1e-2}
    for given, check in (
        ({"cells": 16}, {"model": "fe", "cells": 16}),
        ({"cells": 64}, {"model": "fe", "cells": 64}),
        ({"scheme": "bdf2"}, {"scheme": "bdf2"}),
        ({"model": "modal", "modes": 4, "outputs": ["series"]}, {"model": "modal", "modes": 4}),
    ):
        plan = plan_scene(Scene.from_dict({**base, **given}))
        assert {k: plan.choice[k] for k in check} == check, (given, plan.choice)
        assert any(r.startswith("kept as given") for r in plan.reasoning)
    free = plan_scene(Scene.from_dict({**base, "outputs": ["series"]}))
    assert not any(r.startswith("kept as given") for r in free.reasoning)
    with pytest.raises(ParameterError, match="kept as given"):
        plan_scene(Scene.from_dict({**base, "accuracy_rtol": 1e-6, "cells": 4}))


def test_fe_runs_are_costed_on_the_loop_they_take():
    """The FE model is costed with the compiled loop's measured cost where it takes that
    loop (``fe|<scheme>|compiled``, benchmarks/planner_costs.py), with PETSc's under
    ``engine = "python"``, and stays a candidate under ``engine = "compiled"``."""
    from fe_frog.models.compiled import available

    if not available():
        pytest.skip("the compiled loop cannot be built here")
    em = load_error_models()
    base = {"model": "auto", "accuracy_rtol": 1e-2}  # fields: the FE model only
    for engine, suffix in (("auto", "|compiled"), ("python", ""), ("compiled", "|compiled")):
        plan = plan_scene(Scene.from_dict({**base, "engine": engine}))
        c = plan.choice
        assert c["model"] == "fe"
        cost = em["cost"][f"fe|{c['scheme']}{suffix}"]
        per_step = cost["a_s"] + cost["b_s"] * (c["cells"] * c["degree"] + 1)
        assert plan.predicted_solve_s == pytest.approx(plan.scene["tau_end"] / c["dt"] * per_step)
        compiled = any(r.startswith("the FE model runs its compiled loop") for r in plan.reasoning)
        assert compiled == (engine != "python")


def test_an_explicit_adaptive_step_is_kept():
    # a key the author sets is never changed silently: adaptive = true stays, with sdirk2
    base = Scene.from_dict({"model": "auto", "tau_end": 20.0})
    kept = plan_scene(base.replace(adaptive=True, scheme="sdirk2", rtol=1e-5), comm=MPI.COMM_SELF)
    assert kept.scene["adaptive"] is True and kept.scene["scheme"] == "sdirk2"
    assert any("adaptive = true kept as given" in r for r in kept.reasoning)
    assert plan_scene(base, comm=MPI.COMM_SELF).scene["adaptive"] is False


def test_adaptive_with_a_planned_scheme_is_planned_to_sdirk2():
    # model = "auto" plans the scheme: adaptive = true alone is not an error, it gets sdirk2
    plan = plan_scene(Scene.from_dict({"model": "auto", "tau_end": 20.0, "adaptive": True}),
                      comm=MPI.COMM_SELF)  # fmt: skip
    assert plan.scene["adaptive"] is True and plan.scene["scheme"] == "sdirk2"
    with pytest.raises(ParameterError, match="adaptive = true needs scheme = 'sdirk2'"):
        Scene.from_dict({"model": "auto", "adaptive": True, "scheme": "bdf2"})
    with pytest.raises(ParameterError, match="adaptive = true needs scheme = 'sdirk2'"):
        Scene.from_dict({"model": "modal", "adaptive": True})
