"""The 2-D plate leaves both walls and comes back: located events, and Bi_gap at open nodes.

What the plate must reproduce, and where each reference comes from:

* a cold plate (θ0 = −1) with the walls at 0 never touches them: p = 0 throughout, no
  friction, and the drive alone accelerates it, ż = ε1 m0 τ (as the 1-D models do,
  tests/test_contact.py);
* with constrained ends on a tensor mesh, a field θ(x) stays θ(x) (the heat operator
  and the Robin coefficient are uniform in z while every wall node shares one contact
  state), u = (u_x(x), 0) is exact, and p̄ = θ̄ (eq. 9): the plate *is* the 1-D P1 model
  on the same x-nodes (docs/plate2d.md §3). So the whole series through a closure
  (and a loss) with Bi_gap ≠ Bi equals the 1-D FE model's to round-off and the event
  root finder's tolerance, and the closure instant is that of the eq. (28) series up to
  the 1-D model's own discretization error (tests/test_contact.py computes the series);
* the order of the located events in dt is measured by self-convergence (differences of
  successive halvings), through the kink the change Bi -> Bi_gap makes;
* the discrete energy balance closes to round-off through partial lift-off with Bi_gap
  at the open nodes and through whole-plate loss and closure (free ends).
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest
from conftest import tracked
from test_contact import _closure_instant

from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.run import make_model

SELF = MPI.COMM_SELF
CONTACT_EVENTS = ("contact-loss", "contact-closure")
TIME = {"dt": 2e-3, "scheme": "bdf2"}
#: the constrained tensor plate that is the 1-D model (4 cells along z are enough)
PLATE_1D = {"model": "plate2d", "plate_mesh": "structured", "aspect": 2.0, "mesh_nz": 4,
            "ends": "constrained", "cells": 16}  # fmt: skip
#: a free plate with lift-off at the corners (8 x 8 cells)
PLATE_FREE = {"model": "plate2d", "plate_mesh": "structured", "aspect": 2.0, "mesh_nz": 8,
              "ends": "free", "cells": 8}  # fmt: skip
LOSS_AND_CLOSURE = {"theta0": -1.0, "h_T": "2*cos(2*tau)", "tau_end": 6.0, "Bi_gap": 1.0}


def _run(comm=SELF, **kw):
    """(the coupler, every StepInfo) of one run."""
    m = tracked(make_model(comm, Scene.from_dict({"outputs": ["series"], "fields": False, **TIME,
                                            **kw})))  # fmt: skip
    return m, list(m.evolve())


def _events(infos) -> list[tuple[float, str]]:
    return [(i.tau, i.event) for i in infos if i.event in CONTACT_EVENTS]


def _series(infos) -> np.ndarray:
    return np.array([[i.tau, i.z, i.zdot, i.p, i.theta_wall, i.gap] for i in infos])


def test_a_cold_plate_never_touches_the_walls():
    m, infos = _run(**PLATE_FREE, theta0=-1.0, h_T="0", tau_end=1.0)
    eps1, m0 = m.eps1, m.m0
    assert m.contact_open and not _events(infos)
    assert all(i.p == 0.0 and i.friction_force == 0.0 and not i.contact for i in infos)
    tau = np.array([i.tau for i in infos])
    zd = np.array([i.zdot for i in infos])
    # BDF2 integrates the free flight's velocity exactly: measured 1.2e-14 relative
    assert np.max(np.abs(zd - eps1 * m0 * tau)) <= 3e-13 * eps1 * m0 * tau[-1]
    # the clearance: positive, and closing as the plate warms towards the walls' 0
    gaps = np.array([i.gap for i in infos[1:]])
    assert np.all(gaps > 0.0) and np.all(np.diff(gaps) < 0.0)


@pytest.mark.parametrize("Bi_gap", [0.5, 2.0])
def test_a_cold_plate_warming_through_the_gap_closes_as_the_1d_model(Bi_gap):
    kw = {"theta0": -1.0, "h_T": "step", "Bi": 5.0, "Bi_gap": Bi_gap,
          "tau_end": 1.0 if Bi_gap == 2.0 else 2.0}  # fmt: skip
    m, plate = _run(**PLATE_1D, **kw)
    _, fe = _run(model="fe", cells=16, **kw)
    ev = _events(plate)
    assert [e for _, e in ev] == ["contact-closure"] and m.counters.contact_closure == 1
    ((t_1d, _),) = _events(fe)
    # the same model: measured 8e-14 (Bi_gap 0.5) apart, the event root finder's tolerance
    assert abs(ev[0][0] - t_1d) <= 1e-11
    a, b = _series(plate), _series(fe)
    assert a.shape == b.shape
    # measured: 2.5e-11 relative to each column's range (the Newton/solver round-off)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, np.abs(b).max()))
    # against the eq. (28) series: the spatial error of the 1-D P1 lumped-mass model at
    # 16 cells (h = 1/8), which the plate shares; measured 1.04e-3 (Bi_gap 0.5), 1.37e-3
    # (2.0); tests/test_contact.py takes it to 9e-7 with 64 P2 cells
    assert abs(ev[0][0] - _closure_instant(Bi_gap)) <= 2e-3
    row = next(i for i in plate if i.event == "contact-closure")
    assert row.p == 0.0 and row.contact
    assert plate[-1].p > 0.0  # heated by the walls at 1, the pressure builds up


def test_loss_and_closure_through_the_kink_equal_the_1d_model():
    m, plate = _run(**PLATE_1D, **LOSS_AND_CLOSURE)
    _, fe = _run(model="fe", cells=16, **LOSS_AND_CLOSURE)
    ev, ev_1d = _events(plate), _events(fe)
    assert [e for _, e in ev] == [e for _, e in ev_1d] == [
        "contact-closure", "contact-loss", "contact-closure"]
    # measured: 1.7e-13 apart
    assert np.max(np.abs(np.array([t for t, _ in ev]) - [t for t, _ in ev_1d])) <= 1e-11
    np.testing.assert_allclose(_series(plate), _series(fe), rtol=0, atol=1e-9 * 400.0)
    assert m.counters.contact_loss == 1 and m.counters.contact_closure == 2


def _closure_instant_and_end(scheme: str, dt: float) -> tuple[float, float]:
    """(located closure instant, θ(±1) at the end) of a cold plate warming through the gap."""
    _, infos = _run(**{**PLATE_1D, "cells": 8, "mesh_nz": 2}, theta0=-1.0, h_T="step",
                    Bi=5.0, Bi_gap=0.5, h_F=0.0, tau_end=2.0, dt=dt, scheme=scheme)  # fmt: skip
    ((t, _),) = _events(infos)
    return t, infos[-1].theta_wall


@pytest.mark.parametrize(("scheme", "order"), [("sdirk2", 2), ("bdf2", 2), ("be", 1)])
def test_the_located_closure_converges_at_the_schemes_order(scheme, order):
    dts = (0.02, 0.01, 0.005, 0.0025)
    vals = np.array([_closure_instant_and_end(scheme, dt) for dt in dts])
    diffs = np.abs(np.diff(vals, axis=0))
    rates = np.log2(diffs[:-1] / diffs[1:])
    # measured (instant, θ(±1) after the kink), dt = 0.02 ... 0.0025: sdirk2 1.99, 2.00
    # and 1.98, 2.01; bdf2 2.01, 2.00 and 1.89, 1.95 (restarted by one BE step at the
    # event); be 1.00, 1.00 and 1.02, 1.01
    assert np.all(rates > order - 0.15) and np.all(rates < order + 0.5), rates


def test_the_energy_balance_holds_through_lift_off_loss_and_closure():
    m, infos = _run(**PLATE_FREE, **LOSS_AND_CLOSURE)
    ev = _events(infos)
    assert {e for _, e in ev} == set(CONTACT_EVENTS)
    d = m.describe()
    # partial lift-off at the corners: the heat operator followed the open nodes
    assert d["open_heat_operators"] > 2 and d["contact_updates"] > 0
    for info in infos:
        if info.event in CONTACT_EVENTS:
            assert info.p == 0.0
        if not info.contact:
            assert info.p == 0.0 and info.friction_force == 0.0 and info.gap >= 0.0
    # measured: 9.2e-14 (round-off of the increments)
    assert max(abs(i.energy_residual) for i in infos) <= 1e-12


def test_a_plate_that_never_opens_is_bit_identical_whatever_bi_gap():
    # constrained tensor plate heated by friction from rest: every node stays in contact
    kw = {**PLATE_1D, "tau_end": 0.5, "contact": "unilateral"}
    m, a = _run(**kw)
    _, b = _run(**kw, Bi_gap=0.5)
    assert not _events(a) and m.fe.heat.open_builds == 0
    assert np.array_equal(_series(a), _series(b))


@pytest.mark.mpi
def test_mpi_gives_the_serial_result(comm):
    # (the constrained plate: with partial lift-off and Bi_gap != Bi a stage whose active
    # set and exchange cycle keeps its heat operator, and where that happens depends on
    # round-off: serial and parallel then differ by about a step near the loss)
    _, par = _run(comm, **PLATE_1D, **LOSS_AND_CLOSURE)
    _, ser = _run(SELF, **PLATE_1D, **LOSS_AND_CLOSURE)
    assert [e for _, e in _events(par)] == [e for _, e in _events(ser)]
    a, b = _series(par), _series(ser)
    assert a.shape == b.shape
    # measured on 2 ranks: 7.1e-15 of each column's largest value (the solvers' round-off)
    for k in range(a.shape[1]):
        np.testing.assert_allclose(a[:, k], b[:, k], rtol=1e-9, atol=1e-9 * np.abs(b[:, k]).max())


@pytest.mark.parametrize("bad", [{"Bi_gap": -1.0}, {"Bi_gap": float("nan")}])
def test_bad_bi_gap_is_rejected_for_the_plate(bad):
    with pytest.raises(ParameterError, match="Bi_gap"):
        Scene.from_dict({"model": "plate2d", **bad})
