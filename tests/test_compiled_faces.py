"""Walls that differ (``wall_right``) on the compiled loop equal the Python coupler.

``loop_faces.c`` transcribes :func:`fe_frog.engine.faces.faces_stage`: each face its own
exchange h_i (numbers, tables, formulas of p or of the gap), partition, sink or layer,
the 2 × 2 closed-form solve for G_L, G_R, the joint secant on the one scalar; the
diagonal models' right-face unit response (resolvent and exponential step, the odd flux
slot of the modal model) is formed in ``stage()``. Held to the Python coupler on the same
scenes: the same steps, events, stick flags and counters, the wall ledger with its right
wall's part (``WinR``, ``FarR``), both layers and the secant iterations.

Measured (these scenes, 2e-3 steps, modal 8 + 8 modes, FE 16 P1 cells; relative to each
column's size, at least 1): the lumped model bit for bit (``array_equal``, the ledger,
the layers, the iteration and event-trial counts included). The modal model: the state
≤ 3.3e-14 without events, ≤ 9.2e-14 with located events (τ included), F ≤ 2.4e-13, the
ledger ≤ 1.1e-14, the layers ≤ 1.8e-14. The FE model: the state ≤ 3.5e-13 (≤ 5.6e-13 with
events), F ≤ 6.5e-12, the ledger ≤ 1.5e-13, the layers ≤ 4.7e-13. On the adaptive SDIRK2
scene F differs by 2.5e-10 (modal) and 2.2e-8 (FE) at one row where ż ≈ 5e-5 lies in the
regularized law's creep zone (|ż| < ε0 = 1e-4, F ∝ ż there): ż's absolute round-off
(2e-11 on the FE model) times the slope F/ż ≈ 1.7e3. Secant iterations equal or ±4 over a
run, event-locator trials ±1 (round-off decides a last iteration or trial).
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest
from test_compiled_walls import restarted

from fe_frog.config.capabilities import unsupported
from fe_frog.config.scene import Scene
from fe_frog.engine.coupler import Coupler
from fe_frog.models import make_coupler
from fe_frog.models.compiled import CompiledCoupler

SELF = MPI.COMM_SELF
KEYS = ("tau", "z", "zdot", "p", "theta_wall", "gap", "energy_residual", "F")
#: 10× the measured agreement of the modal model (module docstring): the state, F, with
#: located events, the ledger and the layers
TOL = {"modal": dict(state=4e-13, F=3e-12, F_adaptive=3e-9, events=1e-12, ledger=1.5e-13,
                     layer=2e-13),
       "fe": dict(state=4e-12, F=7e-11, F_adaptive=3e-7, events=6e-12, ledger=1.5e-12,
                  layer=5e-12)}  # fmt: skip
#: a conducting wall (λ = 50 W/(m K), a = 1.2e-5 m²/s, 1 cm) and §11's steel (λ = 21)
WALL = {"wall": "conducting", "wall_lambda": 50.0, "wall_a": 1.2e-5, "wall_thickness": 0.01}
STEEL = {"wall": "conducting", "wall_lambda": 21.0, "wall_a": 5.9e-6, "wall_thickness": 0.01}
#: h_T swings below the plate's temperature: the contact opens and closes
LOSS = {"h_T": "2*cos(2*tau)", "tau_end": 10.0}
SCENES = {
    "sink | sink": {"Bi_contact": "1 + 4*p", "heat_partition": 0.8,
                    "wall_right": {"Bi_contact": 1.0, "heat_partition": 0.5}},
    "sink | steel": {"wall_right": {**STEEL, "Bi_contact": 5.0}},
    "h(p) sink | layer h(p) table": {"Bi_contact": "2 + 3*p", "heat_partition": 0.7,
                                     "wall_right": {**WALL, "heat_partition": 0.6,
                                                    "Bi_contact": [[0.0, 1.0], [1.0, 5.0],
                                                                   [3.0, 8.0]]}},
    "layer | sink": {**WALL, "Bi_contact": "2 + p", "heat_partition": 0.6,
                     "wall_right": {"wall": "sink", "Bi_contact": 2.0}},
    "sink | perfect contact": {"heat_partition": 0.8,
                               "wall_right": {**STEEL, "heat_partition": "contact"}},
    "perfect contact | layer": {**WALL, "heat_partition": "contact",
                                "wall_right": {**STEEL, "heat_partition": 0.5}},
    # the right wall's far side cools: loss and closure with a gas gap per face
    "loss, a right wall that cools": {**LOSS, "Bi_gap_law": "0.3/(g + 0.1)", "Bi_contact": 4.0,
                                      "heat_partition": 0.8,
                                      "wall_right": {**WALL, "wall_theta_far": "2*cos(2*tau)",
                                                     "Bi_gap_law": [[0.0, 2.0], [0.5, 0.5]],
                                                     "Bi_contact": "2 + 3*p"}},
    "loss, sinks that differ": {**LOSS, "Bi_gap_law": "0.3/(g + 0.1)", "Bi_contact": 4.0,
                                "heat_partition": 0.8,
                                "wall_right": {"Bi_gap_law": [[0.0, 2.0], [0.5, 0.5]],
                                               "Bi_contact": "2 + 3*p", "heat_partition": 0.5}},
    "set-valued": {"friction": "set-valued", "Bi_contact": "4.5 + 0.2*p", "tau_end": 12.0,
                   "heat_partition": 0.8, "wall_right": {"Bi_contact": 2.0}},
    "set-valued, layer | perfect": {"friction": "set-valued", "tau_end": 10.0, **WALL,
                                    "heat_partition": 0.7, "theta0": 0.5, "wall_theta0": 0.5,
                                    "wall_right": {**STEEL, "heat_partition": "contact",
                                                   "wall_theta0": 0.2}},
    "sdirk2 adaptive": {"scheme": "sdirk2", "adaptive": True, "rtol": 1e-4,
                        "Bi_contact": "2 + p", "heat_partition": 0.7,
                        "wall_right": {**WALL, "heat_partition": 0.6}},
    "velocity drive, be": {"scheme": "be", "drive": "velocity", "zdot_drive": "0.5*cos(tau)",
                           "Bi_contact": "2 + p", "wall_right": {**WALL, "wall_cells": 8}},
    "etd1, sinks": {"scheme": "etd1", "Bi_contact": "2 + p", "heat_partition": 0.6,
                    "wall_right": {"Bi_contact": 0.5, "heat_partition": 0.9}},
    "etd2, sinks": {"scheme": "etd2", "Bi_contact": "2 + p", "heat_partition": 0.6,
                    "wall_right": {"Bi_contact": 0.5, "heat_partition": 0.9}},
}  # fmt: skip
COUNTERS = ("steps", "rejected", "events", "stick_to_slip", "slip_to_stick", "contact_loss",
            "contact_closure")  # fmt: skip
LEDGER = ("friction_heat", "into_walls", "far_side_inflow", "plate_heat_change",
          "into_right_wall", "far_side_inflow_right")  # fmt: skip


def _scene(model: str, engine: str, **kw) -> Scene:
    base = {"outputs": ["series"], "dt": 2e-3, "scheme": "bdf2", "tau_end": 8.0, "modes": 8,
            "cells": 16}  # fmt: skip
    return Scene.from_dict({**base, "model": model, **kw, "engine": engine})


def _run(model: str, engine: str, comm=SELF, **kw):
    m = make_coupler(comm, _scene(model, engine, **kw))
    rows, flags = [], []
    for i in m.evolve():
        rows.append([getattr(i, k) for k in KEYS])
        flags.append((i.event, i.stick, i.contact, i.milestone))
    return m, np.array(rows), flags


def _balance(m) -> dict:
    """walls_balance() with the right wall's part (flattened)."""
    wb = dict(m.walls_balance())
    wb.update(wb.pop("right_wall", None) or {})
    return wb


def _held_equal(model: str, kw: dict, comm=SELF) -> tuple:
    """Both engines on one scene; asserts what must be equal, returns the coupler pair."""
    py, a, fa = _run(model, "python", comm, **kw)
    cc, b, fb = _run(model, "compiled", comm, **kw)
    assert isinstance(cc, CompiledCoupler) and not isinstance(py, CompiledCoupler)
    assert py.walls.right is not None and cc.walls.right is not None
    counts = [getattr(py.counters, k) for k in COUNTERS]
    assert [getattr(cc.counters, k) for k in COUNTERS] == counts
    assert fa == fb  # every row's event, stick, contact and milestone flags
    assert a.shape == b.shape
    wa, wb = _balance(py), _balance(cc)
    xa, xb = (m.counters.extra.get("exchange_iterations") for m in (py, cc))
    layers = [k for k in ("layer", "layer_R") if py.now.ext.get(k) is not None]
    if model == "lumped":  # one mode: the same operations in the same order
        assert np.array_equal(a, b) and np.array_equal(py.now.theta, cc.now.theta)
        assert wa == wb and xa == xb
        assert py.counters.event_trials == cc.counters.event_trials
        for k in layers:
            assert np.array_equal(py.now.ext[k], cc.now.ext[k])
            assert np.array_equal(py.prev.ext[k], cc.prev.ext[k])
        return py, cc
    tol = TOL[model]
    d = np.abs(a - b).max(axis=0) / np.maximum(np.abs(a).max(axis=0), 1.0)
    events = py.counters.events > 0
    assert d[:-1].max() <= (tol["events"] if events else tol["state"]), d
    F_tol = tol["F_adaptive"] if kw.get("adaptive") else tol["F"]
    assert d[-1] <= max(F_tol, tol["events"] if events else 0.0), d
    for k in wa:
        if isinstance(wa[k], float):
            assert abs(wa[k] - wb[k]) <= tol["ledger"] * max(1.0, abs(wa[k])), k
    for k in layers:
        assert np.allclose(py.now.ext[k], cc.now.ext[k], rtol=0.0, atol=tol["layer"]), k
    # round-off decides a last secant iteration, and an event locator's trial, now and then
    assert abs(py.counters.event_trials - cc.counters.event_trials) <= 10  # measured: ≤ 1
    assert (xa is None) == (xb is None)
    if xa is not None:
        assert abs(xa - xb) <= 40  # measured: ≤ 4
    return py, cc


@pytest.mark.parametrize("model", ["lumped", "modal", "fe"])
@pytest.mark.parametrize("name", list(SCENES))
def test_walls_that_differ_on_the_compiled_loop_are_the_python_coupler(model, name):
    kw = SCENES[name]
    if model == "fe" and kw.get("scheme", "").startswith("etd"):
        pytest.skip("no exponential heat step for the FE model")
    py, cc = _held_equal(model, kw)
    c = py.counters
    if "Bi_gap_law" in kw:
        assert c.contact_loss >= 1 and c.contact_closure >= 1
    if kw.get("friction") == "set-valued" and model != "lumped":
        assert c.stick_to_slip >= 1 and c.slip_to_stick >= 1
    if kw.get("adaptive"):
        assert c.rejected >= 1
    wb = cc.walls_balance()
    if not kw.get("scheme", "").startswith("etd"):  # etd's ledger: a quadrature, O(dt^k)
        assert abs(wb["total_residual"]) < 1e-12  # the ledger closes on the compiled run too
    for k in LEDGER:
        assert k in _balance(cc), k
    if model == "modal":  # θ is not even: the odd modes carry something
        assert np.abs(cc.now.theta[1]) > 1e-6
    if model == "fe":  # θ(−1) ≠ θ(+1) at the end of the run
        th = cc.th
        right = th.wall_right(cc.now.theta)
        assert abs((th.wall_sum(cc.now.theta) - right) - right) > 1e-6


@pytest.mark.parametrize("model", ["lumped", "modal", "fe"])
def test_auto_takes_the_compiled_loop_for_wall_right(model):
    scene = _scene(model, "auto", **SCENES["h(p) sink | layer h(p) table"])
    assert unsupported(scene.values) == []
    assert isinstance(make_coupler(SELF, scene), CompiledCoupler)
    # a formula the loop does not translate keeps the Python loop, on either face
    refused = _scene(model, "auto", wall_right={"Bi_contact": "1 + ((p > 1) + (p > 2))"})
    m = make_coupler(SELF, refused)
    assert not isinstance(m, CompiledCoupler) and isinstance(m, Coupler)
    assert any(w.startswith("wall_right.Bi_contact") for w in m.engine_why)


@pytest.mark.parametrize("first", ["compiled", "python"])
@pytest.mark.parametrize("name", ["loss, a right wall that cools", "set-valued, layer | perfect"])
def test_a_restart_with_wall_right_is_bit_for_bit_on_either_engine(tmp_path, first, name):
    kw = {**SCENES[name], "tau_end": 4.0}
    whole, second = restarted(_scene, tmp_path, first, kw)
    assert whole.walls_balance() == second.walls_balance()
    for k in ("layer", "layer_R"):
        if whole.now.ext.get(k) is not None:
            assert np.array_equal(whole.now.ext[k], second.now.ext[k])


@pytest.mark.parametrize("model", ["lumped", "modal", "fe"])
def test_a_consumer_that_stops_early_leaves_the_python_coupler_state(model):
    kw = SCENES["loss, a right wall that cools"]
    states = []
    for engine in ("python", "compiled"):
        m = make_coupler(SELF, _scene(model, engine, **kw))
        for info in m.evolve():
            if info.gap > 1e-3:  # in the open phase, inside a kernel call
                break
        states.append((m.state(), m))
    (sa, pa), (sb, pb) = states
    assert sa.contact_open and sb.contact_open and sa.counters.steps == sb.counters.steps
    for snap_a, snap_b in ((sa.now, sb.now), (sa.prev, sb.prev)):
        for k in ("Fric", "Win", "Far", "WinR", "FarR", "layer_R"):
            x, y = np.asarray(snap_a.ext[k]), np.asarray(snap_b.ext[k])
            if model == "lumped":
                assert np.array_equal(x, y), k
            else:
                tol = TOL[model]
                assert np.allclose(x, y, rtol=tol["ledger"], atol=tol["layer"]), k
    xa, xb = (m.counters.extra["exchange_iterations"] for m in (pa, pb))
    assert xa == xb if model == "lumped" else abs(xa - xb) <= 40


@pytest.mark.mpi
@pytest.mark.parametrize("model", ["modal", "fe"])
@pytest.mark.parametrize("name", ["set-valued, layer | perfect", "loss, a right wall that cools"])
def test_on_several_ranks_the_compiled_faces_are_the_serial_run(comm, model, name):
    kw = {**SCENES[name], "tau_end": 4.0}
    dist, b, _ = _run(model, "compiled", comm, **kw)
    serial, c, _ = _run(model, "compiled", SELF, **kw)
    assert isinstance(dist, CompiledCoupler)
    assert np.array_equal(b, c) and dist.walls_balance() == serial.walls_balance()
    assert comm.allgather(b.tobytes()) == [b.tobytes()] * comm.size


def test_the_banded_fe_backend_has_the_petsc_right_face():
    # the compiled FE model's Python steps (a hand-over) take BandedFEThermal.unit_right
    kw = SCENES["sink | steel"]
    py = make_coupler(SELF, _scene("fe", "python", **kw))
    cc = make_coupler(SELF, _scene("fe", "compiled", **kw))
    for c in (2e-3, 0.05):
        _u, Pa, wa = py.th.unit_right(c, keep=True)
        _v, Pb, wb = cc.th.unit_right(c, keep=True)
        # measured: ≤ 2.9e-16 relative (two LU factorizations of one matrix)
        assert Pb == pytest.approx(Pa, rel=3e-15) and wb == pytest.approx(wa, rel=3e-15)
        ua, ub = py.th.unit(c, keep=True)[0], cc.th.unit(c, keep=True)[0]
        assert 0.0 < wb < cc.th.wall_sum(ub)  # the right face's share of both faces' response
        assert cc.th.wall_right(ub) == pytest.approx(py.th.wall_right(ua), rel=3e-15)
