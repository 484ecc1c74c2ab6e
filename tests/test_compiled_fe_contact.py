"""Contact loss and closure on the compiled FE loop equal the PETSc (Python) FE loop.

The banded FE kernel (``loop_banded.c`` on ``loop.c``'s ``run_loop``) locates the contact
loss and closure itself and runs the open phase (p = 0, no friction, the exchange
Bi_gap on the walls through its own operator K + Bi_gap B, the gap) in C, as the
diagonal models' loop does; no step goes to the Python engine
(:attr:`~fe_frog.models.compiled.CompiledCoupler.handed_over`, the summary's
``stepping.handed_over``).

Measured (:data:`SCENES`, 16 cells, dt = 0.01; serially and on 2 ranks against the
distributed PETSc loop): the same steps, rejections, events, contact losses and
closures, stick/slip switches, and every row's event, stick and contact flag; the state
(τ, z, ż, p, θ(±1), the gap, the energy residual), each relative to its largest
magnitude (at least 1), to 1.0e-12 (``wave, be``: the located events' instants differ
inside the event locator's tolerance 1e-12 max(1, τ), and the step after a loss or
closure changes the wall exchange from Bi to Bi_gap, a real kink), θ at the end to
1.2e-11 (the same scene), F and the friction force within :func:`_friction_within`'s
bound. The count of the locator's trials differs by up to 5 (where its Illinois
iterations stop inside the tolerance depends on round-off): not compared. Asserted at
10x the worst (:data:`RTOL`, :data:`RTOL_THETA`).
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest

from fe_frog.config.scene import Scene
from fe_frog.models import make_coupler
from fe_frog.models.fe.banded import CompiledFrogSlider1D
from fe_frog.models.fe.problem import FrogSlider1D

#: 10x the measured worst (module docstring): the state, and θ at the end
RTOL = 1.0e-11
RTOL_THETA = 1.2e-10
KEYS = ("tau", "z", "zdot", "p", "theta_wall", "gap", "energy_residual", "F", "friction_force")
STATE = list(range(7))
COUNTERS = ("steps", "rejected", "events", "stick_to_slip", "slip_to_stick", "contact_loss",
            "contact_closure")  # fmt: skip
BASE = {"outputs": ["series"], "plots": False, "checkpoint": False, "tau_end": 5.0,
        "dt": 0.01, "cells": 16, "output_dtau": 0.25}  # fmt: skip
#: walls that cool and heat the plate in turn: two losses and two closures in τ ≤ 6
WAVE = {"h_T": "1.5*cos(2*tau)", "h_F": 0.5, "tau_end": 6.0, "Bi_gap": 0.5}
#: scene: (its changes, its contact events (losses, closures), open at the start)
SCENES = {
    # issue 16's reproducer: a cold plate with the walls at 0 never touches them
    "issue 16": ({"theta0": -1.0, "h_T": "0", "tau_end": 1.0}, (0, 0)),
    "issue 16, set-valued": ({"theta0": -1.0, "h_T": "0", "tau_end": 1.0,
                              "friction": "set-valued"}, (0, 0)),
    # cooling off the walls; θ0 is not even in x (Bi_gap != Bi needs K + Bi_gap B)
    "cools off": ({"theta0": "0.5 + 0.2*x", "h_T": -0.5, "tau_end": 3.0}, (1, 0)),
    "cools off, Bi_gap 0.5": ({"theta0": "0.5 + 0.2*x", "h_T": -0.5, "tau_end": 3.0,
                               "Bi_gap": 0.5}, (1, 0)),
    # a cold plate warming through the gap closes it (test_contact.py's eq. (28) scene)
    "cold plate closes, P2": ({"theta0": -1.0, "h_T": "step", "Bi": 5.0, "Bi_gap": 0.5,
                               "tau_end": 2.0, "degree": 2, "mass": "consistent"}, (0, 1)),
    "insulated gap": ({"theta0": -1.0, "h_T": "step", "Bi_gap": 0.0, "tau_end": 1.0}, (0, 0)),
    "wave, be": ({**WAVE, "scheme": "be"}, (2, 2)),
    "wave, sdirk2": ({**WAVE, "scheme": "sdirk2"}, (2, 2)),
    "wave, bdf2": ({**WAVE, "scheme": "bdf2"}, (2, 2)),
    "wave, Bi_gap = Bi, eq9, P2 lumped": ({**WAVE, "Bi_gap": None, "pressure": "eq9",
                                           "degree": 2, "mass": "lumped"}, (2, 2)),
    "wave, bdf2, set-valued": ({**WAVE, "scheme": "bdf2", "friction": "set-valued"}, (2, 2)),
    "wave, sdirk2, set-valued, P2": ({**WAVE, "scheme": "sdirk2", "friction": "set-valued",
                                      "degree": 2, "mass": "consistent",
                                      "pressure": "reaction"}, (2, 2)),
    "wave, adaptive": ({**WAVE, "adaptive": True, "scheme": "sdirk2"}, (2, 2)),
    "wave, adaptive, set-valued": ({**WAVE, "adaptive": True, "scheme": "sdirk2",
                                    "friction": "set-valued"}, (2, 2)),
    "wave, velocity drive, Bi_gap 2.5": ({**WAVE, "drive": "velocity",
                                          "zdot_drive": "0.3*sin(tau)", "Bi_gap": 2.5},
                                         (2, 2)),
}  # fmt: skip


def _run(comm, cls=None, **kw):
    """(the coupler, its rows, (event, stick, contact) of each row); cls: the coupler's class."""
    scene = Scene.from_dict({**BASE, **kw})
    model = make_coupler(comm, scene) if cls is None else cls(comm, scene)
    rows, flags = [], []
    for i in model.evolve():
        rows.append([getattr(i, k) for k in KEYS])
        flags.append((i.event, i.stick, i.contact))
    return model, np.array(rows), flags


def _differences(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a − b| per column relative to the column's largest magnitude (at least 1)."""
    assert a.shape == b.shape
    return np.max(np.abs(a - b) / np.maximum(np.abs(a).max(axis=0), 1.0), axis=0)


def _friction_within(a: np.ndarray, b: np.ndarray, model) -> bool:
    """F within 2 |F'(ż)| |Δż| + RTOL max|F| (the law's slope amplifies ż's round-off)."""
    zd, F = KEYS.index("zdot"), KEYS.index("F")
    slope = np.array([model.scene.friction.value_and_slope(w)[1] for w in a[:, zd]])
    bound = 2.0 * np.abs(slope) * np.abs(a[:, zd] - b[:, zd]) + RTOL * np.abs(a[:, F]).max()
    return bool(np.all(np.abs(a[:, F] - b[:, F]) <= bound))


def _theta_within(cc: CompiledFrogSlider1D, py: FrogSlider1D) -> bool:
    th_py = py.now.theta.array_r
    d = np.max(np.abs(cc.now.theta[cc.th._own] - th_py))
    return bool(d <= RTOL_THETA * max(1.0, np.abs(th_py).max()))


@pytest.mark.mpi
@pytest.mark.parametrize("name", list(SCENES))
def test_contact_loss_and_closure_on_the_compiled_fe_loop_equal_the_python_fe_loop(comm, name):
    kw, (losses, closures) = SCENES[name]
    py, a, fa = _run(comm, engine="python", **kw)
    cc, b, fb = _run(comm, **kw)
    assert type(py) is FrogSlider1D and type(cc) is CompiledFrogSlider1D
    assert cc.handed_over == 0  # the open phase ran in C
    counts = [getattr(py.counters, k) for k in COUNTERS]
    assert [getattr(cc.counters, k) for k in COUNTERS] == counts
    assert (py.counters.contact_loss, py.counters.contact_closure) == (losses, closures)
    assert any(not c for _, _, c in fa)  # the scene has an open phase
    assert fa == fb  # every row's event, stick and contact flag
    d = _differences(a, b)
    assert np.max(d[STATE]) <= RTOL
    assert _friction_within(a, b, py)
    assert _theta_within(cc, py)
    assert cc.contact_open == py.contact_open
    assert abs(cc.now.reaction - py.now.reaction) <= RTOL * max(1.0, np.abs(a[:, 3]).max())
    if comm.size > 1:  # the redundant loop: every rank the serial run, bit for bit
        assert comm.allgather(b.tobytes()) == [b.tobytes()] * comm.size
        _, c, fc = _run(MPI.COMM_SELF, **kw)
        assert fc == fb and np.array_equal(b, c)


class _HandOver(CompiledFrogSlider1D):
    """The old compiled FE loop: the contact events and the open phase handed to Python."""

    _kernel_contact = False


@pytest.mark.parametrize("name", ["cools off, Bi_gap 0.5", "wave, bdf2, set-valued"])
def test_no_contact_step_is_handed_to_python_and_the_old_hand_over_gives_the_same(comm, name):
    kw, _ = SCENES[name]
    cc, b, fb = _run(comm, **kw)
    old, a, fa = _run(comm, _HandOver, **kw)
    assert cc.handed_over == 0
    # the counter counts: the old hand-over ran the open phase in Python
    open_rows = sum(1 for _, _, c in fa if not c)
    assert old.handed_over >= open_rows > 0
    assert [getattr(cc.counters, k) for k in COUNTERS] == [
        getattr(old.counters, k) for k in COUNTERS
    ]
    assert fa == fb and np.max(_differences(a, b)[STATE]) <= RTOL


def test_the_summary_says_no_step_was_handed_over(tmp_path):
    from fe_frog.run import run_scene

    kw, _ = SCENES["cools off, Bi_gap 0.5"]
    scene = Scene.from_dict({**BASE, **kw, "model": "fe", "engine": "compiled"})
    summary = run_scene(MPI.COMM_SELF, scene, tmp_path / "run", progress=False)
    st = summary["stepping"]
    assert st["contact_loss"] == 1 and st["handed_over"] == 0
