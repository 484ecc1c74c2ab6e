"""Tests of the linear TEI analysis of the layer's in-plane modes (fe_frog.analysis.tei).

Reference values and where they come from (docs/plate3d.md §6, *A linear stability analysis
of the centre mode*):

* θ1 uniform in x: U = 0, V = θ1/k solves the elastic ODEs exactly, so P1 = κ1 θ1 with
  κ1 = (1 − 2ν)/(1 − ν) at every k (derived in the docs).
* k → 0: P1 → κ1 θ̄1 and σ(k) + k² → the root of s S̄ + Bi C̄ − a κ1 S̄ = 0 (the
  velocity-driven equation of docs/theory.md §5 with ν → a κ1/Bi), at the rate k².
* a = 0: the eigenvalues are the Robin heat modes −(k² + μ²), μ tan μ = Bi (even),
  μ cot μ = −Bi (odd).
* The code's own plane-strain FE elasticity (plate2d's StaticPlate, rollers at z = 0 and
  z = π/k: the symmetry planes of cos(k z)) converges to the Chebyshev P1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fe_frog.analysis import tei
from fe_frog.core.parameters import ParameterError

#: The case-4 box's base state (the κ-scaled layer, κ = 0.4): Bi, a = γ F(v0) v0, ν.
BI, NU = 5.0, 0.3
K1 = (1.0 - 2.0 * NU) / (1.0 - NU)


@pytest.fixture(scope="module")
def case4():
    from fe_frog.config.scene import Scene

    sc = Scene.from_dict({})
    return tei.layer_state(sc.params, sc.friction, 1.0 - 2.0 * sc.params.nu1)


def test_the_base_state_is_the_kappa_scaled_layers(case4):
    st = case4
    # the stationary heat balance of the uniform state and p̄ = κ θ̄
    assert st.Bi * (st.theta0 - 1.0) == pytest.approx(st.a * st.p0, rel=1e-10)
    assert st.p0 == pytest.approx(st.kappa * st.theta0, rel=1e-12)
    # the box runs' end state (docs/plate3d.md §6: ż = 95.8857, p̄ = 2.40644)
    assert st.v0 == pytest.approx(95.8857, rel=2e-6)
    assert st.p0 == pytest.approx(2.40644, rel=2e-6)
    assert st.nu_base < 1.0 < st.nu_long


@pytest.mark.parametrize("k", [0.3, 1.0, 5.0])
def test_sigma_converges_in_the_thickness_resolution(case4, k):
    s = {n: tei.growth_rate(k, case4.Bi, case4.a, case4.nu, n).sigma for n in (8, 16, 32, 64)}
    scale = max(1.0, abs(s[64]))
    assert abs(s[16] - s[64]) <= 1e-6 * scale
    assert abs(s[32] - s[64]) <= 1e-9 * scale
    # and a resolution that is too coarse is visibly off at the larger k (not a test that
    # cannot fail: n = 8 does not resolve the wall layer of width 1/k)
    if k >= 5.0:
        assert abs(s[8] - s[64]) > 1e-6 * scale


@pytest.mark.parametrize("k", [0.01, 0.5, 3.0])
@pytest.mark.parametrize("nu", [0.0, 0.3, 0.45])
def test_uniform_theta_gives_the_closed_form(k, nu):
    wr, wl = tei.pressure_weights(k, nu, 32)
    k1 = (1.0 - 2.0 * nu) / (1.0 - nu)
    assert wr.sum() == pytest.approx(k1, rel=1e-9)
    assert wl.sum() == pytest.approx(k1, rel=1e-9)


def test_a_varying_theta_depends_on_k():
    """Beyond the uniform θ1 the response is not κ1 θ̄1: it weights the walls more as k grows."""
    _, x = tei.chebyshev(32)
    th = np.cosh(3.0 * x) / np.cosh(3.0)
    p = [tei.pressure_weights(k, NU, 32)[0] @ th for k in (0.01, 1.0, 5.0)]
    assert p[0] < p[1] < p[2]


def test_the_long_wave_limit(case4):
    _, x = tei.chebyshev(32)
    th = np.cosh(3.0 * x) / np.cosh(3.0)
    mean = math.tanh(3.0) / 3.0  # θ̄ of cosh(3x)/cosh(3)
    wr, wl = tei.pressure_weights(1e-3, NU, 32)
    assert wr @ th == pytest.approx(K1 * mean, rel=1e-5)
    assert wl @ th == pytest.approx(K1 * mean, rel=1e-5)
    s0 = tei.long_wave_rate(case4.Bi, case4.a, case4.nu)
    d = [tei.growth_rate(k, case4.Bi, case4.a, case4.nu).sigma + k * k - s0 for k in (0.02, 0.01)]
    assert abs(d[1]) < 1e-4
    assert d[0] / d[1] == pytest.approx(4.0, rel=0.05)  # O(k²)
    # with a κ1 / Bi > 1 the long waves grow at fixed velocity
    assert s0 > 0.0


def test_large_k_decays_like_minus_k_squared(case4):
    ks = np.array([0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 40.0])
    s = tei.sigma_curve(ks, case4.Bi, case4.a, case4.nu, 64)
    assert np.all(np.diff(s) < 0.0)
    rel = np.abs(s / ks**2 + 1.0)
    assert rel[-1] < rel[-3] < 0.02
    assert s[-1] < -1500.0


@pytest.mark.parametrize("k", [0.2, 1.0, 4.0])
def test_without_coupling_the_modes_are_the_heat_modes(k):
    m = tei.growth_rate(k, BI, 0.0, NU, 48)
    want = tei.heat_mode_rates(k, BI, 4)
    np.testing.assert_allclose(np.sort(m.eigenvalues.real)[::-1][:4], want, rtol=1e-10)
    mu0 = math.sqrt(-want[0] - k * k)
    assert mu0 * math.tan(mu0) == pytest.approx(BI, rel=1e-12)
    assert m.parity == "even"
    np.testing.assert_allclose(m.theta, np.cos(mu0 * m.x) / np.cos(mu0 * 1.0) * m.theta[0],
                               atol=1e-9)  # fmt: skip


def test_the_critical_wave_number(case4):
    kc = tei.critical_k(case4.Bi, case4.a, case4.nu)
    assert kc is not None
    assert abs(tei.growth_rate(kc, case4.Bi, case4.a, case4.nu).sigma) < 1e-10
    assert tei.growth_rate(0.99 * kc, case4.Bi, case4.a, case4.nu).sigma > 0.0
    assert tei.growth_rate(1.01 * kc, case4.Bi, case4.a, case4.nu).sigma < 0.0
    # no unstable band without the frictional heat
    assert tei.critical_k(case4.Bi, 0.0, case4.nu) is None


@pytest.mark.parametrize("k", [0.0, -1.0, math.nan, math.inf, None, True])
def test_a_bad_k_is_refused_by_name(k):
    with pytest.raises(ParameterError, match=r"^k "):
        tei.growth_rate(k, BI, 1.0, NU)
    with pytest.raises(ParameterError, match=r"^k "):
        tei.pressure_weights(k, NU)


@pytest.mark.parametrize("n", [2, 3, 257, 16.0, True])
def test_a_bad_resolution_is_refused_by_name(n):
    with pytest.raises(ParameterError, match=r"^n "):
        tei.growth_rate(1.0, BI, 1.0, NU, n)


def test_other_bad_inputs_are_refused_by_name():
    with pytest.raises(ParameterError, match=r"^nu "):
        tei.growth_rate(1.0, BI, 1.0, 0.5)
    with pytest.raises(ParameterError, match=r"^Bi "):
        tei.growth_rate(1.0, 0.0, 1.0, NU)
    with pytest.raises(ParameterError, match=r"^a "):
        tei.growth_rate(1.0, BI, -1.0, NU)
    with pytest.raises(ParameterError, match=r"^c "):
        tei.box_wavenumber(8.0, 8.0, 0.0)


def test_the_chebyshev_pressure_is_the_codes_fe_pressure(comm):
    """plate2d's plane-strain FE, rollers on z = 0, π/k: P(z) → P1 cos(k z) at O(h²)."""
    from fe_frog.models.plate2d.mesh import structured_plate
    from fe_frog.models.plate2d.static import StaticPlate

    k = 2.0
    A = math.pi / k
    _, x = tei.chebyshev(48)

    def prof(s):
        return np.cosh(3.0 * s) / np.cosh(3.0)

    P1 = tei.pressure_weights(k, NU, 48)[0] @ prof(x)
    err, p0 = [], []
    for nx in (16, 32):
        msh, ft = structured_plate(comm, A, nx, max(4, round(nx * A / 2)))
        sp = StaticPlate(msh, ft, A, nu=NU, ends="constrained")
        w = sp.solve(lambda q: prof(q[0]) * np.cos(k * q[1]))
        sp.destroy()
        err.append(np.max(np.abs(w.P - P1 * np.cos(k * w.z))) / P1)
        p0.append(w.P[0])
    assert err[1] < 3e-3
    assert err[0] / err[1] == pytest.approx(4.0, rel=0.15)
    assert (4.0 * p0[1] - p0[0]) / 3.0 == pytest.approx(P1, rel=5e-4)  # Richardson


@pytest.mark.slow
def test_the_codes_plate2d_run_converges_to_sigma(comm):
    """plate2d, held ends at z = 0, π/k, bilateral, velocity drive: the periodic layer.

    The run's growth rate of the cos(k z) part of P (benchmarks/plate_tei_fe.py) tends to
    the TEI σ at O(h²) when every cell size is halved (observed ratio 4.0, docs/plate3d.md §6).
    """
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "plate_tei_fe.py"
    spec = importlib.util.spec_from_file_location("plate_tei_fe", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    k, v0 = 0.785, 95.88573228457275
    sig = []
    for nx, nzl in ((8, 2.0), (16, 4.0)):
        t, amp, a, p, _ = bench.run(comm, k, v0, nx, 0.01, 1.0, nzl)
        sel = t >= 0.5
        sig.append(np.polyfit(t[sel], np.log(np.abs(amp[sel])), 1)[0] if comm.rank == 0 else 0)
    if comm.rank != 0:
        return
    want = tei.growth_rate(k, p.Bi, a, p.nu1).sigma
    d = [s - want for s in sig]
    assert d[0] / d[1] == pytest.approx(4.0, rel=0.15)
    assert abs(sig[1] + (sig[1] - sig[0]) / 3.0 - want) < 0.1 * abs(d[1])


def test_the_static_gain_is_one_at_the_critical_k(case4):
    """At σ = 0 the steady response to the mode's own flux shape reproduces it: G(k_c) = 1."""
    kc = tei.critical_k(case4.Bi, case4.a, case4.nu)
    assert tei.static_gain(kc, case4.Bi, case4.a, case4.nu) == pytest.approx(1.0, rel=1e-9)
    assert tei.static_gain(1.2 * kc, case4.Bi, case4.a, case4.nu) < 1.0
    assert tei.static_gain(0.8 * kc, case4.Bi, case4.a, case4.nu) > 1.0
    assert tei.static_gain(kc, case4.Bi, 0.0, case4.nu) == 0.0
