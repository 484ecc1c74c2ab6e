"""The 1-D FE model on the compiled loop equals the PETSc (Python) FE loop to round-off.

The compiled FE engine (:mod:`fe_frog.models.fe.banded`) runs ``loop_banded.c`` on the operators
DOLFINx assembled, in band form, with the whole system on every rank. It is the Python
coupler's algorithm on the same discretization; only the factorization of (M + c Kt)
(a band LU instead of PETSc's) and the order of the dot products differ.

Measured (this file's scene, 500 steps of stick-slip, 16 cells, P1/P2, lumped/consistent,
be/sdirk2/bdf2, reaction/eq9; serially and on 2 ranks against the distributed PETSc loop),
each quantity relative to its largest magnitude (at least 1): z, ż, p, θ(±1) and the
energy residual agree to 2.8e-13, θ at the end to 2.1e-13; the friction coefficient F and
the friction force to 2.5e-11 (P2, lumped, sdirk2: near ż = 0 the regularized law's slope,
about F0/eps0, amplifies ż's round-off). The tolerances are 10x the worst of each.

The features of loop.c on the FE loop (:data:`FEATURES`, this file's scene with each;
measured serially and on 2 ranks against the distributed PETSc loop): set-valued friction
with located stick/slip events, formula loads h_F and h_T, the velocity drive, adaptive
SDIRK2 (1079 steps, 21 rejections) and adaptive set-valued runs (10 and 5 rejections, 2
and 1 events): the same steps, rejections, events and every row's event and stick flag;
the state (τ included: located events move the step times by round-off) to 1.9e-13
(set-valued, sdirk2, P2; and adaptive set-valued on 2 ranks), θ at the end to 1.7e-13,
each within :data:`RTOL`. F of the adaptive regularized run differs by 1.4e-9 (relative
to max |F|): ż's difference through the regularized law's slope, within the bound of
:func:`_friction_within`. The count of the event locator's trials differs by one in two
scenes (where it stops inside its tolerance depends on round-off): not compared.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest

from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.models import make_coupler
from fe_frog.models.fe.banded import CompiledFrogSlider1D
from fe_frog.models.fe.problem import FrogSlider1D

#: 10x the measured worst (see the module docstring): the state, and F and the friction force
RTOL = 2.8e-12
RTOL_F = 2.5e-10
KEYS = ("tau", "z", "zdot", "p", "theta_wall", "F", "friction_force", "energy_residual")
BASE = {"outputs": ["series"], "plots": False, "checkpoint": False, "tau_end": 5.0,
        "dt": 0.01, "cells": 16, "output_dtau": 0.25}  # fmt: skip


def _scene(**kw) -> Scene:
    return Scene.from_dict({**BASE, **kw})


def _run(comm, **kw):
    model = make_coupler(comm, _scene(**kw))
    rows = np.array([[getattr(i, k) for k in KEYS] for i in model.evolve()])
    return model, rows


def _agree(a: np.ndarray, b: np.ndarray) -> bool:
    """|a − b| relative to each column's largest magnitude (at least 1) within the tolerances."""
    assert a.shape == b.shape
    d = np.max(np.abs(a - b) / np.maximum(np.abs(a).max(axis=0), 1.0), axis=0)
    f = [KEYS.index("F"), KEYS.index("friction_force")]
    return bool(np.max(np.delete(d, f)) <= RTOL and np.max(d[f]) <= RTOL_F)


#: the counters of the coupler both engines must agree on
COUNTERS = ("steps", "rejected", "events", "stick_to_slip", "slip_to_stick")


def _run_events(comm, **kw):
    """(the coupler, its rows, (event, stick) of each row)."""
    model = make_coupler(comm, _scene(**kw))
    rows, flags = [], []
    for i in model.evolve():
        rows.append([getattr(i, k) for k in KEYS])
        flags.append((i.event, i.stick))
    return model, np.array(rows), flags


def _friction_within(a: np.ndarray, b: np.ndarray, model) -> bool:
    """F within 2 |F'(ż)| |Δż| + RTOL max|F| (the law's slope amplifies ż's round-off)."""
    zd, F = KEYS.index("zdot"), KEYS.index("F")
    slope = np.array([model.scene.friction.value_and_slope(w)[1] for w in a[:, zd]])
    bound = 2.0 * np.abs(slope) * np.abs(a[:, zd] - b[:, zd]) + RTOL * np.abs(a[:, F]).max()
    return bool(np.all(np.abs(a[:, F] - b[:, F]) <= bound))


def _theta_petsc_order(model: CompiledFrogSlider1D) -> np.ndarray:
    return model.now.theta[model.th._own]


@pytest.mark.parametrize("pressure", ["reaction", "eq9"])
@pytest.mark.parametrize("scheme", ["be", "sdirk2", "bdf2"])
@pytest.mark.parametrize("mass", ["lumped", "consistent"])
@pytest.mark.parametrize("degree", [1, 2])
def test_compiled_fe_equals_the_python_fe_loop(comm, degree, mass, scheme, pressure):
    kw = {"degree": degree, "mass": mass, "scheme": scheme, "pressure": pressure}
    py, a = _run(comm, engine="python", **kw)
    cc, b = _run(comm, **kw)  # engine = "auto"
    assert type(py) is FrogSlider1D and type(cc) is CompiledFrogSlider1D
    assert _agree(a, b)
    assert np.array_equal(a[:, 0], b[:, 0])  # the same steps, milestones hit alike
    th_py = py.now.theta.array_r
    assert np.max(np.abs(_theta_petsc_order(cc) - th_py)) <= RTOL * max(1.0, np.abs(th_py).max())
    assert cc.counters.steps == py.counters.steps == 500
    # the C loop kept its factorizations: one per distinct c (BDF2: its BE start too)
    assert cc.operators_built() == (2 if scheme == "bdf2" else 1)


#: the features of loop.c on the FE loop (see the module docstring)
FEATURES = {
    "set-valued": {"friction": "set-valued"},
    "set-valued, sdirk2, P2": {"friction": "set-valued", "scheme": "sdirk2", "degree": 2,
                               "mass": "consistent"},
    "formula loads": {"h_F": "0.1*(1 + 0.3*sin(2*tau))", "h_T": "1 + 0.2*heaviside(tau - 2)"},
    "velocity drive": {"drive": "velocity", "zdot_drive": "0.5*cos(tau)"},
    "adaptive": {"adaptive": True, "scheme": "sdirk2"},
    "adaptive, set-valued": {"adaptive": True, "scheme": "sdirk2", "friction": "set-valued"},
    "adaptive, set-valued, formulas, P2": {
        "adaptive": True, "scheme": "sdirk2", "friction": "set-valued", "degree": 2,
        "h_F": "0.1*(1 + 0.3*sin(2*tau))"},
}  # fmt: skip


@pytest.mark.mpi
@pytest.mark.parametrize("feature", list(FEATURES))
def test_events_adaptivity_and_formula_loads_equal_the_python_fe_loop(comm, feature):
    kw = FEATURES[feature]
    py, a, fa = _run_events(comm, engine="python", **kw)
    cc, b, fb = _run_events(comm, **kw)
    assert type(py) is FrogSlider1D and type(cc) is CompiledFrogSlider1D
    assert [getattr(cc.counters, k) for k in COUNTERS] == [
        getattr(py.counters, k) for k in COUNTERS
    ]
    assert fa == fb  # every row's event and stick flag
    if kw.get("friction") == "set-valued":  # the scene has stick/slip events
        assert py.counters.events >= 1 and any(s for _, s in fa)
    if kw.get("adaptive"):
        assert py.counters.rejected > 0
    # located events move the step times by round-off: τ is compared as state
    d = np.max(np.abs(a - b) / np.maximum(np.abs(a).max(axis=0), 1.0), axis=0)
    state = [KEYS.index(k) for k in ("tau", "z", "zdot", "p", "theta_wall", "energy_residual")]
    assert np.max(d[state]) <= RTOL
    assert _friction_within(a, b, py)
    th_py = py.now.theta.array_r
    assert np.max(np.abs(_theta_petsc_order(cc) - th_py)) <= RTOL * max(1.0, np.abs(th_py).max())
    if comm.size > 1:  # the redundant loop: every rank the same run, bit for bit
        assert comm.allgather(b.tobytes()) == [b.tobytes()] * comm.size


@pytest.mark.parametrize("degree", [1, 2])
def test_the_banded_operators_are_the_ones_dolfinx_assembled(comm, degree):
    cc = make_coupler(comm, _scene(degree=degree, mass="consistent", pressure="reaction"))
    th, heat = cc.th, cc.fe.heat
    assert th.kb == degree  # sorted along x: tri- (P1) and pentadiagonal (P2)
    assert np.all(np.diff(th.x) > 0)
    n, w = th.n, 2 * th.kb + 1
    for band, A in ((th.Kb, heat.Kt), (th.Mb, heat.M)):
        r0, r1 = A.getOwnershipRange()
        indptr, cols, vals = A.getValuesCSR()
        rows = np.repeat(np.arange(r0, r1), np.diff(indptr))
        i, j = th._ex.pos[rows], th._ex.pos[cols]
        assert np.array_equal(band.reshape(n, w)[i, j - i + th.kb], vals)  # entry for entry
    # p = s·θ: the wall reaction of the elasticity solve, and eq. (9)
    theta = np.cos(1.3 * th.x) + 0.2 * th.x
    p_react = cc.fe.elasticity(th.petsc_theta(theta))
    assert th.pressure(theta) == pytest.approx(p_react, rel=1e-13)
    assert th.pressure(theta) == pytest.approx(0.5 * th.integral(theta), rel=1e-13)


@pytest.mark.mpi
@pytest.mark.parametrize("scheme", ["be", "sdirk2", "bdf2"])
@pytest.mark.parametrize(("degree", "mass"), [(1, "lumped"), (2, "consistent")])
def test_on_several_ranks_every_rank_runs_the_serial_loop(comm, degree, mass, scheme):
    kw = {"degree": degree, "mass": mass, "scheme": scheme, "pressure": "reaction"}
    dist, b = _run(comm, **kw)
    serial, c = _run(MPI.COMM_SELF, **kw)
    assert type(dist) is CompiledFrogSlider1D
    # the redundant small system: every rank the serial run, bit for bit
    assert np.array_equal(b, c) and np.array_equal(dist.now.theta, serial.now.theta)
    assert comm.allgather(b.tobytes()) == [b.tobytes()] * comm.size
    # and the distributed PETSc loop to round-off
    py, a = _run(comm, engine="python", **kw)
    assert _agree(a, b)
    th_py = py.now.theta.array_r
    assert np.max(np.abs(_theta_petsc_order(dist) - th_py)) <= RTOL * max(1.0, np.abs(th_py).max())


@pytest.mark.mpi
@pytest.mark.parametrize("degree", [1, 2])
def test_fields_at_output_times_are_the_python_engines(comm, degree):
    kw = {"degree": degree, "outputs": ["series", "fields"], "tau_end": 2.0}
    models = [make_coupler(comm, _scene(engine=e, **kw)) for e in ("python", "auto")]
    assert [type(m) for m in models] == [FrogSlider1D, CompiledFrogSlider1D]
    fields = [[], []]
    for k, m in enumerate(models):
        for info in m.evolve():
            if info.milestone:
                f = m.update_fields()  # what FieldWriter writes
                fields[k].append((info.tau, f["theta"].x.array.copy(), f["u"].x.array.copy()))
    assert len(fields[0]) == len(fields[1]) == 8
    for (t0, th0, u0), (t1, th1, u1) in zip(*fields, strict=True):
        assert t0 == t1
        assert np.max(np.abs(th1 - th0)) <= RTOL * max(1.0, np.abs(th0).max())
        assert np.max(np.abs(u1 - u0)) <= RTOL * max(1.0, np.abs(u0).max())


@pytest.mark.parametrize(("Bi_gap", "output_dtau"), [(None, 0.25), (0.5, 0.25), (0.5, 0.01)])
def test_a_contact_loss_stays_equal_also_as_the_first_step_of_a_call(comm, Bi_gap, output_dtau):
    # the plate cools off the walls; θ0 is not even in x, so with Bi_gap != Bi the open
    # phase needs the gap operator K + Bi_gap B (in C since the kernel locates contact
    # events itself); with a milestone every step the loss is the first step of its
    # kernel call
    kw = {"theta0": "0.5 + 0.2*x", "h_T": -0.5, "tau_end": 3.0, "Bi_gap": Bi_gap,
          "output_dtau": output_dtau}  # fmt: skip
    py, a = _run(comm, engine="python", **kw)
    cc, b = _run(comm, **kw)
    assert type(cc) is CompiledFrogSlider1D
    assert cc.counters.contact_loss == py.counters.contact_loss == 1
    assert _agree(a, b)


def test_checkpoints_restart_either_engine_from_the_other(comm, tmp_path):
    from fe_frog.engine.checkpoint import load_checkpoint, save_checkpoint

    kw = {"degree": 2, "scheme": "bdf2", "tau_end": 2.0}
    _, a = _run(comm, engine="python", **kw)
    for first, then in (("auto", "python"), ("python", "auto")):
        m = make_coupler(comm, _scene(engine=first, **{**kw, "tau_end": 1.0}))
        for _ in m.evolve():
            pass
        path = tmp_path / f"{first}.npz"
        save_checkpoint(m, path, series_rows=0)
        m2 = make_coupler(comm, _scene(engine=then, **kw))
        load_checkpoint(m2, path)
        rest = np.array([[getattr(i, k) for k in KEYS] for i in m2.evolve()])
        assert _agree(a[-len(rest) :], rest)


def test_auto_takes_the_compiled_fe_loop_where_it_applies_and_says_why_not(comm):
    assert type(make_coupler(comm, _scene())) is CompiledFrogSlider1D
    assert "compiled" in make_coupler(comm, _scene()).describe()["engine"]
    assert type(make_coupler(comm, _scene(engine="python"))) is FrogSlider1D
    for change in FEATURES.values():
        assert type(make_coupler(comm, _scene(**change))) is CompiledFrogSlider1D
    for change, why in (
        ({"coupling": "staggered"}, "coupling = 'staggered' (implicit only)"),
        ({"h_T": "1 < tau < 2"}, "h_T"),
    ):
        m = make_coupler(comm, _scene(**change))
        assert type(m) is FrogSlider1D
        d = m.describe()
        assert d["engine"] == "python" and any(w.startswith(why) for w in d["engine_why"])
        with pytest.raises(ParameterError, match="engine = 'compiled' cannot run"):
            _scene(engine="compiled", **change)


def test_a_large_parallel_system_stays_distributed():
    from fe_frog.models.fe.banded import too_large_to_replicate

    class Two:
        size = 2

    big = _scene(cells=30_000).values
    assert too_large_to_replicate(MPI.COMM_SELF, big) is None  # serially: always banded
    assert too_large_to_replicate(Two(), big).startswith("30001 dofs on 2 ranks")
    assert too_large_to_replicate(Two(), _scene().values) is None
    assert too_large_to_replicate(Two(), _scene(cells=30_000, engine="compiled").values) is None
