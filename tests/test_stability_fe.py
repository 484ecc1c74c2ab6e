"""Cross-check of section 5 against the FE transient (issue 3, item 6).

Start at the stationary state of case 4 plus a velocity perturbation of 1e-4, run
SDIRK2 (second order) at a step where the measured rate no longer changes, and
compare the growth rate and frequency of ż − v_st with the leading root s1 of (41).
Measured (dt = 0.005, 32 P2 cells): ε1 = 400: σ = −0.11806, ω = 1.05811 (s1 to
<0.01 %); ε1 = 800: σ = 0.13560 vs 0.13563, ω = 1.50211 vs 1.50208.
"""

from __future__ import annotations

import numpy as np
import pytest

from fe_frog import stability
from fe_frog.problem import FrogSlider1D
from fe_frog.scene import Scene


def _peaks(t, y):
    """Local maxima of y refined by a parabola through three samples."""
    i = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    a, b, c = y[i - 1], y[i], y[i + 1]
    d = 0.5 * (a - c) / (a - 2 * b + c)
    return t[i] + d * (t[i + 1] - t[i]), b - 0.25 * (a - c) * d


def _measure(comm, eps1, dt, cells):
    base = Scene.default([("eps1", eps1)])
    g = base.groups
    states = stability.stationary_solutions(base.friction, m0=g["m0"], Bi=g["Bi"], gamma=g["gamma"])
    (st,) = [s for s in states if s.v_st > 1.0]  # case 4 has one sliding state, v_st = 27.8
    s1 = stability.leading_roots(st, eps1)[0]
    scene = base.replace(theta0=st.theta_st, zdot0=st.v_st + 1e-4, tau_end=50.0, dt=dt,
                         cells=cells, degree=2, scheme="sdirk2", outputs=["series"],
                         output_dtau=50.0)  # fmt: skip
    pb = FrogSlider1D(comm, scene)
    rows = np.array([(i.tau, i.zdot - st.v_st) for i in pb.evolve()])
    pb.destroy()
    t, y = rows[rows[:, 0] > 10.0].T  # after the fast heat modes have died out
    tp, yp = _peaks(t, y)
    assert tp.size >= 5
    sigma = np.polyfit(tp, np.log(yp), 1)[0]
    omega = 2 * np.pi / np.mean(np.diff(tp))
    return sigma, omega, s1, np.abs(y).max()


@pytest.mark.parametrize(("eps1", "grows"), [(400.0, False), (800.0, True)])
def test_perturbation_rate_matches_roots_of_41(comm, eps1, grows):
    sigma, omega, s1, amp = _measure(comm, eps1, 0.005, 32)
    assert (sigma > 0) == grows and (s1.real > 0) == grows
    assert amp < 0.1  # still linear: the perturbation stayed small
    assert sigma == pytest.approx(s1.real, rel=0.03)  # issue 3: within 3 %
    assert omega == pytest.approx(s1.imag, rel=0.03)


def test_measured_rate_is_converged(comm):
    """Halving dt and h changes the measured rate far less than the 3 % tolerance."""
    a = _measure(comm, 800.0, 0.01, 16)
    b = _measure(comm, 800.0, 0.005, 32)
    assert abs(a[0] - b[0]) < 1e-3 * abs(b[0])
    assert abs(a[1] - b[1]) < 1e-4 * b[1]
