"""Cross-check of section 5 against the FE transient (issue 3, item 6).

Start at the stationary state of case 4 plus a velocity perturbation of 1e-4, run
SDIRK2 (second order) at a step where the measured rate no longer changes, and
compare the growth rate and frequency of ż − v_st with the leading root s1 of (41)
(:func:`fe_frog.studies.fe_vs_linear`). Measured (dt = 0.005, 32 P2 cells):
ε1 = 400: σ = −0.11806, ω = 1.05811 (s1 to < 0.01 %); ε1 = 800: σ = 0.13560 vs
0.13563, ω = 1.50211 vs 1.50208.
"""

from __future__ import annotations

import pytest

from fe_frog.studies import fe_vs_linear


@pytest.mark.parametrize(("eps1", "grows"), [(400.0, False), (800.0, True)])
def test_perturbation_rate_matches_roots_of_41(comm, eps1, grows):
    r = fe_vs_linear(comm, eps1)
    s1 = r["s1"]
    assert r["peaks"] >= 5
    assert (r["sigma"] > 0) == grows and (s1.real > 0) == grows
    assert r["max_abs_perturbation"] < 0.1  # still linear: the perturbation stayed small
    assert r["sigma"] == pytest.approx(s1.real, rel=0.03)  # issue 3: within 3 %
    assert r["omega"] == pytest.approx(s1.imag, rel=0.03)


def test_measured_rate_is_converged(comm):
    """Halving dt and h changes the measured rate far less than the 3 % tolerance."""
    a = fe_vs_linear(comm, 800.0, dt=0.01, cells=16)
    b = fe_vs_linear(comm, 800.0, dt=0.005, cells=32)
    assert abs(a["sigma"] - b["sigma"]) < 1e-3 * abs(b["sigma"])
    assert abs(a["omega"] - b["omega"]) < 1e-4 * b["omega"]
