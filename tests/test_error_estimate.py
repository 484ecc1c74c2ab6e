"""Error bars measured on the run (fe_frog.analysis.error_estimate), warnings, no silent dt.

The bracket: where the estimator says ``reliable``, its estimate is at least half the
true error and at most ten times it (plus 1e-6). The true error is against a converged
reference computed here: the modal model with 96 modes (eq. 28), SDIRK2 at dt/8 and
dt/16 of the base scene, Richardson-extrapolated. These scenes (case 4 at ε1 = 700,
Bi = 4, and at ε1 = 400) were not used to design the estimator, which was written
against the default scene.
"""

from __future__ import annotations

import json
import math

from mpi4py import MPI

import numpy as np
import pytest

from fe_frog.analysis import error_estimate as ee
from fe_frog.analysis.diagnostics import diagnose
from fe_frog.config.scene import Scene
from fe_frog.models import make_coupler

QUIET = {"fields": False, "plots": False, "checkpoint": False, "outputs": ["series"],
         "error_estimate": False}  # fmt: skip


def _run(scene):
    model = make_coupler(MPI.COMM_SELF, scene)
    s = ee.series_of(model, scene["tau_end"])
    model.destroy()
    stick = s["stick"] if scene.friction.mode == "set-valued" else None
    d = diagnose(s["tau"], s["zdot"], s["p"], s["theta_wall"], stick, eps0=scene.friction.eps0)
    q = ee.quantities_of(d, {"zdot": s["zdot"][-1], "p": s["p"][-1]})
    return q, d, ee.events_per_cycle(s["tau"], s["zdot"], stick, d, scene.friction.eps0)


_REFS: dict = {}


def _reference(base_kw: tuple) -> dict:
    if base_kw not in _REFS:
        base = Scene.default(list(base_kw)).replace(**QUIET)
        fine = base.replace(model="modal", modes=96, scheme="sdirk2", dt=base["dt"] / 8,
                            output_dtau=base["tau_end"])  # fmt: skip
        q1 = _run(fine)[0]
        q2 = _run(fine.replace(dt=fine["dt"] / 2))[0]
        _REFS[base_kw] = {k: q2[k] + (q2[k] - q1[k]) / 3.0 for k in q2 if k in q1}
    return _REFS[base_kw]


STICK_SLIP = (("tau_end", 40.0), ("eps1", 700.0), ("Bi", 4.0))
DAMPED = (("tau_end", 30.0), ("eps1", 400.0))
# (base, run, band of the true relative errors): "coarse" 1e-3..3e-2, "fine" 1e-5..1e-4
CASES = [
    (STICK_SLIP, {"cells": 6, "dt": 0.02}, "coarse"),  # FE P1, BDF2
    (STICK_SLIP, {"model": "modal", "modes": 3, "dt": 0.005, "scheme": "be"}, "coarse"),
    (DAMPED, {"cells": 4, "dt": 0.02}, "coarse"),  # FE, a damped oscillation: finals only
    (STICK_SLIP, {"cells": 16, "dt": 0.01, "scheme": "sdirk2"}, "coarse"),
    (STICK_SLIP, {"model": "modal", "modes": 8, "dt": 0.004}, "fine"),  # BDF2
    (STICK_SLIP, {"cells": 32, "dt": 0.004}, "fine"),
]
BANDS = {"coarse": (1e-3, 3e-2), "fine": (1e-6, 1e-4)}


@pytest.mark.parametrize(("base_kw", "run_kw", "band"), CASES)
def test_the_estimate_brackets_the_true_error(base_kw, run_kw, band):
    ref = _reference(base_kw)
    scene = Scene.default(list(base_kw)).replace(**QUIET, **run_kw)
    q, d, events = _run(scene)
    est = ee.estimate_errors(scene, q, regime=d.get("regime"), events=events,
                             dt_fixed=scene["dt"], solve_s=1.0)
    reliable = [k for k in q if k in ref and est[k]["reliable"]]
    # the estimator must vouch for some quantities (it is conservative: with the kinks of
    # the regularized stick the observed order of the period and of the final state is
    # often off by more than 30 %, and it then says "unreliable")
    assert len(reliable) >= 2, (est["reasons"], est)
    rel_true = []
    for k in reliable:
        true = abs(q[k] - ref[k])
        a = est[k]["absolute"]
        assert 0.5 * true <= a <= 10.0 * true + 1e-6, (k, true, a)
        rel_true.append(true / abs(ref[k]))
    lo, hi = BANDS[band]  # the case covers its band of true errors
    assert min(rel_true) <= hi and max(rel_true) >= lo, (band, rel_true)


def test_a_reduced_model_in_another_regime_is_flagged():
    """The lumped model slides steadily where the PDE stick-slips: never 'reliable'."""
    scene = Scene.default([("tau_end", 30.0), ("model", "lumped")]).replace(**QUIET)
    q, d, events = _run(scene)
    assert d["regime"] == "steady sliding"
    est = ee.estimate_errors(scene, q, regime=d["regime"], events=events, dt_fixed=scene["dt"],
                             solve_s=1.0)  # fmt: skip
    assert not est["reliable"]
    assert any("another regime" in r for r in est["reasons"])


def test_grid_locked_period_is_detected():
    """T/dt an integer to 1e-5 steps: locked; a generic period is not."""
    assert ee.grid_locked(782 * 0.002 + 1e-10, 0.002)
    assert not ee.grid_locked(4.5678168, 0.002)
    assert not ee.grid_locked(None, 0.002)


def test_time_error_from_levels_recovers_a_power_law():
    """Q(m) = 3 + 0.01 m²: e_t at m = 1 is 0.01 and the observed order is 2, exactly."""
    levels = [(m, 3.0 + 0.01 * m * m) for m in (1.0, 2.0, 4.0)]
    e_t, p_obs, why = ee._time_error(levels, 2.0, 3.0)
    assert math.isclose(e_t, 0.01, rel_tol=1e-12)
    assert math.isclose(p_obs, 2.0, rel_tol=1e-12)
    assert why == []
    # order 1 data against an expected 2: flagged
    levels = [(m, 3.0 + 0.01 * m) for m in (1.0, 2.0, 4.0)]
    assert ee._time_error(levels, 2.0, 3.0)[2]


def _cli(tmp_path, capsys, *sets):
    from fe_frog.cli import main

    args = ["run", "--no-progress", "--out", str(tmp_path / "out")]
    for s in sets:
        args += ["--set", s]
    rc = main(args)
    cap = capsys.readouterr()
    return rc, cap, json.loads((tmp_path / "out" / "summary.json").read_text())


def test_cli_prints_error_bars_and_warnings(tmp_path, capsys):
    rc, cap, summary = _cli(tmp_path, capsys, 'model="lumped"', "tau_end=20", "plots=false")
    assert rc == 0
    est = summary["error_estimate"]
    for k in ("zdot_final", "p_final"):
        assert set(est[k]) >= {"relative", "absolute", "reliable"}
    assert {"method", "cost_fraction"} <= set(est)
    # one definition of the cost: all the estimate's time over the run's own solve time
    assert est["seconds"] == summary["timing"]["error_estimate_s"] > 0.0
    assert est["cost_fraction"] == est["seconds"] / summary["timing"]["solve_s"]
    assert "±" in cap.out.splitlines()[-1]
    lines = [w for w in cap.err.splitlines() if w.startswith("warning:")]
    assert any("lumped" in w and "Bi = 5" in w for w in lines)
    assert lines == summary["warnings"]


def test_a_fixed_step_longer_than_the_output_interval_is_honoured(tmp_path, capsys):
    """dt = 0.75 > output_dtau = 0.5: every step is 0.75 (the last one ends on tau_end)."""
    rc, _cap, summary = _cli(tmp_path, capsys, 'model="modal"', "m0=0", "dt=0.75",
                             "tau_end=6", "plots=false", 'scheme="be"')  # fmt: skip
    assert rc == 0
    st = summary["stepping"]
    assert st["dt_min_taken"] == st["dt_max_taken"] == 0.75
    assert st["steps"] == 8


def test_modal_energy_defect_is_reported_apart_from_the_discrete_balance():
    """The static correction's heat 2 R_p (q − q0) is a model error; the balance is round-off."""
    for modes, engine in ((1, "python"), (4, "auto")):
        scene = Scene.default([("tau_end", 10.0), ("model", "modal"), ("modes", modes),
                               ("engine", engine)]).replace(**QUIET)  # fmt: skip
        model = make_coupler(MPI.COMM_SELF, scene)
        res = defect = 0.0
        for info in model.evolve():
            res = max(res, abs(info.energy_residual))
            defect = max(defect, abs(info.energy_defect))
        model.destroy()
        assert res < 1.5e-13  # measured 1.5e-14 (M = 1) and 1.2e-14 (M = 4)
        assert defect > 1e-3  # measured 0.25 (M = 1) and 8e-3 (M = 4) over tau = 40


def _step_series(model, tau_end: float) -> dict:
    """The series through Coupler.evolve, one StepInfo per step (the path before the arrays)."""
    i0 = model.info(0.0, milestone=True)
    rows = [(i0.tau, i0.zdot, i0.p, i0.theta_wall, i0.stick, 0.0, i0.contact)]
    rows += [(i.tau, i.zdot, i.p, i.theta_wall, i.stick, i.dt, i.contact)
             for i in model.evolve(tau_end)]  # fmt: skip
    a = np.array(rows, dtype=float)
    return {"tau": a[:, 0], "zdot": a[:, 1], "p": a[:, 2], "theta_wall": a[:, 3],
            "stick": a[:, 4] > 0.5, "dt": a[:, 5], "contact": a[:, 6] > 0.5}  # fmt: skip


@pytest.mark.parametrize("kw", [
    {"model": "modal", "modes": 32, "scheme": "sdirk2", "dt": 0.03125, "tau_end": 20.0},
    {"model": "modal", "modes": 32, "dt": 0.004, "tau_end": 10.0, "output_dtau": 10.0},
    {"model": "modal", "friction": "set-valued", "tau_end": 15.0},  # located events
    {"model": "modal", "scheme": "sdirk2", "adaptive": True, "rtol": 1e-5, "tau_end": 15.0},
    {"model": "lumped", "tau_end": 10.0},
    # the banded FE loop hands the contact loss over to the Python engine and back
    {"model": "fe", "cells": 16, "dt": 0.01, "theta0": "0.5 + 0.2*x", "h_T": -0.5,
     "tau_end": 3.0, "output_dtau": 0.25},
])  # fmt: skip
def test_the_companions_array_path_gives_the_step_path_series_bit_for_bit(kw):
    """series_of on a compiled coupler (evolve_blocks) against one StepInfo per step."""
    from fe_frog.models.compiled import CompiledCoupler

    scene = Scene.default().replace(**QUIET, **kw)
    fast = make_coupler(MPI.COMM_SELF, scene)
    assert isinstance(fast, CompiledCoupler)
    a = ee.series_of(fast, scene["tau_end"])
    slow = make_coupler(MPI.COMM_SELF, scene)
    b = _step_series(slow, scene["tau_end"])
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    assert vars(fast.counters) == vars(slow.counters)
    sa, sb = fast.state(), slow.state()
    assert sa.tau == sb.tau and np.array_equal(sa.now.theta, sb.now.theta)
    if kw.get("h_T") == -0.5:
        assert fast.counters.contact_loss == 1  # the plate left the walls
    fast.destroy()
    slow.destroy()


def test_a_replace_that_keeps_the_loads_does_not_sample_them_again(monkeypatch):
    """Scene.replace resamples the loads only when h_T, h_F, the drive or tau_end change."""
    from fe_frog.core.parameters import ParameterError

    scene = Scene.default([("h_F", "1 + 1/(7 - tau)"), ("tau_end", 5.0)])
    calls = []
    real = Scene._check_loads_over_run
    monkeypatch.setattr(Scene, "_check_loads_over_run",
                        lambda self, *a: calls.append(1) or real(self, *a))  # fmt: skip
    scene.replace(dt=0.004, model="modal", modes=32, output_dtau=5.0)
    assert calls == []
    scene.replace(h_T=0.5)
    assert calls == [1]
    with pytest.raises(ParameterError, match="h_F"):  # the pole at tau = 7 is in the run
        scene.replace(tau_end=20.0)
    with pytest.raises(ParameterError, match="dt"):  # the other keys are still validated
        scene.replace(dt=-1.0)


def test_the_space_companion_drops_output_times_only_where_the_series_stays_bit_for_bit():
    """dt = 1/32 divides output_dtau and sums exactly: the same series without output times."""
    base = Scene.default([("tau_end", 20.0)]).replace(**QUIET, scheme="sdirk2", dt=0.03125)
    quick = ee._without_milestones(base)
    assert quick == {"output_dtau": 20.0}
    with_them = ee._companion_scene(base, 32)
    without = ee._companion_scene(base, 32, **quick)
    a = ee.series_of(make_coupler(MPI.COMM_SELF, with_them), 20.0)
    b = ee.series_of(make_coupler(MPI.COMM_SELF, without), 20.0)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    # dt = 2e-3 does not sum exactly (tau would round otherwise); set-valued: located events
    assert ee._without_milestones(base.replace(dt=2e-3)) == {}
    assert ee._without_milestones(base.replace(friction="set-valued")) == {}


@pytest.mark.serial  # the worker is a second process
def test_companions_run_ahead_in_the_worker_give_the_same_estimate(tmp_path, monkeypatch):
    # the companions depend on the scene alone: run beside the run (in the worker) or after
    # it (in the run's process), the estimate is the same, bit for bit
    from fe_frog.run import run_scene

    scene = Scene.from_dict({"model": "modal", "modes": 8, "dt": 5e-3, "tau_end": 20.0,
                             "fields": False, "plots": False, "checkpoint": False})  # fmt: skip
    ahead = run_scene(MPI.COMM_SELF, scene, tmp_path / "ahead", progress=False)
    monkeypatch.setenv("FE_FROG_NO_WORKER", "1")
    after = run_scene(MPI.COMM_SELF, scene, tmp_path / "after", progress=False)
    ea, eb = ahead["error_estimate"], after["error_estimate"]
    assert ea["companions"]["where"] == "ahead, beside the run"
    assert eb["companions"]["where"] == "after the run"
    names = [k for k in (*ee.CYCLE_QUANTITIES, *ee.FINAL_QUANTITIES) if k in eb]
    assert names and all(ea[k] == eb[k] for k in names)
    assert ea["method"] == eb["method"] and ea["reliable"] == eb["reliable"]
    # the companions ran once each, wherever: the same runs
    strip = [{k: c[k] for k in ("multiplier", "regime", "steps") if k in c}
             for c in ea["companions"]["time"]]
    assert strip == [{k: c[k] for k in ("multiplier", "regime", "steps") if k in c}
                     for c in eb["companions"]["time"]]  # fmt: skip
