"""Walls that differ (``wall_right``) on the compiled loop equal the Python coupler.

``loop_faces.c`` transcribes :func:`fe_frog.engine.faces.faces_stage`: each face its own
exchange h_i (numbers, tables, formulas of p or of the gap), partition, sink or layer,
the 2 × 2 closed-form solve for G_L, G_R, the joint secant on the one scalar; the
diagonal models' right-face unit response (resolvent and exponential step, the odd flux
slot of the modal model) is formed in ``stage()``. Held to the Python coupler on the same
scenes: the same steps, events, stick flags and counters, the wall ledger with its right
wall's part (``WinR``, ``FarR``), both layers and the secant iterations.

Measured (these scenes, 2e-3 steps; relative to each column's size, at least 1): the
lumped model bit for bit (``array_equal``, the ledger and the iteration count included);
the modal model (8 + 8 modes) 5.0e-14 in the state without events (F 1.4e-13, but 2.5e-10
on the adaptive SDIRK2 scene, where the regularized law's steep slope near ż = 0 amplifies
ż's round-off of 3.7e-15), 4.4e-13
with located events (τ included; the locator's own tolerance), the ledger 3.6e-14, the
layers 3.1e-14; the secant iterations equal or ±2 over a run.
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
#: 10× the measured agreement of the modal model (module docstring): the state, F, with
#: located events, the ledger and the layers
RTOL, RTOL_F, EVENT_RTOL, LEDGER_RTOL, LAYER_ATOL = 5e-13, 3e-9, 5e-12, 5e-13, 5e-13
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
    base = {"outputs": ["series"], "dt": 2e-3, "scheme": "bdf2", "tau_end": 8.0, "modes": 8}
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
    d = np.abs(a - b).max(axis=0) / np.maximum(np.abs(a).max(axis=0), 1.0)
    events = py.counters.events > 0
    assert d[:-1].max() <= (EVENT_RTOL if events else RTOL), d
    assert d[-1] <= (EVENT_RTOL if events else RTOL_F), d
    for k in wa:
        if isinstance(wa[k], float):
            assert abs(wa[k] - wb[k]) <= LEDGER_RTOL * max(1.0, abs(wa[k])), k
    for k in layers:
        assert np.allclose(py.now.ext[k], cc.now.ext[k], rtol=0.0, atol=LAYER_ATOL), k
    # round-off decides a last secant iteration, and an event locator's trial, now and then
    assert abs(py.counters.event_trials - cc.counters.event_trials) <= 3  # measured: ≤ 1
    assert (xa is None) == (xb is None)
    if xa is not None:
        assert abs(xa - xb) <= 20  # measured: ≤ 2
    return py, cc


@pytest.mark.parametrize("model", ["lumped", "modal"])
@pytest.mark.parametrize("name", list(SCENES))
def test_walls_that_differ_on_the_compiled_loop_are_the_python_coupler(model, name):
    kw = SCENES[name]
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


@pytest.mark.parametrize("model", ["lumped", "modal"])
def test_auto_takes_the_compiled_loop_for_wall_right(model):
    scene = _scene(model, "auto", **SCENES["h(p) sink | layer h(p) table"])
    assert unsupported(scene.values) == []
    assert isinstance(make_coupler(SELF, scene), CompiledCoupler)
    # a formula the loop does not translate keeps the Python loop, on either face
    refused = _scene(model, "auto", wall_right={"Bi_contact": "1 + ((p > 1) + (p > 2))"})
    m = make_coupler(SELF, refused)
    assert type(m) is Coupler and any("Bi_contact" in w for w in m.engine_why)


@pytest.mark.parametrize("first", ["compiled", "python"])
@pytest.mark.parametrize("name", ["loss, a right wall that cools", "set-valued, layer | perfect"])
def test_a_restart_with_wall_right_is_bit_for_bit_on_either_engine(tmp_path, first, name):
    kw = {**SCENES[name], "tau_end": 4.0}
    whole = make_coupler(SELF, _scene("lumped", "compiled", **kw))
    a = np.array([[getattr(i, k) for k in KEYS] for i in whole.evolve()])
    part = make_coupler(SELF, _scene("lumped", first, **kw))
    for _ in part.evolve(tau_end=2.0):
        pass
    save_checkpoint(part, tmp_path / "ck.npz", series_rows=0)
    second = make_coupler(SELF, _scene("lumped", "compiled", **kw))
    load_checkpoint(second, tmp_path / "ck.npz")
    b = np.array([[getattr(i, k) for k in KEYS] for i in second.evolve()])
    assert np.array_equal(a[-len(b) :], b)
    assert whole.walls_balance() == second.walls_balance()
    for k in ("layer", "layer_R"):
        if whole.now.ext.get(k) is not None:
            assert np.array_equal(whole.now.ext[k], second.now.ext[k])


@pytest.mark.parametrize("model", ["lumped", "modal"])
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
                assert np.allclose(x, y, rtol=LEDGER_RTOL, atol=LAYER_ATOL), k
    xa, xb = (m.counters.extra["exchange_iterations"] for m in (pa, pb))
    assert xa == xb if model == "lumped" else abs(xa - xb) <= 20


@pytest.mark.mpi
@pytest.mark.parametrize("name", ["set-valued, layer | perfect", "loss, a right wall that cools"])
def test_on_several_ranks_the_compiled_faces_are_the_serial_run(comm, name):
    kw = {**SCENES[name], "tau_end": 4.0}
    dist, b, _ = _run("modal", "compiled", comm, **kw)
    serial, c, _ = _run("modal", "compiled", SELF, **kw)
    assert isinstance(dist, CompiledCoupler)
    assert np.array_equal(b, c) and dist.walls_balance() == serial.walls_balance()
    assert comm.allgather(b.tobytes()) == [b.tobytes()] * comm.size
