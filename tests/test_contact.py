"""Unilateral contact: the plate may leave the walls, and loss and closure are events.

Exact solutions the models must reproduce:

* a cold plate (θ0 = −1) with the walls at 0 never touches them: p = 0 throughout, no
  friction, and the drive alone accelerates it, ż = ε1 m0 τ (h_F = 1 for τ > 0);
* a cold plate whose walls are at 1 warms through the open gap (Biot number Bi_gap) and
  closes the gap when its mean temperature reaches 0. With the Robin eigenfunctions
  cos(μ_m x), μ_m tan μ_m = Bi_gap (eq. 28, for Bi_gap), the mean temperature is
  1 − 2 Σ_m c_m exp(−μ_m² τ), c_m = 2 sin² μ_m / (μ_m² N_m), N_m = 1 + sin 2μ_m/(2μ_m);
  the closure instant is its root, computed here with SciPy from that series alone;
* the lumped model has closed forms on both sides of each event (θ̄' = Bi_x (h − θ̄),
  Bi_x = Bi in contact and Bi_gap off the walls), which time the events and the state
  after them exactly: the scheme's order through a real kink (Bi_gap ≠ Bi).
"""

from __future__ import annotations

import math

from mpi4py import MPI

import numpy as np
import pytest
from scipy.optimize import brentq

from fe_frog.cli import main
from fe_frog.config.scene import Scene
from fe_frog.engine.coupler import RunStopped
from fe_frog.models import make_coupler
from fe_frog.output.series import load_run
from fe_frog.run import run_scene

SELF = MPI.COMM_SELF
CONTACT_EVENTS = ("contact-loss", "contact-closure")


#: the discretization in time every measured number below was taken with
TIME = {"dt": 2e-3, "scheme": "bdf2"}


def _coupler(comm=SELF, **kw):
    return make_coupler(comm, Scene.from_dict({"outputs": ["series"], **TIME, **kw}))


def _run(comm=SELF, **kw):
    """(the coupler, every StepInfo) of one run."""
    model = _coupler(comm, **kw)
    return model, list(model.evolve())


def _events(infos) -> list[tuple[float, str]]:
    return [(i.tau, i.event) for i in infos if i.event in CONTACT_EVENTS]


def _robin_roots(Bi: float, M: int) -> np.ndarray:
    """The first M roots of μ sin μ = Bi cos μ, one per interval (kπ, kπ + π/2)."""
    f = lambda m: m * math.sin(m) - Bi * math.cos(m)  # noqa: E731
    return np.array([brentq(f, k * math.pi + 1e-14, (k + 0.5) * math.pi - 1e-14, xtol=1e-15)
                     for k in range(M)])  # fmt: skip


def _closure_instant(Bi_gap: float, M: int = 200) -> float:
    """When the mean temperature of θ0 = −1 under walls at 1 crosses 0 (eq. 28 series)."""
    mu = _robin_roots(Bi_gap, M)
    c = 2.0 * np.sin(mu) ** 2 / (mu**2 * (1.0 + np.sin(2.0 * mu) / (2.0 * mu)))
    return brentq(lambda t: 1.0 - 2.0 * float(np.sum(c * np.exp(-(mu**2) * t))), 1e-6, 50.0,
                  xtol=1e-15)  # fmt: skip


# --------------------------------------------------------------- exact solutions
@pytest.mark.parametrize("model", ["lumped", "modal", "fe"])
def test_a_cold_plate_never_touches_the_walls(model):
    m, infos = _run(model=model, theta0=-1.0, h_T="0", tau_end=1.0)
    eps1, m0 = m.eps1, m.m0
    assert m.contact_open and not _events(infos)
    assert all(i.p == 0.0 and i.friction_force == 0.0 and not i.contact for i in infos)
    tau = np.array([i.tau for i in infos])
    zd = np.array([i.zdot for i in infos])
    # the scheme (BDF2) integrates the free flight's velocity exactly: measured 3.5e-14
    assert np.max(np.abs(zd - eps1 * m0 * tau)) <= 3e-13 * eps1 * m0
    # the gap: the plate's mean temperature below 0, and closing as it warms towards 0
    gaps = np.array([i.gap for i in infos[1:]])
    assert np.all(gaps > 0.0) and np.all(np.diff(gaps) < 0.0)


def test_an_insulated_gap_keeps_the_heat():
    m, infos = _run(model="fe", theta0=-1.0, h_T="step", Bi_gap=0.0, tau_end=1.0, cells=16)
    assert m.contact_open and not _events(infos)
    # ∫θ stays −2 (no exchange, no friction): measured 5.8e-14 after 500 steps (the
    # round-off of 1000 LU solves with the insulated operator)
    assert abs(m.th.integral(m.now.theta) + 2.0) <= 5e-13
    assert m.now.Q == 0.0 and m.now.W == 0.0


@pytest.mark.parametrize("Bi_gap", [0.5, 2.0])
@pytest.mark.parametrize(("model", "kw"), [("fe", {"cells": 64, "degree": 2}),
                                           ("modal", {"modes": 32})])  # fmt: skip
def test_the_gap_closes_when_the_mean_temperature_crosses_zero(model, kw, Bi_gap):
    exact = _closure_instant(Bi_gap)
    m, infos = _run(model=model, theta0=-1.0, h_T="step", Bi=5.0, Bi_gap=Bi_gap,
                    tau_end=1.0 if Bi_gap == 2.0 else 2.0, **kw)  # fmt: skip
    ev = _events(infos)
    assert [e for _, e in ev] == ["contact-closure"]
    # measured: fe P2 8.9e-7 (Bi_gap 0.5), 2.4e-6 (2.0), the time error of dt = 2e-3;
    # modal (32 modes of the Bi = 5 basis, rank-one gap coupling) 6.7e-6, 9.4e-7
    assert abs(ev[0][0] - exact) <= 8e-6
    row = next(i for i in infos if i.event == "contact-closure")
    assert row.p == 0.0 and row.contact
    # in contact afterwards: heated by the walls at 1, the pressure builds up
    assert infos[-1].p > 0.0 and m.counters.contact_closure == 1


# ------------------------------------------------------- order through the kink
def _lumped_event_errors(kind: str, scheme: str, dt: float) -> tuple[float, float]:
    """(error of the event instant, error of θ̄ at the end) against the closed forms."""
    Bi, Bg = 5.0, 0.5
    if kind == "loss":  # hot plate, walls at −1, no drive: opens at ln 2/Bi
        kw = {"theta0": 1.0, "h_T": -1.0, "tau_end": 1.0}
        t_ev = math.log(2.0) / Bi
        end = -1.0 + math.exp(-Bg * (1.0 - t_ev))
    else:  # cold plate, walls at 1: closes at ln 2/Bi_gap
        kw = {"theta0": -1.0, "h_T": 1.0, "tau_end": 2.0}
        t_ev = math.log(2.0) / Bg
        end = 1.0 - math.exp(-Bi * (2.0 - t_ev))
    _, infos = _run(model="lumped", Bi=Bi, Bi_gap=Bg, h_F=0.0, dt=dt, scheme=scheme, **kw)
    (ev,) = _events(infos)
    assert ev[1] == f"contact-{kind}"
    return abs(ev[0] - t_ev), abs(infos[-1].theta_wall - end)


@pytest.mark.parametrize("kind", ["loss", "closure"])
@pytest.mark.parametrize(("scheme", "order"), [("sdirk2", 2), ("bdf2", 2), ("be", 1)])
def test_loss_and_closure_are_located_at_the_schemes_order(kind, scheme, order):
    dts = [0.05, 0.025, 0.0125]
    errs = np.array([_lumped_event_errors(kind, scheme, dt) for dt in dts])
    rates = np.log2(errs[:-1] / errs[1:])
    # measured (event instants and the state after them): sdirk2 1.92-2.01, bdf2
    # 2.00-2.39 (restarted by one BE step at each event), be 0.95-1.05
    assert np.all(rates > order - 0.1) and np.all(rates < order + 0.5), rates


# --------------------------------------------------------- balance, MPI, engines
LOSS_AND_CLOSURE = {"h_T": "2*cos(2*tau)", "tau_end": 6.0, "Bi_gap": 1.0}


@pytest.mark.parametrize(("model", "kw", "tol"), [("fe", {"cells": 32}, 3.5e-13),
                                                  ("lumped", {}, 1.2e-13),
                                                  ("modal", {}, 1.1e-13)])  # fmt: skip
def test_the_energy_balance_holds_through_loss_and_closure(model, kw, tol):
    m, infos = _run(model=model, **LOSS_AND_CLOSURE, **kw)
    ev = _events(infos)
    assert {e for _, e in ev} == set(CONTACT_EVENTS)
    assert m.counters.contact_loss >= 1 and m.counters.contact_closure >= 1
    for info in infos:
        if info.event in CONTACT_EVENTS:
            assert info.p == 0.0
        if not info.contact:
            assert info.p == 0.0 and info.friction_force == 0.0 and info.gap >= 0.0
    # measured: fe 3.7e-14, lumped 1.2e-14, modal 1.1e-14 (round-off of the increments)
    assert max(abs(i.energy_residual) for i in infos) <= tol


@pytest.mark.mpi
def test_mpi_gives_the_serial_result(comm):
    _, par = _run(comm, model="fe", cells=32, **LOSS_AND_CLOSURE)
    _, ser = _run(SELF, model="fe", cells=32, **LOSS_AND_CLOSURE)
    assert [e for _, e in _events(par)] == [e for _, e in _events(ser)]
    a = np.array([[i.tau, i.z, i.zdot, i.p, i.theta_wall, i.gap] for i in par])
    b = np.array([[i.tau, i.z, i.zdot, i.p, i.theta_wall, i.gap] for i in ser])
    assert a.shape == b.shape
    # measured on 2 ranks: 1.8e-14 relative (the parallel LU's round-off)
    assert np.max(np.abs(a - b) / np.maximum(np.abs(b).max(axis=0), 1e-300)) <= 1.5e-13


@pytest.mark.parametrize("start", [{"theta0": 1.0, "h_T": -1.0},  # in contact, then opens
                                   {"theta0": -1.0, "Bi_gap": 2.0}])  # open, then closes
def test_the_compiled_loop_hands_the_open_phases_to_the_python_engine(start):
    mp_, rp = _run(model="modal", engine="python", tau_end=3.0, **start)
    mc, rc = _run(model="modal", engine="auto", tau_end=3.0, **start)
    assert type(mc).__name__ == "CompiledCoupler"
    assert _events(rc) == _events(rp) and len(_events(rp)) == 1
    a = np.array([[i.tau, i.z, i.zdot, i.p, i.theta_wall, float(i.contact)] for i in rp])
    b = np.array([[i.tau, i.z, i.zdot, i.p, i.theta_wall, float(i.contact)] for i in rc])
    assert a.shape == b.shape
    # measured: 3.4e-16, 1.5e-15 (the same algorithm; the dot products' order differs)
    assert np.max(np.abs(a - b) / np.maximum(np.abs(a).max(axis=0), 1e-300)) <= 1.5e-14
    assert mc.counters.steps == mp_.counters.steps


def test_a_state_taken_off_the_walls_continues_the_same_run():
    kw = {"model": "lumped", **LOSS_AND_CLOSURE}
    _, ref = _run(**kw)
    t_loss = _events(ref)[0][0]
    a = _coupler(**kw)
    for info in a.evolve():
        if info.tau > t_loss + 0.2:
            break
    assert a.contact_open
    b = _coupler(**kw)
    b.set_state(a.state())
    rest = list(b.evolve())
    assert rest[-1].tau == ref[-1].tau
    assert _events(rest) == [e for e in _events(ref) if e[0] > t_loss + 0.2]
    assert rest[-1].zdot == ref[-1].zdot and rest[-1].theta_wall == ref[-1].theta_wall


def test_bilateral_contact_keeps_the_papers_walls_that_pull():
    _, infos = _run(model="modal", contact="bilateral", theta0=-1.0, h_T="0", tau_end=0.25,
                    engine="python")  # fmt: skip
    assert not _events(infos) and min(i.p for i in infos) < -0.5
    assert all(i.contact for i in infos)


# ------------------------------------------------------------------ the run, input
@pytest.mark.serial
def test_the_issue_reproducer_writes_p_zero_and_names_the_regime(tmp_path):
    # fe-frog run --set theta0=-1 --set h_T='"0"' --set model='"modal"' --set tau_end=1
    out = tmp_path / "cold"
    code = main(["run", "--set", "theta0=-1", "--set", 'h_T="0"', "--set", 'model="modal"',
                 "--set", "tau_end=1", "--out", str(out), "--no-progress"])  # fmt: skip
    assert code == 0
    run = load_run(out)
    assert np.all(run.series["p"] == 0.0) and np.all(run.series["contact"] == 0.0)
    assert run.summary["status"] == "completed"
    assert run.regime == "off the walls"
    assert run.summary["stepping"]["contact_loss"] == 0
    assert (out / "timeseries.png").is_file()


@pytest.mark.serial
def test_open_fields_are_the_free_thermal_expansion(tmp_path):
    scene = Scene.from_dict({"model": "fe", "theta0": -1.0, "h_T": "0", "tau_end": 0.5,
                             "cells": 16, "plots": False, "checkpoint": False,
                             "error_estimate": False, **TIME})  # fmt: skip
    summary = run_scene(SELF, scene, tmp_path / "fe", progress=False)
    assert summary["status"] == "completed"
    run = load_run(tmp_path / "fe")
    _, _, s = run.fields("sigma_xx")
    _, xu, u = run.fields("u")
    # σ_xx = u_x − θ of the free plate: measured 2.8e-16 on P1
    assert np.max(np.abs(s)) <= 2.8e-15
    # centred: u(−1) = −u(1) = the gap (the plate has shrunk), as the series says
    left, right = u[:, np.argmin(xu)], u[:, np.argmax(xu)]
    assert np.array_equal(left, -right)  # measured: exactly
    gap = run.series["gap"][np.isin(run.series["tau"], [0.5])]
    assert gap[-1] > 0.0 and abs(-right[-1] - gap[-1]) <= 1e-15 * gap[-1]  # measured: 0


BAD = [
    (["--set", 'contact="sideways"'], "contact"),
    (["--set", "Bi_gap=-1"], "Bi_gap = -1 is outside its allowed range [0, inf)"),
    (["--set", "Bi_gap=nan"], "Bi_gap"),
    (["--set", 'model="plate2d"', "--set", "Bi_gap=-1"], "Bi_gap = -1 is outside"),
    (["--set", 'model="plate3d"', "--set", "Bi_gap=1"], "Bi_gap"),
]


@pytest.mark.mpi
@pytest.mark.parametrize(("args", "expect"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_contact_input_exits_2_and_writes_nothing(capsys, comm, shared_tmp, args, expect):
    out = shared_tmp / "never"
    code = main(["run", *args, "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2
    comm.barrier()
    assert not out.exists()
    if comm.rank == 0:
        assert err.startswith("fe-frog: error:") and expect in err, err


def test_stationary_states_say_they_press_on_the_walls():
    from fe_frog.analysis import stability
    sc = Scene.default()
    g = sc.groups
    states = stability.stationary_solutions(sc.friction, m0=g["m0"], Bi=g["Bi"],
                                            gamma=g["gamma"])  # fmt: skip
    assert states and all(s.in_contact == (s.p_st > 0.0) for s in states)
    assert all(s.to_dict()["in_contact"] for s in states)


def test_a_stopped_run_is_not_a_contact_event():
    # the diagnosis of a step far longer than the heating time is unchanged by the contact
    with pytest.raises(RunStopped) as exc:
        list(_coupler(model="modal", engine="python", dt=4.0, output_dtau=4.0).evolve())
    assert exc.value.status == "step-too-large"


@pytest.mark.mpi
@pytest.mark.parametrize("ends", ["constrained", "free"])
def test_a_plate_off_both_walls_gets_a_gauge_and_comes_back(comm, ends):
    from fe_frog.models.plate2d.model import FrogSlider2D

    kw = {"theta0": -1.0, "cells": 8, "tau_end": 0.4, "outputs": ["series"], "fields": False}
    m = FrogSlider2D(comm, Scene.from_dict({"model": "plate2d", "plate_mesh": "structured",
                                            "mesh_nz": 8, "aspect": 2.0, "ends": ends,
                                            **TIME, **kw}))  # fmt: skip
    rows = np.array([(i.tau, i.p) for i in m.evolve()])
    touch = rows[np.argmax(rows[:, 1] > 0.0), 0]
    assert np.all(rows[rows[:, 0] < touch, 1] == 0.0) and rows[-1, 1] > 0.0
    if ends == "constrained":  # p̄ = θ̄ on every mesh: it touches where the 1-D model closes
        _, infos = _run(comm, model="fe", **kw)
        ((t_1d, _),) = _events(infos)
        assert t_1d <= touch < t_1d + 2.0 * m.scene["dt"]


def test_the_modal_gap_coupling_converges_to_the_fe_model_in_the_modes():
    # open phase of a cold plate, Bi_gap = 0.5 in the Bi = 5 eigenbasis (rank-one coupling)
    kw = {"theta0": -1.0, "Bi_gap": 0.5, "tau_end": 1.0}
    _, fe = _run(model="fe", cells=64, degree=2, **kw)
    ref = np.array([(i.theta_wall, i.gap) for i in fe])
    err = []
    for modes in (16, 32):
        _, md = _run(model="modal", modes=modes, **kw)
        err.append(np.abs(np.array([(i.theta_wall, i.gap) for i in md]) - ref).max(axis=0))
    rate = np.log2(err[0] / err[1])
    # measured: θ(±1) 1.2e-3 -> 1.7e-4 (rate 2.8), gap 2.6e-5 -> 3.1e-6 (rate 3.05)
    assert np.all(err[1] <= [1.7e-3, 3.1e-5]) and np.all(rate > 2.5), (err, rate)


@pytest.mark.serial
def test_the_series_has_a_row_at_each_located_event_with_p_zero(tmp_path):
    scene = Scene.from_dict({"model": "modal", "h_T": "2*cos(2*tau)", "tau_end": 3.0,
                             "Bi_gap": 1.0, "checkpoint": False, "error_estimate": False,
                             **TIME})  # fmt: skip
    _, infos = _run(model="modal", h_T="2*cos(2*tau)", tau_end=3.0, Bi_gap=1.0)
    located = [t for t, _ in _events(infos)]
    summary = run_scene(SELF, scene, tmp_path / "run", progress=False)
    s = load_run(tmp_path / "run").series
    assert summary["stepping"]["contact_loss"] == 1 and summary["stepping"]["contact_closure"] == 1
    assert summary["stepping"]["events"] >= 2
    for t in located:
        (row,) = np.flatnonzero(s["tau"] == t)
        assert s["p"][row] == 0.0
        assert s["contact"][row] != s["contact"][row - 1]  # the phase changes on that row
    assert "timeseries.png" in summary["files"]["plots"]


def test_chattering_events_stop_the_run_instead_of_hanging():
    """Events in a row with steps below dt_min (a grazing contact, a Zeno point) stop the
    run with a diagnosis; an ordinary step in between resets the count."""
    from mpi4py import MPI

    from fe_frog.config.scene import Scene
    from fe_frog.engine.coupler import CHATTER_EVENTS, RunStopped
    from fe_frog.models import make_coupler

    model = make_coupler(MPI.COMM_SELF, Scene.default([("model", "lumped")]))
    tiny = 1e-3 * model.controller.dt_min
    for _ in range(CHATTER_EVENTS - 1):
        model._check_chatter(tiny, "contact-loss")
    model._check_chatter(1e-3, None)  # time moved on: not a chatter
    for _ in range(CHATTER_EVENTS - 1):
        model._check_chatter(tiny, "contact-closure")
    with pytest.raises(RunStopped, match="chatter") as exc:
        model._check_chatter(tiny, "contact-loss")
    assert exc.value.status == "dt-underflow"
