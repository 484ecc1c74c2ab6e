"""Walls that differ (``wall_right``) in the reduced models: modal odd modes, lumped faces.

The modal model takes M even and M odd eigenmodes (sin(ν x), ν cot ν = −Bi) when the walls
differ (fe_frog/models/modal.py); the lumped model lets each face exchange with the mean θ.
Checked: the modal model converges to the 1-D FE model (P2, converged in cells, same dt and
scheme) at the measured rate M⁻³ on case 4 with a steel layer on the right and with a sink
of another Bi_contact on the right; ``wall_right = {}`` is the symmetric run with the odd
part at round-off; swapping the walls mirrors θ; the lumped model with two sinks is the
lumped model with their mean exchange; the energy ledger closes; a restart is bit for bit;
2 ranks = serial; engine = "auto" takes the compiled loop (tests/test_compiled_faces.py).
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest
from conftest import restarted_tail, tracked

from fe_frog.config.capabilities import unsupported
from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.engine.checkpoint import load_checkpoint, save_checkpoint
from fe_frog.models import make_coupler

SELF = MPI.COMM_SELF
#: the steel of docs/thermal-contact.md §7/§11 (λ = 21 W/(m K), a = 5.9e-6 m²/s), 1 cm
STEEL_WALL = {"wall": "conducting", "wall_lambda": 21.0, "wall_a": 5.9e-6,
              "wall_thickness": 0.01}  # fmt: skip
#: §11's brake: case 4's sink on the left, a steel layer on the right
CASE4_STEEL = {"wall_right": {**STEEL_WALL, "Bi_contact": 5.0}}
#: a sink on the right with its own exchange (the left: case 4's Bi = 5)
CASE4_SINK = {"wall_right": {"Bi_contact": 1.0}}
#: h(p) and a partition on the left, steel with another partition on the right
BRAKE = {"Bi_contact": "2 + 3*p",
         "wall_right": {"wall": "conducting", "wall_lambda": 50.0, "wall_a": 1.2e-5,
                        "wall_thickness": 0.01, "heat_partition": 0.6}}  # fmt: skip
QUIET = {"engine": "python", "fields": False, "plots": False, "checkpoint": False,
         "error_estimate": False, "outputs": ["series"]}  # fmt: skip


def _case4(comm=SELF, **kw):
    scene = Scene.from_toml("case4", overrides=list({**QUIET, **kw}.items()))
    return tracked(make_coupler(comm, scene))


def _model(comm=SELF, **kw):
    base = {**QUIET, "dt": 2e-3, "scheme": "bdf2", "model": "modal", "modes": 12,
            "tau_end": 1.0}  # fmt: skip
    if kw.get("model") == "lumped":
        del base["modes"]
    return tracked(make_coupler(comm, Scene.from_dict({**base, **kw})))


def _faces_rows(m) -> np.ndarray:
    """τ, p, ż, θ(+1), θ(−1) per step (θ(+1) from the backend's two faces)."""
    rows = []
    for i in m.evolve():
        right = m.th.wall_right(m.now.theta)
        rows.append([i.tau, i.p, i.zdot, right, 2.0 * i.theta_wall - right])
    return np.array(rows)


def _rows(m) -> np.ndarray:
    return np.array([[i.tau, i.z, i.zdot, i.p, i.theta_wall, i.gap, i.energy_residual]
                     for i in m.evolve()])  # fmt: skip


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b).max(axis=0), 1e-300)))


def _errors(a: np.ndarray, ref: np.ndarray, t0: float = 0.5) -> np.ndarray:
    """Max relative error over τ ≥ t0 in p, ż, θ(+1), θ(−1)."""
    w = ref[:, 0] >= t0
    return np.max(np.abs(a[w, 1:] - ref[w, 1:]), axis=0) / np.max(np.abs(ref[w, 1:]), axis=0)


@pytest.mark.parametrize("walls", [CASE4_STEEL, CASE4_SINK], ids=["steel-right", "sink-right"])
def test_the_odd_modes_converge_to_the_fe_model_at_m_cubed(walls):
    run = {"tau_end": 1.0, "dt": 1e-3, **walls}
    fe64 = _faces_rows(_case4(model="fe", degree=2, cells=64, **run))
    fe32 = _faces_rows(_case4(model="fe", degree=2, cells=32, **run))
    # the reference is converged in cells: measured 4.9e-8 .. 2.3e-7 (32 against 64
    # cells; 64 against 128: 3.7e-9 .. 1.4e-8), below the modal errors at M = 32
    assert np.max(_errors(fe32, fe64)) < 3e-6
    errs = {M: _errors(_faces_rows(_case4(model="modal", modes=M, **run)), fe64)
            for M in (8, 16, 32)}  # fmt: skip
    # same dt and scheme, so the time error is common: the modal - FE difference changes
    # by ≤ 1.2e-5 of itself from dt = 1e-3 to 5e-4 (measured at M = 16 and 32). Measured
    # (steel; sink), p, ż, θ(+1), θ(−1): M = 8: 4.7e-4, 1.7e-4, 9.5e-4, 4.9e-4; 5.3e-4,
    # 3.5e-4, 8.5e-4, 4.1e-4; M = 32: 6.9e-6, 2.5e-6, 1.4e-5, 6.8e-6; 7.8e-6, 5.0e-6,
    # 1.3e-5, 5.7e-6; the observed rates 3.03 .. 3.10: M⁻³ in all four (with walls alike
    # p converges like M⁻⁵; here the walls feed θ(±1), which converge like M⁻³ as the
    # wall sum does with walls alike, back into p)
    assert np.all(errs[16] < errs[8]) and np.all(errs[32] < errs[16])
    for lo, hi in ((8, 16), (16, 32)):
        rate = np.log2(errs[lo] / errs[hi])
        assert np.all((rate > 2.7) & (rate < 3.4)), (lo, rate)
    assert np.max(errs[32]) < 1.5e-4


@pytest.mark.parametrize(
    "left",
    [{"heat_partition": 0.6, "Bi_contact": "2 + 3*p"}, {**STEEL_WALL, "Bi_contact": 2.0},
     {**STEEL_WALL, "heat_partition": "contact"}],
    ids=["sink", "conducting", "perfect-contact"],
)  # fmt: skip
@pytest.mark.parametrize("model", ["modal", "lumped"])
def test_wall_right_empty_is_the_symmetric_run_and_the_odd_part_stays_at_round_off(left, model):
    kw = {"model": model, **left}
    a = _rows(_model(**kw))
    sym = _model(**kw, wall_right={})
    b = _rows(sym)
    assert sym.walls.right is not None and sym.th.faces
    assert a.shape == b.shape
    # measured ≤ 2.1e-15 relative in z, ż, p, θ(±1) (the two stage algebras round apart)
    assert _rel(b[:, :5], a[:, :5]) < 2e-14
    th = sym.th
    if model == "modal":  # [q, d, a_1..a_M, b_1..b_M]
        odd = sym.now.theta[2 + th.M_even :]
        even = sym.now.theta[2 : 2 + th.M_even]
        # measured: odd amplitudes ≤ 2.7e-18 of the even ones, the odd flux d exactly 0
        assert np.max(np.abs(odd)) < 1e-16 * np.max(np.abs(even))
        assert abs(sym.now.theta[1]) < 1e-16 * abs(sym.now.theta[0])
    right = th.wall_right(sym.now.theta)
    assert abs(2.0 * right - th.wall_sum(sym.now.theta)) < 1e-13 * abs(right)


def test_swapping_the_walls_mirrors_the_modal_theta():
    sink = {"Bi_contact": "2 + 3*p", "heat_partition": 0.8}
    steel = {**STEEL_WALL, "heat_partition": 0.6, "Bi_contact": 4.0}
    a = _model(**sink, wall_right=steel)
    b = _model(**steel, wall_right={"wall": "sink", **sink})
    ra, rb = _rows(a), _rows(b)
    # measured 2.0e-15 relative in z, ż, p, θ(−1) + θ(1); θ(x) against θ(−x) 1.7e-15
    assert _rel(ra[:, :5], rb[:, :5]) < 2e-14
    x = np.linspace(-1.0, 1.0, 41)
    ta, tb = a.th.evaluate(a.now.theta, x), b.th.evaluate(b.now.theta, x)
    assert np.max(np.abs(ta - tb[::-1])) < 2e-14 * np.max(np.abs(ta))
    # θ is far from even (measured 0.54 of max |θ| between x and −x)
    assert np.max(np.abs(ta - ta[::-1])) > 1e-2 * np.max(np.abs(ta))


@pytest.mark.parametrize("scheme", ["bdf2", "etd2"])
def test_the_lumped_model_with_two_sinks_is_the_lumped_model_with_their_mean_exchange(scheme):
    # θ uniform: the balance sees h_L + h_R only, so Bi_contact 5 | 1 is 3 | 3
    a = _rows(_model(model="lumped", scheme=scheme, Bi_contact=5.0,
                     wall_right={"Bi_contact": 1.0}))  # fmt: skip
    b = _rows(_model(model="lumped", scheme=scheme, Bi_contact=3.0))
    # measured 3.6e-15 relative (bdf2), 3.1e-15 (etd2)
    assert _rel(a[:, :5], b[:, :5]) < 4e-14


@pytest.mark.parametrize(
    ("model", "kw"),
    [("modal", {}), ("modal", {"scheme": "sdirk2", "adaptive": True, "tau_end": 3.0}),
     ("modal", {"friction": "set-valued", "tau_end": 8.0, "dt": 4e-3}),
     ("modal", {"h_T": "2*cos(2*tau)", "tau_end": 12.0, "dt": 4e-3,
                "Bi_gap_law": "0.3/(g + 0.1)"}),
     ("lumped", {})],
    ids=["modal-bdf2", "modal-adaptive", "modal-set-valued", "modal-loss-closure", "lumped"],
)  # fmt: skip
def test_the_energy_balance_closes_per_wall(model, kw):
    kw = {**BRAKE, "model": model, **kw}
    m = _model(**kw)
    rows = _rows(m)
    b = m.walls_balance()
    if "Bi_gap_law" in kw:
        assert m.counters.contact_loss >= 1 and m.counters.contact_closure >= 1
    if kw.get("friction") == "set-valued":
        assert m.counters.slip_to_stick >= 1
    # measured ≤ 1.4e-14 (plate), ≤ 3.5e-14 (total), ≤ 2.9e-14 (walls)
    assert np.max(np.abs(rows[:, 6])) < 3e-13
    assert abs(b["total_residual"]) < 3e-13
    assert abs(b["walls_residual"]) < 3e-13
    assert b["into_right_wall"] != 0.0


@pytest.mark.parametrize("scheme", ["etd1", "etd2"])
def test_the_exponential_steps_take_the_odd_modes(scheme):
    """Sink walls that differ with etd1/etd2 (the layer has no exponential step)."""
    walls = {"Bi_contact": "2 + 3*p", "heat_partition": 0.8,
             "wall_right": {"Bi_contact": 1.0, "heat_partition": 0.5}}  # fmt: skip
    m = _model(scheme=scheme, dt=1e-3, **walls)
    r = _faces_rows(m)
    # (the exponential steps' energy ledger is a quadrature of the flux: its residual is
    # O(dt^k) with walls alike too, 1.1e-3 (etd1) and 1.5e-5 (etd2) here; not checked)
    # against bdf2 at dt/4 (itself within 6.2e-8 of bdf2 at dt/8); the odd part is large:
    # θ(+1) − θ(−1) is 0.33 of θ(+1)
    ref = _faces_rows(_model(scheme="bdf2", dt=2.5e-4, **walls))[3::4]
    assert ref.shape == r.shape and np.allclose(ref[:, 0], r[:, 0], rtol=0, atol=1e-12)
    err = _errors(r, ref, t0=0.1)
    # measured etd1: 8.3e-4 .. 3.5e-3 (order 1); etd2: 9.2e-6 .. 1.7e-5 (order 2)
    assert np.max(err) < (3e-2 if scheme == "etd1" else 2e-4), err
    assert np.max(np.abs(r[:, 3] - r[:, 4])) > 0.1 * np.max(np.abs(r[:, 3]))


def test_a_restart_from_a_checkpoint_is_bit_for_bit(tmp_path):
    kw = {**BRAKE, "friction": "set-valued", "tau_end": 2.0}
    whole, second = restarted_tail(lambda: _model(**kw), _rows, tmp_path, 1.0)
    assert np.array_equal(whole.now.theta, second.now.theta)
    assert np.array_equal(whole.now.ext["layer_R"], second.now.ext["layer_R"])


def test_a_restart_that_adds_or_drops_wall_right_is_refused(tmp_path):
    """The amplitudes of a checkpoint without wall_right have no odd modes: no silent restart.

    Before the check, the scatter zero-padded the state: p jumped from 4.39 to 0 at the
    restart time and the run went on without a word.
    """
    sym = {"friction": "set-valued", "tau_end": 1.0}
    for ck_kw, run_kw in ((sym, {**sym, **BRAKE}), ({**sym, **BRAKE}, sym)):
        first = _model(**ck_kw)
        for _ in first.evolve(tau_end=0.5):
            pass
        save_checkpoint(first, tmp_path / "ck.npz", series_rows=0)
        with pytest.raises(ParameterError, match=r"amplitudes.*wall_right"):
            load_checkpoint(_model(**run_kw), tmp_path / "ck.npz")


@pytest.mark.mpi
def test_mpi_gives_the_serial_result(comm):
    par = _rows(_model(comm, **BRAKE))
    ser = _rows(_model(SELF, **BRAKE))
    # every rank computes the reduced model redundantly: the same numbers
    assert np.array_equal(par, ser)


def test_the_compiled_loop_takes_wall_right():
    # (held to the Python coupler in tests/test_compiled_faces.py)
    from fe_frog.models.compiled import CompiledCoupler

    scene = Scene.from_dict({**QUIET, "model": "modal", "engine": "auto", **BRAKE})
    assert unsupported(scene.values) == []
    m = tracked(make_coupler(SELF, scene))
    assert isinstance(m, CompiledCoupler) and not getattr(m, "engine_why", None)
    assert m.th.faces and m.th.describe()["odd_modes"] == scene["modes"]


def test_the_planner_chooses_only_models_that_take_wall_right():
    from fe_frog.analysis.planner import plan_scene

    for rtol in (1e-2, 1e-4):
        scene = Scene.from_dict({"model": "auto", "outputs": ["series"],
                                 "accuracy_rtol": rtol, **BRAKE})  # fmt: skip
        plan = plan_scene(scene)
        assert plan.choice["model"] in ("fe", "modal")
        assert all(a["family"] != "lumped" for a in plan.alternatives)
        assert any("wall_right" in r for r in plan.reasoning)
        assert not any(r.startswith("lumped:") for r in plan.reasoning)  # never costed
    # without wall_right the lumped model is costed (and here found short of the target)
    plan = plan_scene(Scene.from_dict({"model": "auto", "outputs": ["series"],
                                       "accuracy_rtol": 3e-2}))  # fmt: skip
    assert any(r.startswith("lumped:") for r in plan.reasoning) or any(
        a["family"] == "lumped" for a in plan.alternatives)


def test_the_error_estimate_brackets_the_true_error_under_wall_right():
    """The estimate's modal companion now runs these walls (it used to stop, unreliable).

    Scene: the default at ε1 = 700, Bi = 4, τ_end = 10, a 1 cm steel layer on the right.
    True error against the FE model P2/32 cells, SDIRK2 at dt/8 = 1.25e-3: measured, it
    changes p_final by 1.2e-8 at dt/16, and agrees with the modal model at 64 + 64 modes
    (same steps, Richardson) to 4.2e-7 (p_final) and 9.6e-7 (zdot_final) relative, far
    below the errors measured here (≥ 2e-2 relative in p_final).
    """
    from fe_frog.analysis import error_estimate as ee
    from fe_frog.analysis.diagnostics import diagnose

    quiet = {k: v for k, v in QUIET.items() if k != "engine"}
    right = ("wall_right", {**STEEL_WALL, "Bi_contact": 4.0})
    base = Scene.default([("tau_end", 10.0), ("eps1", 700.0), ("Bi", 4.0), right])
    base = base.replace(**quiet)

    def run(scene):
        m = tracked(make_coupler(SELF, scene))
        s = ee.series_of(m, scene["tau_end"])
        d = diagnose(s["tau"], s["zdot"], s["p"], s["theta_wall"], None, eps0=scene["eps0"])
        q = ee.quantities_of(d, {"zdot": s["zdot"][-1], "p": s["p"][-1]})
        return q, d, ee.events_per_cycle(s["tau"], s["zdot"], None, d, scene["eps0"])

    ref = run(base.replace(model="fe", degree=2, cells=32, scheme="sdirk2",
                           dt=base["dt"] / 8, output_dtau=10.0))[0]  # fmt: skip
    for kw in ({"cells": 6, "dt": 0.02}, {"model": "modal", "modes": 3, "dt": 0.005,
                                          "scheme": "be"}):  # fmt: skip
        scene = base.replace(**kw)
        q, d, events = run(scene)
        est = ee.estimate_errors(scene, q, regime=d.get("regime"), events=events,
                                 dt_fixed=scene["dt"], solve_s=1.0)  # fmt: skip
        assert est["reasons"] == [], est["reasons"]
        assert "error" not in est["companions"]["space"]
        # measured (true, estimate): FE 6 cells p_final 2.98e-2, 2.91e-2; zdot_final
        # 4.2e-6, 4.1e-6; modal M = 3 (backward Euler) 1.81e-2, 1.74e-2; 2.4e-6, 2.5e-6
        for k in ("p_final", "zdot_final"):
            assert est[k]["reliable"], (k, est[k])
            true = abs(q[k] - ref[k])
            assert 0.5 * true <= est[k]["absolute"] <= 10.0 * true + 1e-6, (k, true, est[k])
        assert abs(q["p_final"] - ref["p_final"]) > 1e-2 * abs(ref["p_final"])
