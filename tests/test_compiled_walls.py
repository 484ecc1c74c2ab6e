"""The thermal-contact options on the compiled loop equal the Python coupler.

``loop_walls.c`` transcribes ``Stages._walls_stage`` and ``_exchange_solve``: for a
frozen exchange h the extra wall flux is affine in the frictional flux, G = a0 + a1 g
(``Walls.affine``), the body is solved with it, and h(p) or h(gap) is iterated by the
secant method to round-off. Held to the Python coupler per option (a numeric
``heat_partition``; ``Bi_contact`` as a number, a table, a formula; ``Bi_gap_law``
through located contact loss and closure; conducting walls behind h(p) and a partition,
with perfect contact, and through loss and closure) and with the loop's features (set-valued
friction with located events, adaptive SDIRK2, the velocity drive, etd2, backward
Euler): the same steps, events and counters, the wall ledger and the secant iterations;
the lumped model bit for bit, the modal and FE models to 10× the measured agreement.

Measured (``tests/test_compiled_walls.py``'s scenes, 2e-3 steps, relative to each
column's size, at least 1): the modal model's state 1.5e-14 (F 1.5e-13), the FE model's
1.4e-13 (F 2.8e-12: the regularized law's slope near ż = 0 amplifies ż's round-off), the
ledger 2.2e-13; with located events (τ included) 4.1e-13, the event locator's own
tolerance; the secant iterations equal but for ±3 in 10⁴ on the FE and modal models
(round-off decides whether a last iteration is needed).
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest

from fe_frog.config.capabilities import unsupported
from fe_frog.config.scene import Scene
from fe_frog.engine.checkpoint import load_checkpoint, save_checkpoint
from fe_frog.engine.coupler import Coupler
from fe_frog.models import make_coupler
from fe_frog.models.compiled import CompiledCoupler

SELF = MPI.COMM_SELF
KEYS = ("tau", "z", "zdot", "p", "theta_wall", "gap", "energy_residual", "F")
#: 10× the measured agreement of the state (module docstring), per model
RTOL = {"modal": 1.5e-13, "fe": 1.5e-12}
#: ... and of F (and of the ledger, relative to each total, at least 1)
RTOL_F = {"modal": 1.5e-12, "fe": 3e-11}
#: ... of both in a run with located events (τ included): the locator stops its
#: iterations at b − a ≤ 1e-12 max(1, τ), where depending on round-off; measured 4.1e-13
#: (modal, conducting walls, set-valued and adaptive), 2.9e-12 on the random scenes of
#: test_compiled_differential.py (its EVENT_STATE_RTOL)
EVENT_RTOL = 2.5e-11
LEDGER_RTOL = 2.5e-12
#: a conducting wall of another steel (λ = 50 W/(m K), a = 1.2e-5 m²/s, as thick as L)
WALL = {"wall": "conducting", "wall_lambda": 50.0, "wall_a": 1.2e-5, "wall_thickness": 0.01}
#: h_T swings below the plate's temperature: the contact opens and closes (two events)
LOSS = {"h_T": "2*cos(2*tau)", "tau_end": 6.0}
OPTIONS = {
    "partition": {"heat_partition": 0.8},
    "h(p) constant": {"Bi_contact": 3.0},
    "h(p) table": {"Bi_contact": [[0.0, 1.0], [1.0, 5.0], [3.0, 8.0]]},
    "h(p) formula": {"Bi_contact": "1 + 4*p**0.95", "heat_partition": 0.9},
    "h(gap) formula": {**LOSS, "Bi_gap_law": "0.3/(g + 0.1)", "heat_partition": 0.8,
                       "Bi_contact": 4.0},
    "h(gap) table": {**LOSS, "Bi_gap_law": [[0.0, 2.0], [0.5, 0.5]], "Bi_contact": "2 + 3*p"},
    "conducting, h(p)": {**WALL, "Bi_contact": "2 + 3*p", "heat_partition": 0.6},
    "conducting, contact": {**WALL, "heat_partition": "contact"},
    "conducting, h(gap)": {**LOSS, **WALL, "Bi_gap_law": "0.3/(g + 0.1)", "Bi_contact": 4.0,
                           "heat_partition": 0.8, "wall_theta_far": "4*cos(2*tau)"},
}  # fmt: skip
FEATURES = {
    "set-valued": {"friction": "set-valued", "heat_partition": 0.8,
                   "Bi_contact": "4.5 + 0.2*p", "tau_end": 12.0},
    "sdirk2 adaptive": {"scheme": "sdirk2", "adaptive": True, "rtol": 1e-4,
                        "Bi_contact": [[0.0, 1.0], [1.0, 5.0], [3.0, 8.0]],
                        "heat_partition": 0.7},
    "velocity drive": {"drive": "velocity", "zdot_drive": "0.5*cos(tau)",
                       "Bi_contact": "2 + p", "heat_partition": 0.5},
    "be, h(gap), set-valued": {**LOSS, "scheme": "be", "friction": "set-valued",
                               "Bi_gap_law": "0.3/(g + 0.1)", "Bi_contact": "2 + 3*p"},
    "etd2": {"scheme": "etd2", "Bi_contact": "2 + p", "heat_partition": 0.6},
    # (warm from the start: from θ0 = 0 against cold walls p starts at 0, and round-off
    # decides whether a contact loss at τ ≈ 1e-4 is located, in either engine)
    "conducting, set-valued, adaptive": {**WALL, "scheme": "sdirk2", "adaptive": True,
                                         "friction": "set-valued", "heat_partition": "contact",
                                         "theta0": 0.5, "wall_theta0": 0.5, "tau_end": 10.0},
    "conducting, velocity drive, be": {**WALL, "scheme": "be", "drive": "velocity",
                                       "zdot_drive": "0.5*cos(tau)", "wall_cells": 8,
                                       "heat_partition": "contact"},
}  # fmt: skip
COUNTERS = ("steps", "rejected", "events", "stick_to_slip", "slip_to_stick", "contact_loss",
            "contact_closure")  # fmt: skip
LEDGER = ("friction_heat", "into_walls", "far_side_inflow", "plate_heat_change")


def _scene(model: str, engine: str, **kw) -> Scene:
    base = {"outputs": ["series"], "dt": 2e-3, "scheme": "bdf2", "tau_end": 8.0, "cells": 16,
            "modes": 16}  # fmt: skip
    return Scene.from_dict({**base, "model": model, **kw, "engine": engine})


def _run(model: str, engine: str, comm=SELF, **kw):
    m = make_coupler(comm, _scene(model, engine, **kw))
    rows, flags = [], []
    for i in m.evolve():
        rows.append([getattr(i, k) for k in KEYS])
        flags.append((i.event, i.stick, i.contact, i.milestone))
    return m, np.array(rows), flags


def _held_equal(model: str, kw: dict, comm=SELF) -> tuple:
    """Both engines on one scene; asserts what must be equal, returns the coupler pair."""
    py, a, fa = _run(model, "python", comm, **kw)
    cc, b, fb = _run(model, "compiled", comm, **kw)
    assert isinstance(cc, CompiledCoupler) and not isinstance(py, CompiledCoupler)
    assert [getattr(cc.counters, k) for k in COUNTERS] == [getattr(py.counters, k)
                                                           for k in COUNTERS]  # fmt: skip
    assert fa == fb  # every row's event, stick, contact and milestone flags
    assert a.shape == b.shape
    wa, wb = py.walls_balance(), cc.walls_balance()
    xa, xb = (m.counters.extra.get("exchange_iterations") for m in (py, cc))
    if model == "lumped":  # one mode: the same operations in the same order
        assert np.array_equal(a, b) and np.array_equal(py.now.theta, cc.now.theta)
        assert wa == wb and xa == xb
        assert py.counters.event_trials == cc.counters.event_trials
        return py, cc
    d = np.abs(a - b).max(axis=0) / np.maximum(np.abs(a).max(axis=0), 1.0)
    events = py.counters.events > 0
    assert d[:-1].max() <= (EVENT_RTOL if events else RTOL[model]), d
    assert d[-1] <= (EVENT_RTOL if events else RTOL_F[model]), d
    for k in LEDGER:
        assert abs(wa[k] - wb[k]) <= LEDGER_RTOL * max(1.0, abs(wa[k])), k
    assert (xa is None) == (xb is None)
    if xa is not None:  # round-off decides a last secant iteration, now and then
        assert abs(xa - xb) <= 30  # measured: 3
    return py, cc


@pytest.mark.parametrize("model", ["lumped", "modal", "fe"])
@pytest.mark.parametrize("option", list(OPTIONS))
def test_each_wall_option_is_the_python_coupler(model, option):
    kw = OPTIONS[option]
    py, cc = _held_equal(model, kw)
    if "Bi_gap_law" in kw:
        assert py.counters.contact_loss >= 1 and py.counters.contact_closure >= 1
    varies = any(isinstance(kw.get(k), str | list) for k in ("Bi_contact", "Bi_gap_law"))
    assert (py.counters.extra.get("exchange_iterations", 0) > 0) == varies
    assert abs(cc.walls_balance()["total_residual"]) < 1e-12  # the ledger closes
    if "wall" in kw:  # the layer's temperatures
        la, lb = py.now.ext["layer"], cc.now.ext["layer"]
        tol = 0.0 if model == "lumped" else RTOL[model]
        assert np.allclose(la, lb, rtol=0.0, atol=tol)


@pytest.mark.parametrize("model", ["lumped", "modal", "fe"])
@pytest.mark.parametrize("feature", list(FEATURES))
def test_the_wall_options_with_events_adaptivity_and_the_drive(model, feature):
    kw = FEATURES[feature]
    if model == "fe" and kw.get("scheme") == "etd2":
        pytest.skip("no exponential heat step for the FE model")
    py, _ = _held_equal(model, kw)
    if feature == "set-valued" and model != "lumped":
        assert py.counters.stick_to_slip >= 1 and py.counters.slip_to_stick >= 1
    if kw.get("adaptive"):
        assert py.counters.rejected >= 1


def test_auto_takes_the_compiled_loop_for_the_walls_and_says_why_not_otherwise():
    kw = {"Bi_contact": "2 + p", "heat_partition": 0.7, "Bi_gap_law": [[0.0, 1.0], [1.0, 0.5]]}
    assert isinstance(make_coupler(SELF, _scene("modal", "auto", **kw)), CompiledCoupler)
    # arithmetic on two comparisons: Python computes it on ints, the loop does not translate it
    refused = _scene("modal", "auto", Bi_contact="1 + ((p > 1) + (p > 2))")
    m = make_coupler(SELF, refused)
    assert type(m) is Coupler
    assert any("Bi_contact" in w and "comparison" in w for w in m.engine_why)
    assert unsupported(refused.values) == m.engine_why
    assert isinstance(make_coupler(SELF, _scene("fe", "auto", **WALL)), CompiledCoupler)
    m = make_coupler(SELF, _scene("lumped", "auto", **WALL, wall_theta_far="(tau > 1) - (tau > 2)"))
    assert type(m) is Coupler and "wall_theta_far" in m.engine_why[0]


@pytest.mark.parametrize("option", ["h(gap) formula", "conducting, h(gap)"])
@pytest.mark.parametrize("model", ["lumped", "modal"])
def test_a_consumer_that_stops_early_leaves_the_python_coupler_state(model, option):
    kw = {**OPTIONS[option], "tau_end": 6.0}
    states = []
    for engine in ("python", "compiled"):
        m = make_coupler(SELF, _scene(model, engine, **kw))
        for info in m.evolve():
            if info.gap > 1e-3:  # in the open phase, inside a kernel call
                break
        states.append((m.state(), m.now.reaction, m))
    (sa, ra, pa), (sb, rb, pb) = states
    assert sa.contact_open and sb.contact_open and sa.counters.steps == sb.counters.steps
    assert sa.tau == sb.tau if model == "lumped" else sa.tau == pytest.approx(sb.tau, rel=1e-12)
    for k in ("Fric", "Win", "Far"):
        if model == "lumped":
            assert sa.now.ext[k] == sb.now.ext[k] and sa.prev.ext[k] == sb.prev.ext[k]
        else:
            assert sa.now.ext[k] == pytest.approx(sb.now.ext[k], rel=LEDGER_RTOL, abs=1e-14)
    assert ra == rb if model == "lumped" else ra == pytest.approx(rb, rel=1e-12)
    if "wall" in kw:
        for a, b in ((sa.now, sb.now), (sa.prev, sb.prev)):
            la, lb = a.ext["layer"], b.ext["layer"]
            assert np.array_equal(la, lb) if model == "lumped" else np.allclose(la, lb, atol=1e-13)
    xa, xb = (m.counters.extra["exchange_iterations"] for m in (pa, pb))
    assert xa == xb if model == "lumped" else abs(xa - xb) <= 30


def restarted(scene, tmp_path, first: str, kw: dict):
    """The lumped run of ``kw`` whole (compiled), and restarted at τ = 2 from a checkpoint
    taken on engine ``first``; asserts the restarted series is the whole run's tail.

    ``scene(model, engine, **kw)`` builds the scenes (each test file's own builder).
    """
    whole = make_coupler(SELF, scene("lumped", "compiled", **kw))
    a = np.array([[getattr(i, k) for k in KEYS] for i in whole.evolve()])
    part = make_coupler(SELF, scene("lumped", first, **kw))
    for _ in part.evolve(tau_end=2.0):
        pass
    save_checkpoint(part, tmp_path / "ck.npz", series_rows=0)
    second = make_coupler(SELF, scene("lumped", "compiled", **kw))
    load_checkpoint(second, tmp_path / "ck.npz")
    b = np.array([[getattr(i, k) for k in KEYS] for i in second.evolve()])
    assert np.array_equal(a[-len(b) :], b)
    return whole, second


@pytest.mark.parametrize("option", ["h(gap) formula", "conducting, h(gap)"])
@pytest.mark.parametrize("first", ["compiled", "python"])
def test_a_restart_from_a_checkpoint_is_bit_for_bit_on_either_engine(tmp_path, first, option):
    kw = {**OPTIONS[option], "tau_end": 4.0}
    whole, second = restarted(_scene, tmp_path, first, kw)
    assert whole.walls_balance() == second.walls_balance()
    assert whole.counters.extra == second.counters.extra or first == "python"
    if "wall" in kw:
        assert np.array_equal(whole.now.ext["layer"], second.now.ext["layer"])


@pytest.mark.mpi
@pytest.mark.parametrize("feature", ["set-valued", "conducting, set-valued, adaptive"])
@pytest.mark.parametrize("model", ["modal", "fe"])
def test_on_several_ranks_the_compiled_walls_are_the_serial_run(comm, model, feature):
    kw = {**FEATURES[feature], "tau_end": 6.0}
    dist, b, _ = _run(model, "compiled", comm, **kw)
    serial, c, _ = _run(model, "compiled", SELF, **kw)
    assert isinstance(dist, CompiledCoupler)
    assert np.array_equal(b, c) and dist.walls_balance() == serial.walls_balance()
    assert comm.allgather(b.tobytes()) == [b.tobytes()] * comm.size
    _held_equal(model, kw, comm)  # and the (distributed, for fe) Python coupler
