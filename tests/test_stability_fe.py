"""Cross-check of section 5 against the FE transient: growth rate and frequency of a
small perturbation of the stationary state against the leading root s1 of (41).

Start at the stationary state of case 4 plus a velocity perturbation of 1e-4, run
SDIRK2 (second order) at a step where the measured rate no longer changes, and
compare the growth rate and frequency of ż − v_st with s1
(:func:`fe_frog.studies.verification.fe_vs_linear`). Measured (dt = 0.005, 32 P2 cells), relative
differences from s1: ε1 = 400: σ 2.1e-7 serially and 3.9e-6 on 2 ranks, ω 1.2e-6;
ε1 = 800: σ 1.7e-4, ω 1.8e-5. At ε1 = 400 the perturbation decays to 3e-7 by τ = 50,
where the round-off of ż ≈ 27.8 is a few 1e-6 of it, so σ there is round-off limited
(it changes with the rank count); at ε1 = 800 it grows to 0.08, so the nonlinear terms
show.
"""

from __future__ import annotations

import pytest

from fe_frog.studies.verification import fe_vs_linear


# tolerances: below 10x the measured relative differences stated in the module docstring
# (for σ at ε1 = 400: the larger, 2-rank one)
@pytest.mark.parametrize(
    ("eps1", "grows", "rtol_sigma", "rtol_omega"),
    [(400.0, False, 3e-5, 1e-5), (800.0, True, 1.5e-3, 1.5e-4)],
)
def test_perturbation_rate_matches_roots_of_41(comm, eps1, grows, rtol_sigma, rtol_omega):
    r = fe_vs_linear(comm, eps1)
    s1 = r["s1"]
    assert r["peaks"] >= 5
    assert (r["sigma"] > 0) == grows and (s1.real > 0) == grows
    assert r["max_abs_perturbation"] < 0.1  # still linear: the perturbation stayed small
    assert r["sigma"] == pytest.approx(s1.real, rel=rtol_sigma)
    assert r["omega"] == pytest.approx(s1.imag, rel=rtol_omega)


def test_measured_rate_is_converged(comm):
    """Halving dt and h changes the measured rate by less than its difference from s1.

    Measured: σ by 2.8e-5, ω by 7.4e-6 (relative) from (dt 0.01, 16 cells) to
    (dt 0.005, 32 cells).
    """
    a = fe_vs_linear(comm, 800.0, dt=0.01, cells=16)
    b = fe_vs_linear(comm, 800.0, dt=0.005, cells=32)
    assert abs(a["sigma"] - b["sigma"]) < 2.5e-4 * abs(b["sigma"])
    assert abs(a["omega"] - b["omega"]) < 7e-5 * b["omega"]
