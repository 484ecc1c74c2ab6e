"""Prescribed-velocity runs: drive = "velocity" (docs/theory.md §5, eqs. (23), (32)).

With ż = v held constant, the problem is linear in θ: the wall flux is
q = Bi h_T + γ F(v) v p = Bi (1 + ν p), ν = γ F(v) v / Bi (paper notes §2). Then
p(τ) = p_st + Σ A_m exp(s_m τ) with p_st = 1/(1 − ν) (eq. 32, continued to ν > 1) and
s_m the roots of the velocity-driven characteristic equation Δ1(s) − Bi ν S̄(s) = 0,
Δ1 = s S̄ + Bi C̄ (eq. 23). For ν > 1 the leading root s1 is real and positive: the
frictional thermo-elastic instability of section 5. The FE growth rate is the slope of
log|p − p_st| once the faster modes have decayed, and is compared with s1.

The reference s1 comes from :func:`fe_frog.analysis.stability.velocity_driven_roots` (argument
principle + Newton), cross-checked against an independent Brent root of the real
function below.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from fe_frog.config.scene import Scene
from fe_frog.engine.coupler import RunStopped
from fe_frog.models.fe.problem import FrogSlider1D

GAMMA = Scene.default().groups["gamma"]  # steel, paper notes §10: 1.868
BASE = [("outputs", ["series"]), ("fields", False), ("plots", False), ("checkpoint", False),
        ("drive", "velocity"), ("law", "coulomb"), ("fc", 0.1), ("Bi", 5.0),
        ("scheme", "sdirk2"), ("runaway_p", 1e30)]  # fmt: skip


def _speed(nu, Bi=5.0, fc=0.1):
    """The prescribed ż that gives ν = γ fc ż / Bi (Coulomb: F(ż) = fc for ż > ε0)."""
    return nu * Bi / (GAMMA * fc)


def s1_brent(Bi: float, nu: float) -> float:
    """Leading real root of Δ1(s) − Bi ν S̄(s) (own root finder, independent of stability.py).

    At s = 0 the function is Bi (1 − ν); for s → ∞ it grows like √s sinh √s. For ν > 1 the
    root is in (0, ∞); for ν < 1 it is in (−π²/4, 0) (the first Robin eigenvalue bound).
    """

    def f(s):
        if s > 0:
            r = math.sqrt(s)
            S, C = math.sinh(r) / r, math.cosh(r)
        elif s < 0:
            r = math.sqrt(-s)
            S, C = math.sin(r) / r, math.cos(r)
        else:
            S, C = 1.0, 1.0
        return s * S + Bi * C - Bi * nu * S

    if nu > 1:
        hi = 1.0
        while f(hi) < 0:
            hi *= 2
        return brentq(f, 0.0, hi, xtol=1e-15, rtol=1e-15)
    return brentq(f, -math.pi**2 / 4 + 1e-12, 0.0, xtol=1e-15, rtol=1e-15)


def s1_reference(Bi: float, nu: float) -> float:
    """s1 from fe_frog.analysis.stability (the other engineer's module), checked against Brent."""
    ref = s1_brent(Bi, nu)
    try:
        from fe_frog.analysis.stability import velocity_driven_roots
    except ImportError:  # stability.py not there: the independent root alone
        return ref
    roots = np.asarray(velocity_driven_roots(Bi, nu).roots)
    s1 = roots[np.argmax(roots.real)]
    assert abs(s1.imag) < 1e-12 and abs(s1.real - ref) < 1e-10 * max(1.0, abs(ref))
    return float(s1.real)


def growth_rate(comm, nu, *, cells=16, degree=2, dt=2e-3, tau_end=5.0, t0=2.0, extra=()):
    """Slope of log|p − p_st| over τ ∈ [t0, tau_end] of an FE run at constant ż."""
    sc = Scene.default([*BASE, ("zdot_drive", _speed(nu)), ("cells", cells),
                        ("degree", degree), ("dt", dt), ("tau_end", tau_end), *extra])  # fmt: skip
    pb = FrogSlider1D(comm, sc)
    t, p = [], []
    for info in pb.evolve():
        assert info.zdot == _speed(nu)  # the drive is prescribed exactly
        t.append(info.tau)
        p.append(info.p)
    pb.destroy()
    t, p = np.array(t), np.array(p)
    p_st = 1.0 / (1.0 - nu)
    m = t >= t0
    return np.polyfit(t[m], np.log(np.abs(p[m] - p_st)), 1)[0]


@pytest.mark.parametrize("nu", [0.5, 1.5, 2.0, 4.0])
def test_growth_rate_is_the_characteristic_root(comm, nu):
    """FE rate = s1 of Δ1 − Bi ν S̄ = 0 (decay for ν < 1, growth for ν > 1).

    P2 on 16 cells with dt = 2e-3: the discretization error of the rate is ~1e-5
    (measured by the refinement tests below: 6.6e-6 in h, 1.3e-6 in dt for ν = 2), so the
    comparison is converged at the stated 1e-4 (relative to max(1, |s1|)).
    """
    s1 = s1_reference(5.0, nu)
    assert (s1 > 0) == (nu > 1)
    t0, tau_end = (2.0, 5.0) if nu > 1 else (1.0, 4.0)
    rate = growth_rate(comm, nu, t0=t0, tau_end=tau_end)
    assert rate == pytest.approx(s1, abs=1e-4 * max(1.0, abs(s1)))


@pytest.mark.parametrize(("degree", "cells", "order"),
                         [(1, [4, 8, 16, 32], 2.0), (2, [2, 4, 8], 4.0)])  # fmt: skip
def test_growth_rate_converges_in_h(comm, degree, cells, order):
    """|rate − s1| falls at order 2 (P1) and 4 (P2, p is a functional); measured 2.0, 3.9."""
    s1 = s1_reference(5.0, 2.0)
    err = [abs(growth_rate(comm, 2.0, cells=n, degree=degree) - s1) for n in cells]
    slope = np.polyfit(np.log(2.0 / np.array(cells)), np.log(err), 1)[0]
    assert slope == pytest.approx(order, abs=0.25)


def test_growth_rate_converges_in_dt(comm):
    """SDIRK2: order 2 in dt (P2, 32 cells: spatial error 4e-7, below the dt errors)."""
    s1 = s1_reference(5.0, 2.0)
    dts = np.array([4e-2, 2e-2, 1e-2])
    err = [abs(growth_rate(comm, 2.0, cells=32, dt=dt) - s1) for dt in dts]
    slope = np.polyfit(np.log(dts), np.log(err), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.25)


def test_stribeck_velocity_drive_rate(comm):
    """The same with the paper's law (43): F(v) at ż = 100 (past v_min), Bi = 1, ν = 11.2."""
    zd, Bi = 100.0, 1.0
    sc = Scene.default([("outputs", ["series"]), ("drive", "velocity"), ("zdot_drive", zd),
                        ("Bi", Bi), ("cells", 16), ("degree", 2), ("dt", 2.5e-4),
                        ("scheme", "sdirk2"), ("tau_end", 1.5), ("runaway_p", 1e30)])  # fmt: skip
    nu = GAMMA * sc.friction(zd) * zd / Bi
    s1 = s1_reference(Bi, nu)
    pb = FrogSlider1D(comm, sc)
    rows = np.array([(i.tau, i.p) for i in pb.evolve()])
    pb.destroy()
    m = rows[:, 0] >= 0.5
    rate = np.polyfit(rows[m, 0], np.log(rows[m, 1] - 1.0 / (1.0 - nu)), 1)[0]
    assert rate == pytest.approx(s1, rel=1e-4)


# --------------------------------------------------------------------------------------
# runaway: the run stops with a diagnosis instead of overflowing
# --------------------------------------------------------------------------------------


@pytest.mark.mpi
@pytest.mark.parametrize("adaptive", [False, True])
def test_runaway_stops_with_a_diagnosis(comm, shared_tmp, adaptive):
    from fe_frog.output.series import load_run
    from fe_frog.run import run_scene

    extra = [("adaptive", True)] if adaptive else []
    scene = Scene.default([*BASE, ("zdot_drive", _speed(2.0)), ("cells", 16),
                           ("runaway_p", 1e6), ("tau_end", 40.0), *extra])  # fmt: skip
    out = shared_tmp / f"runaway_{adaptive}"
    summary = run_scene(comm, scene, out, progress=False)
    assert summary["status"] == "runaway"
    assert "nu = gamma F v / Bi = 2" in summary["message"]
    # p grows like exp(2.02 τ) from p(0) = 0: 1e6 is passed near τ = 6.8, long before 40
    assert 6.0 < summary["final_state"]["tau"] < 8.0
    assert 1e6 < summary["final_state"]["p"] < 1.1e6
    if comm.rank == 0:
        series = load_run(out).series
        assert all(np.all(np.isfinite(v)) for v in series.values())


def test_step_longer_than_the_heating_time_is_diagnosed(comm):
    """Backward Euler, dt = 1 > 1/s1: the stage has no admissible p (1 − γ F v P_unit < 0).

    Its amplification 1/(1 − s dt) would have flipped the sign of p: stopped instead.
    """
    sc = Scene.default([*BASE, ("zdot_drive", _speed(2.0)), ("cells", 16), ("dt", 1.0),
                        ("scheme", "be"), ("tau_end", 10.0), ("runaway_p", 1e6)])  # fmt: skip
    pb = FrogSlider1D(comm, sc)
    with pytest.raises(RunStopped) as exc:
        for info in pb.evolve():
            assert math.isfinite(info.p) and info.p >= 0.0
    pb.destroy()
    assert exc.value.status == "step-too-large"
