"""Set-valued friction, eq. (43) at ż = 0: exact stick, located switching events,
and the convergence of the stick-slip limit cycle.

The scene is the paper's case 4 (m0 = 0.14, Bi = 5, ε1 = 800, from rest), on 16 cells
unless stated. Reference numbers are never our own output: the tests assert identities
(ż = 0 and no frictional flux while sticking), dt-independence of located events, and
observed orders of convergence (np.polyfit on log-log), against the schemes' orders.
Every run here is in-process, so the module runs serially and under mpirun -n 2.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest

from fe_frog.analysis.diagnostics import diagnose
from fe_frog.config.scene import Scene
from fe_frog.models.fe.problem import FrogSlider1D

BASE = [("outputs", ["series"]), ("fields", False), ("plots", False), ("checkpoint", False),
        ("cells", 16), ("friction", "set-valued")]  # fmt: skip
#: The tail analysed for the limit cycle: τ ∈ [3, 18] starts in the first stick phase
#: and holds 3 complete cycles (stick-to-slip at τ ≈ 3.8, 8.4, 12.9, 17.5).
TAU_END, TAIL = 18.0, 15.0 / 18.0


def _run(comm, extra, *, per_step=None):
    """Run a scene; returns (rows as dict of arrays, events [(tau, kind)], counters)."""
    pb = FrogSlider1D(comm, Scene.default([*BASE, *extra]))
    keys = ("tau", "zdot", "p", "theta_wall", "stick", "F", "friction_force", "applied_force")
    rows = {k: [] for k in keys}
    events = []
    for info in pb.evolve():
        for k in keys:
            rows[k].append(getattr(info, k))
        if info.event:
            events.append((info.tau, info.event))
        if per_step is not None:
            per_step(pb, info)
    counters = pb.counters
    pb.destroy()
    return {k: np.asarray(v, float) for k, v in rows.items()}, events, counters


def _cycle(rows):
    d = diagnose(rows["tau"], rows["zdot"], rows["p"], rows["theta_wall"],
                 rows["stick"].astype(bool), tail_fraction=TAIL)  # fmt: skip
    assert d["regime"] == "stick-slip" and d["cycle_marker"] == "stick-to-slip events"
    a = d["amplitudes"]
    return np.array([d["period"], d["stick_durations"][-1], a["zdot_max"], a["p_max"],
                     a["p_min"]])  # fmt: skip


# --------------------------------------------------------------------------------------
# stick is exact, and the heat problem sees no frictional flux while sticking
# --------------------------------------------------------------------------------------


def test_stick_is_exact_and_flux_free(comm):
    """While |m0 h_F| ≤ F0 p: ż = 0 exactly, g = 0 exactly, W does not change."""
    seen = {"stick_steps": 0, "slip_steps": 0}
    F0, m0 = 0.12, 0.14

    def check(pb, info):
        if info.stick and info.event is None:  # a whole step in stick
            seen["stick_steps"] += 1
            assert info.zdot == 0.0 and pb.now.g == 0.0
            assert pb.now.dW == 0.0  # no frictional heat entered any stage of the step
            assert abs(m0 * pb.now.hF) <= F0 * info.p  # the stick condition holds
            # the static friction balances the drive exactly (F = m0 h_F / p)
            assert info.friction_force == pytest.approx(info.applied_force, rel=1e-14)
        elif not info.stick:
            seen["slip_steps"] += 1
            assert info.zdot >= 0.0  # forward slip: the stop is located, never overshot
            if info.event is None:
                assert pb.now.dW > 0.0  # sliding heats the plate

    _run(comm, [("tau_end", 9.0), ("scheme", "sdirk2"), ("dt", 2e-3)], per_step=check)
    assert seen["stick_steps"] > 100 and seen["slip_steps"] > 100


def test_switches_happen_at_the_conditions(comm):
    """Stick-to-slip where |m0 h_F| = F0 p; slip-to-stop where ż reaches 0 with F0 p ≥ m0."""
    rows, events, c = _run(comm, [("tau_end", 9.0), ("scheme", "sdirk2"), ("dt", 2e-3)])
    kinds = [k for _, k in events]
    # measured sequence (case 4 from rest): slip from τ = 0 (p = 0), then stop/stick twice
    assert kinds == ["slip-to-stop", "stick-to-slip", "slip-to-stop", "stick-to-slip"]
    assert c.stick_to_slip == 2 and c.slip_to_stick == 2 and c.events == 4
    tau = rows["tau"]
    for t_ev, kind in events:
        i = int(np.flatnonzero(tau == t_ev)[0])
        if kind == "stick-to-slip":
            # the event function |m0 h_F| - F0 p changes sign at the located instant:
            # residual of the root finder (tolerance 1e-12 on the step length) times |dp/dτ|
            assert abs(0.14 - 0.12 * rows["p"][i]) < 1e-10
            assert rows["stick"][i - 1] == 1.0 and rows["stick"][i] == 0.0
        else:
            assert rows["zdot"][i] == 0.0 and rows["zdot"][i - 1] > 0.0
            assert rows["stick"][i] == 1.0 and 0.12 * rows["p"][i] >= 0.14


# --------------------------------------------------------------------------------------
# event location: the switching times do not depend on the grid
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(("scheme", "order"), [("sdirk2", 2.0), ("bdf2", 2.0)])
def test_event_times_are_located_not_snapped(comm, scheme, order):
    """Events from dt, dt/2, dt/4 agree far better than dt, and converge at the scheme's order.

    Snapping a switch to the grid would leave errors up to dt (order 1). Measured
    (16 cells, τ ≤ 9): successive differences 7.6e-6, 2.0e-6 (sdirk2) and 9.9e-5, 2.7e-5
    (bdf2) at dt = 4e-3, 2e-3: 0.2 % and 2.5 % of dt.
    """
    dts = np.array([4e-3, 2e-3, 1e-3])
    times = []
    for dt in dts:
        _, events, _ = _run(comm, [("tau_end", 9.0), ("scheme", scheme), ("dt", dt)])
        assert len(events) == 4
        times.append(np.array([t for t, _ in events]))
    diffs = np.array([np.abs(times[k] - times[k + 1]).max() for k in range(2)])
    assert np.all(diffs < 0.05 * dts[:2])
    slope = np.log(diffs[0] / diffs[1]) / np.log(2.0)
    assert slope == pytest.approx(order, abs=0.2)


@pytest.mark.mpi
def test_mpi_gives_the_serial_events(comm):
    """The distributed set-valued adaptive run takes the serial decisions (same events, steps)."""
    extra = [("tau_end", 9.0), ("scheme", "sdirk2"), ("adaptive", True)]
    _, ev_d, c_d = _run(comm, extra)
    _, ev_s, c_s = _run(MPI.COMM_SELF, extra)
    assert [k for _, k in ev_d] == [k for _, k in ev_s]
    assert c_d.steps == c_s.steps and c_d.rejected == c_s.rejected
    # round-off of the parallel LU and dot products only
    assert np.allclose([t for t, _ in ev_d], [t for t, _ in ev_s], rtol=0, atol=1e-9)
    # every rank decided identically: the same event list, bit for bit
    all_ev = comm.allgather(ev_d)
    assert all(e == all_ev[0] for e in all_ev)


def test_summary_durations_are_the_event_spacings(comm):
    """diagnose() reports per-cycle stick/slip durations from the located events (exactly)."""
    rows, events, _ = _run(comm, [("tau_end", TAU_END), ("scheme", "sdirk2"), ("dt", 2e-3)])
    d = diagnose(rows["tau"], rows["zdot"], rows["p"], rows["theta_wall"],
                 rows["stick"].astype(bool), tail_fraction=TAIL)  # fmt: skip
    starts = [t for t, k in events if k == "stick-to-slip"]
    stops = [t for t, k in events if k == "slip-to-stop"]
    expect_stick = [b - max(s for s in stops if s < b) for b in starts[1:]]
    assert d["cycles"] == 3 and len(starts) == 4
    assert np.allclose(d["stick_durations"], expect_stick, rtol=0, atol=1e-12)
    assert np.allclose(np.add(d["stick_durations"], d["slip_durations"]), np.diff(starts),
                       rtol=0, atol=1e-12)  # fmt: skip
    assert d["period"] == pytest.approx(np.mean(np.diff(starts)), abs=1e-12)


# --------------------------------------------------------------------------------------
# convergence of the limit cycle, and of the regularization (44) as ε0 -> 0
# --------------------------------------------------------------------------------------


def _observed_orders(h, q):
    """Slope of log|q_k - q_{k+1}| against log h_k, per quantity (columns of q)."""
    d = np.abs(np.diff(q, axis=0))
    return np.array([np.polyfit(np.log(h[:-1]), np.log(d[:, j]), 1)[0] for j in range(q.shape[1])])


def test_limit_cycle_converges_in_dt(comm):
    """Period, stick time, max ż, max/min p of the cycle: order 2 in dt (SDIRK2).

    Measured slopes 1.97-2.01 for dt = 4e-3 .. 5e-4 (16 cells).
    """
    dts = np.array([4e-3, 2e-3, 1e-3])
    q = np.array([_cycle(_run(comm, [("tau_end", TAU_END), ("scheme", "sdirk2"),
                                     ("dt", dt)])[0]) for dt in dts])  # fmt: skip
    orders = _observed_orders(dts, q)
    assert np.all(np.abs(orders - 2.0) < 0.25), orders


@pytest.mark.parametrize(("degree", "cells", "order"), [(1, [8, 16, 32], 2.0), (2, [2, 4, 8], 4.0)])
def test_limit_cycle_converges_in_h(comm, degree, cells, order):
    """Order 2 for P1, 4 for P2 (p is a functional of θ: superconvergent, 2k).

    dt = 2e-3 with SDIRK2 keeps the time error (~4e-6 in the period) far below the
    mesh differences (1e-3, 2.6e-4 for P1; 1.4e-2, 9.7e-4 for P2). Measured: P1 2.0, P2 3.9.
    """
    h = 2.0 / np.array(cells)
    q = np.array([_cycle(_run(comm, [("tau_end", TAU_END), ("scheme", "sdirk2"), ("dt", 2e-3),
                                     ("cells", n), ("degree", degree)])[0])
                  for n in cells])  # fmt: skip
    orders = _observed_orders(h, q[:, :1])  # the period: the cleanest cycle measure
    assert orders[0] == pytest.approx(order, abs=0.3), orders
    # amplitudes converge too (at least at the P1 rate)
    assert np.all(_observed_orders(h, q[:, 2:]) > 1.7)


def test_raising_the_degree_at_equal_unknowns_cuts_every_cycle_error(comm):
    """Degree refinement: P2 on 8 cells against P1 on 16 (17 unknowns each), errors against
    P2 on 64 cells (dt = 2e-3 for all, so the time error cancels to ~1e-6).

    Measured (demos/convergence_study.py, dt = 5e-4): P1/P2 error ratios 5 (period),
    830 (stick), 200 (max ż), 120 (max p), 54 (min p); the time error is far below
    those at dt = 2e-3 as well (test_limit_cycle_converges_in_dt).
    """
    base = [("tau_end", TAU_END), ("scheme", "sdirk2"), ("dt", 2e-3)]
    ref = np.array(_cycle(_run(comm, [*base, ("cells", 64), ("degree", 2)])[0]))
    e1 = np.abs(np.array(_cycle(_run(comm, [*base, ("cells", 16), ("degree", 1)])[0])) - ref)
    e2 = np.abs(np.array(_cycle(_run(comm, [*base, ("cells", 8), ("degree", 2)])[0])) - ref)
    assert np.all(e2 < e1 / 3.0), (e1, e2)


def _regularization_errors(comm, eps0s, rtol):
    """|T(ε0) − T_sv| and max_τ |p(ε0) − p_sv| for the regularization (44) vs set-valued.

    One cycle marker for both: upward crossings of ż = 20 (linear interpolation).
    """
    from fe_frog.analysis.diagnostics import crossings

    def run(extra):
        rows, _, _ = _run(comm, [("tau_end", 14.0), ("scheme", "sdirk2"), ("adaptive", True),
                                 ("rtol", rtol), ("atol", 1e-2 * rtol), *extra])  # fmt: skip
        up = crossings(rows["tau"], rows["zdot"], 20.0)
        return up[-1] - up[-2], rows["tau"], rows["p"]

    T_sv, t_sv, p_sv = run([])
    out = []
    for e in eps0s:
        T, t, p = run([("friction", "regularized"), ("eps0", e)])
        out.append((abs(T - T_sv), np.max(np.abs(np.interp(t_sv, t, p) - p_sv))))
    return np.array(out)


def test_regularized_converges_to_set_valued(comm):
    """The regularized solution tends to the set-valued one at O(ε0) (period and p(τ)).

    Measured at rtol = 1e-5: |ΔT| = 3.0e-3, 7.6e-4, 1.9e-4 for ε0 = 4e-2, 1e-2, 2.5e-3
    (slope 0.99); the time error of the runs (~2e-6 in T) is 1 % of the last difference.
    """
    eps0s = np.array([4e-2, 1e-2, 2.5e-3])
    err = _regularization_errors(comm, eps0s, 1e-5)
    for j in range(2):
        slope = np.polyfit(np.log(eps0s), np.log(err[:, j]), 1)[0]
        assert slope == pytest.approx(1.0, abs=0.15), (j, slope)


@pytest.mark.slow
def test_regularized_converges_to_set_valued_down_to_1e_5(comm):
    """The same down to ε0 = 1e-5 (the paper's ε0 = 1e-4 in the middle), at rtol = 1e-8."""
    eps0s = np.array([1e-2, 1e-3, 1e-4, 1e-5])
    err = _regularization_errors(comm, eps0s, 1e-8)
    slope = np.polyfit(np.log(eps0s), np.log(err[:, 0]), 1)[0]
    assert slope == pytest.approx(1.0, abs=0.1)
