"""The compiled engine of the reduced models against the Python coupler it re-implements.

The reference is always the Python engine run in the same test on the same scene: the
compiled loop is the same algorithm, so every accepted step must agree to round-off
(the only difference is the summation order of the dot products over the modes; with
one mode, the lumped model, the results are bit for bit). The diagnoses (runaway,
step-too-large, the backward-Euler redo of an overshooting step) must be the same too.
"""

from __future__ import annotations

import json
import subprocess
import sys

from mpi4py import MPI

import numpy as np
import pytest

from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.engine.coupler import RunStopped, State
from fe_frog.models import make_coupler
from fe_frog.models.compiled import CompiledCoupler, available

SELF = MPI.COMM_SELF
BASE = {"model": "modal", "modes": 8, "scheme": "sdirk2", "dt": 0.125, "tau_end": 40.0,
        "outputs": ["series"], "plots": False, "checkpoint": False}  # fmt: skip
COLUMNS = ("tau", "z", "zdot", "p", "theta_wall", "F", "friction_force", "energy_residual")


def _run(engine: str, **kw):
    """(rows of every accepted step, status, the coupler) of one engine."""
    model = make_coupler(SELF, Scene.from_dict({**BASE, **kw, "engine": engine}))
    rows, status = [], "completed"
    model.stop_message = None
    try:
        for info in model.evolve():
            rows.append([getattr(info, k) for k in COLUMNS] + [info.milestone])
    except RunStopped as exc:
        status, model.stop_message = exc.status, str(exc)
    return np.array(rows, dtype=float), status, model


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference, relative to each column's size; the energy residual (already
    scaled, round-off sized) absolutely."""
    e = COLUMNS.index("energy_residual")
    scale = np.maximum(np.abs(a).max(axis=0), 1e-300)
    scale[e] = 1.0
    return float((np.abs(a - b).max(axis=0) / scale).max())


@pytest.mark.parametrize(
    "kw, tol",
    [
        ({}, 1e-11),  # the default stick-slip scene, 8 modes
        ({"model": "lumped"}, 0.0),  # one mode: the same operations in the same order
        ({"scheme": "be"}, 1e-11),
        ({"modes": 16, "dt": 0.0625, "eps1": 1200.0, "Bi": 4.0, "m0": 0.15}, 1e-10),
        ({"law": "coulomb", "fc": 0.1, "eps1": 500.0, "tau_end": 10.0}, 1e-11),
        # 10 000 steps in one output interval: the loop hands them back in three batches
        ({"dt": 1e-3, "tau_end": 10.0, "output_dtau": 10.0}, 1e-11),
        # BDF2 (variable step, backward-Euler start): its history (θ, scalars, dt_prev) is
        # carried across milestones and kernel calls. Measured max relative difference:
        # 0.0 (bit for bit) for the lumped model and for modal M = 8; 2.2e-13 for M = 32
        # and for M = 16 (the stiff scene), the summation order of the mode sums.
        ({"scheme": "bdf2"}, 1e-11),
        ({"scheme": "bdf2", "model": "lumped"}, 0.0),
        ({"scheme": "bdf2", "dt": 0.05, "modes": 32}, 1e-11),
        # dt does not divide output_dtau: a short step before every milestone, w != 1
        ({"scheme": "bdf2", "dt": 0.3, "output_dtau": 1.0}, 1e-11),
        ({"scheme": "bdf2", "model": "lumped", "dt": 0.3, "output_dtau": 1.0}, 0.0),
        (
            {"scheme": "bdf2", "modes": 16, "dt": 0.0625, "eps1": 1200.0, "Bi": 4.0, "m0": 0.15},
            1e-10,
        ),
        ({"scheme": "bdf2", "law": "coulomb", "fc": 0.1, "eps1": 500.0, "tau_end": 10.0}, 1e-11),
        # more than _ROWS = 4096 steps between milestones: dt_prev across the kernel calls
        ({"scheme": "bdf2", "dt": 1e-3, "tau_end": 10.0, "output_dtau": 10.0}, 1e-11),
        # the exponential schemes (etd2 restarts with etd1, as BDF2 with BE); measured 0.0
        # (the same libm exp/expm1 as NumPy's on this machine)
        ({"scheme": "etd1"}, 1e-11),
        ({"scheme": "etd2", "dt": 0.3, "output_dtau": 1.0}, 1e-11),
        ({"scheme": "etd1", "model": "lumped"}, 0.0),
        ({"scheme": "etd2", "model": "lumped"}, 0.0),
    ],
)
def test_compiled_engine_reproduces_the_python_coupler(kw, tol):
    a, sa, ma = _run("python", **kw)
    b, sb, mb = _run("compiled", **kw)
    assert sa == sb == "completed"
    assert a.shape == b.shape and a.shape[0] == ma.counters.steps == mb.counters.steps
    assert np.array_equal(a[:, 0], b[:, 0])  # the same step times, milestones hit exactly
    assert np.array_equal(a[:, -1], b[:, -1])
    assert _rel(a, b) <= tol
    # the state left behind is the Python coupler's (what checkpoints write)
    assert ma.tau == mb.tau
    assert ma.dt_prev == mb.dt_prev  # BDF2's history step (None for one-step schemes)
    assert np.allclose(ma.now.theta, mb.now.theta, rtol=1e-11, atol=1e-14)
    assert np.allclose(ma.prev.theta, mb.prev.theta, rtol=1e-11, atol=1e-14)
    assert abs(ma.now.W - mb.now.W) <= 1e-11 * abs(ma.now.W)


@pytest.mark.parametrize("scheme", ["sdirk2", "bdf2"])
def test_the_backward_euler_redo_of_an_overshooting_step_is_the_same(scheme):
    # dt far longer than the thermal time: the second-order step overshoots the data
    # bounds on the Robin jump and is redone with backward Euler (counted), in both
    # engines; BDF2 keeps dt_prev after a redo. Measured: bit for bit (0.0) for both.
    kw = {"dt": 1.0, "tau_end": 20.0, "output_dtau": 1.0, "h_T": 1.0, "h_F": 0.0,
          "scheme": scheme}  # fmt: skip
    a, _, ma = _run("python", **kw)
    b, _, mb = _run("compiled", **kw)
    assert ma.counters.extra["monotone_fallbacks"] > 0
    assert mb.counters.extra == ma.counters.extra
    assert ma.dt_prev == mb.dt_prev
    assert _rel(a, b) <= 1e-12


@pytest.mark.parametrize(
    "kw, status",
    [
        ({"runaway_p": 2.0}, "runaway"),  # p passes 2 in the first slip
        ({"dt": 4.0, "output_dtau": 4.0}, "step-too-large"),  # longer than the heating time
    ],
)
def test_the_compiled_engine_stops_with_the_same_diagnosis(kw, status):
    a, sa, ma = _run("python", **kw)
    b, sb, mb = _run("compiled", **kw)
    assert sa == sb == status
    assert mb.stop_message == ma.stop_message  # the same words, the same numbers
    assert a.shape == b.shape
    assert ma.tau == mb.tau
    if a.size:
        assert _rel(a, b) <= 1e-11


@pytest.mark.parametrize("scheme", ["sdirk2", "bdf2"])
def test_a_consumer_that_stops_early_leaves_the_state_of_the_last_step_it_took(scheme):
    sc = {**BASE, "tau_end": 10.0, "output_dtau": 5.0, "scheme": scheme}
    states = []
    for engine in ("python", "compiled"):
        model = make_coupler(SELF, Scene.from_dict({**sc, "engine": engine}))
        for k, info in enumerate(model.evolve()):  # noqa: B007 - used below
            if k == 13:  # inside the first output interval (40 steps)
                break
        assert model.tau == info.tau and model.now.zd == pytest.approx(info.zdot, rel=0, abs=0)
        assert model.dt_prev == (info.dt if scheme == "bdf2" else None)
        states.append(model.state())
        # and it continues from there as if never stopped
        rest = [i.p for i in model.evolve()]
        states.append(rest)
    (s_py, rest_py), (s_c, rest_c) = states[:2], states[2:]
    assert s_py.tau == s_c.tau and s_py.counters.steps == s_c.counters.steps == 14
    assert np.allclose(s_py.now.theta, s_c.now.theta, rtol=1e-12, atol=1e-15)
    assert np.allclose(s_py.prev.theta, s_c.prev.theta, rtol=1e-12, atol=1e-15)
    assert np.allclose(rest_py, rest_c, rtol=1e-11, atol=0)


@pytest.mark.parametrize("scheme", ["sdirk2", "bdf2"])
def test_restarting_from_a_state_continues_the_same_run(scheme):
    sc = {**BASE, "scheme": scheme, "engine": "compiled"}
    one = make_coupler(SELF, Scene.from_dict(sc))
    whole = [i.p for i in one.evolve()]
    two = make_coupler(SELF, Scene.from_dict(sc))
    first = [i.p for i in two.evolve(tau_end=20.0)]
    st = two.state()
    # through what a checkpoint writes: the JSON scalars (dt_prev: BDF2's history) and θ
    st = State.from_scalars(json.loads(json.dumps(st.scalars())), st.now.theta, st.prev.theta)
    assert st.dt_prev == (BASE["dt"] if scheme == "bdf2" else None)
    three = make_coupler(SELF, Scene.from_dict(sc))
    three.set_state(st)
    second = [i.p for i in three.evolve()]
    assert first + second == whole  # bit for bit
    # and the Python engine's run, restarted the same way, is that run too
    py = make_coupler(SELF, Scene.from_dict({**sc, "engine": "python"}))
    py.set_state(st)
    assert np.allclose([i.p for i in py.evolve()], second, rtol=1e-11, atol=0)


@pytest.mark.parametrize(
    "key, value",
    [
        # (set-valued friction, adaptivity, the velocity drive and formula loads run
        # compiled: tests/test_compiled_events.py)
        ("coupling", "staggered"),
        ("h_F", "0 < tau < 1"),  # a chained comparison: Python short-circuits it
        ("h_T", "-(tau > 1)"),  # a sign on a comparison: Python's int 0, not -0.0
        ("model", "plate2d"),  # (model = "fe" runs compiled: tests/test_compiled_fe.py)
    ],
)
def test_a_scene_the_compiled_engine_cannot_run_is_rejected_naming_the_key(key, value):
    with pytest.raises(ParameterError, match=f"engine = 'compiled' cannot run.*{key}"):
        Scene.from_dict({**BASE, "engine": "compiled", key: value})


@pytest.mark.serial  # spawns its own process
def test_the_compiled_engine_is_used_by_fe_frog_run(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "fe_frog.cli", "run", "--out", str(out), "--no-progress",
           "--set", 'model="modal"', "--set", 'engine="compiled"', "--set", 'scheme="sdirk2"',
           "--set", "dt=0.125", "--set", "tau_end=10", "--set", "plots=false"]  # fmt: skip
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=300)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["model"]["engine"].startswith("compiled")
    assert summary["status"] == "completed"
    assert "dolfinx" not in json.dumps(summary["provenance"]).lower() or (
        summary["provenance"]["dolfinx"] is None
    )
    series = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    assert series["tau"][-1] == 10.0 and series.size == 81  # τ = 0 and 80 steps


def test_the_compiled_coupler_is_what_make_coupler_builds():
    model = make_coupler(SELF, Scene.from_dict({**BASE, "engine": "compiled"}))
    assert isinstance(model, CompiledCoupler)
    assert "compiled" in model.describe()["engine"]


def test_the_loop_builds_on_this_machine_and_auto_takes_it():
    # cffi and the C compiler are what DOLFINx's form JIT needs too
    assert available()
    model = make_coupler(SELF, Scene.from_dict(BASE))  # engine = "auto"
    assert isinstance(model, CompiledCoupler)
    bdf2 = make_coupler(SELF, Scene.from_dict({**BASE, "scheme": "bdf2"}))  # the default
    assert isinstance(bdf2, CompiledCoupler)
    staggered = make_coupler(SELF, Scene.from_dict({**BASE, "coupling": "staggered"}))
    assert not isinstance(staggered, CompiledCoupler)
    assert any("coupling = 'staggered'" in w for w in staggered.describe()["engine_why"])


def test_without_a_compiler_auto_falls_back_and_compiled_says_why(monkeypatch):
    import fe_frog.cloop.build as cloop

    monkeypatch.setattr(cloop, "_LIB", None)
    monkeypatch.setattr(cloop, "_LIB_ERROR", "CompileError: command 'cc' failed")
    model = make_coupler(SELF, Scene.from_dict(BASE))
    assert not isinstance(model, CompiledCoupler)
    assert "could not be built" in model.describe()["engine_why"][0]
    with pytest.raises(ParameterError, match="needs cffi and a C compiler"):
        make_coupler(SELF, Scene.from_dict({**BASE, "engine": "compiled"}))


#: what a row and the end state hold, compared bit for bit
_ROW = ("tau", "z", "zdot", "p", "theta_wall", "F", "friction_force", "applied_force", "dt",
        "energy_residual")  # fmt: skip


def _end_state(m) -> str:
    return repr((m.now.theta.tolist(), m.prev.theta.tolist(), m.tau, m.dt_prev, m.dt_next,
                 m.mode, m.contact_open, vars(m.counters), m._mp_lo, m._mp_hi,
                 [getattr(m.now, k) for k in ("z", "zd", "W", "Q", "p", "g", "F")]))  # fmt: skip


@pytest.mark.parametrize(
    "kw",
    [
        {"model": "modal", "dt": 5e-3, "tau_end": 20.0, "eps1": 800.0},
        {"model": "modal", "adaptive": True, "scheme": "sdirk2", "tau_end": 20.0,
         "eps1": 800.0, "friction": "set-valued"},
        {"model": "modal", "tau_end": 30.0, "output_dtau": 0.37, "dt": 0.01, "scheme": "bdf2"},
        {"model": "lumped", "tau_end": 30.0, "eps1": 800.0, "scheme": "etd2"},
        {"model": "fe", "cells": 8, "degree": 2, "dt": 0.03125, "tau_end": 40.0},
        {"model": "fe", "cells": 8, "tau_end": 6.0, "theta0": "0.5 + 0.2*x", "h_T": -0.5,
         "dt": 0.01, "Bi_gap": 0.5},
    ],
)  # fmt: skip
def test_blocks_run_past_the_milestones_and_are_the_steps_of_evolve(kw):
    """evolve_blocks does not stop at output milestones: one kernel call per row buffer.

    Its rows (milestone flags included) and the end state are evolve's, bit for bit
    (evolve stops at every milestone: a run split there is the same run).
    """
    from fe_frog.cloop.layout import OUT

    scene = Scene.from_dict({"outputs": ["series"], "plots": False, "checkpoint": False, **kw})
    a = make_coupler(MPI.COMM_SELF, scene)
    rows = [[getattr(i, k) for k in _ROW] + [float(i.stick), float(not i.contact),
            float(i.milestone)] for i in a.evolve()]  # fmt: skip
    b = make_coupler(MPI.COMM_SELF, scene)
    cols = [OUT.index(k) for k in (*_ROW, "stick", "open", "milestone")]
    blocks = list(b.evolve_blocks(columns=cols))
    assert np.array_equal(np.array(rows), np.concatenate(blocks))
    assert _end_state(a) == _end_state(b)
    milestones = sum(r[-1] for r in rows)
    python_steps = sum(1 for blk in blocks if blk.shape[0] == 1)  # the Python engine's
    assert milestones >= 10  # evolve's kernel calls: at least one per milestone
    assert len(blocks) - python_steps <= len(rows) // b._rows + 2 + python_steps
