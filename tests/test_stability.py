"""Tests of fe_frog.analysis.stability: stationary states (33), the characteristic equation (41),
its roots with the argument-principle guarantee, and the critical ε̃ (exact and (45)).

Reference numbers come from the paper's sections 5 and 6 (quoted to their printed
digits), paper notes §8 (regularized root), closed forms, or computations inside the test
(root counts by the argument principle, root finding in Bi). Pure numpy: no
DOLFINx, no MPI; files only under tmp_path, so it runs under ``mpirun -n 2`` too.
"""

import json
import math
from decimal import Decimal, localcontext
from fractions import Fraction

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from fe_frog.analysis import stability as st
from fe_frog.core.parameters import ParameterError, Parameters
from fe_frog.physics.friction import Coulomb, Friction, Stribeck

GAMMA = Parameters.resolve().gamma  # steel, paper notes §10: γ = 1.868
V_STAR = Parameters.resolve().v_star  # 5.9e-4 m/s


@pytest.fixture(scope="module")
def fr():
    return Friction(Stribeck(), V_STAR, mode="regularized", eps0=1e-4)


def states(fr, m0, Bi):
    return st.stationary_solutions(fr, m0=m0, Bi=Bi, gamma=GAMMA)


def n_unstable(state, eps1):
    rs = st.roots_of_characteristic(st.characteristic_function(state, eps1))
    return int(np.sum(rs.multiplicities[rs.roots.real > 0]))


# --------------------------------------------------------------------------------------
# S̄, C̄ and Δ: accuracy at s ≈ 0 and no overflow at |s| ~ 1e6
# --------------------------------------------------------------------------------------


def _rational_series(s: complex, n_terms: int = 80):
    """S̄, C̄, S̄' by exact rational arithmetic (Gaussian rationals), an independent reference."""
    a, b = Fraction(s.real), Fraction(s.imag)
    pr, pi = Fraction(1), Fraction(0)  # s^k
    S = [Fraction(0), Fraction(0)]
    C = [Fraction(0), Fraction(0)]
    dS = [Fraction(0), Fraction(0)]
    prev = (Fraction(0), Fraction(0))  # s^(k-1)
    for k in range(n_terms):
        fe, fo = math.factorial(2 * k), math.factorial(2 * k + 1)
        C[0] += pr / fe
        C[1] += pi / fe
        S[0] += pr / fo
        S[1] += pi / fo
        if k >= 1:
            dS[0] += k * prev[0] / fo
            dS[1] += k * prev[1] / fo
        prev = (pr, pi)
        pr, pi = pr * a - pi * b, pr * b + pi * a
    return (complex(float(S[0]), float(S[1])), complex(float(C[0]), float(C[1])),
            complex(float(dS[0]), float(dS[1])))


@pytest.mark.parametrize("s", [1e-12 + 0j, 1e-6 - 2e-7j, 0.3 + 0.2j, -1.5 + 0.1j, 3.99j,
                               -3.9 + 0j, 4.01 + 0.5j, -6 - 5j, 9.5 + 2j])
def test_sbar_cbar_against_exact_rational_series(s):
    # reference: the Taylor series of eq. (23) summed in exact rational arithmetic
    S_ref, C_ref, dS_ref = _rational_series(s)
    S, C, dS, L = st.sbar_cbar(np.array([s]))
    scale = math.exp(L[0])
    assert abs(S[0] * scale - S_ref) <= 4e-15 * abs(S_ref)
    assert abs(C[0] * scale - C_ref) <= 4e-15 * abs(C_ref)
    assert abs(dS[0] * scale - dS_ref) <= 2e-14 * abs(dS_ref)


def test_sbar_cbar_continuous_across_series_radius():
    # the two branches (series / closed form) agree on both sides of |s| = 4
    th = np.linspace(-np.pi, np.pi, 41)
    s_in = (st.SERIES_RADIUS - 1e-9) * np.exp(1j * th)
    s_out = (st.SERIES_RADIUS + 1e-9) * np.exp(1j * th)
    a = st.sbar_cbar(s_in)
    b = st.sbar_cbar(s_out)
    for k in range(3):
        va, vb = a[k] * np.exp(a[3]), b[k] * np.exp(b[3])
        assert np.max(np.abs(va - vb) / np.abs(va)) < 1e-8  # O(1e-9) step in s


def test_delta_near_zero_has_no_cancellation(fr):
    # Δ(s) → b0 + b1 s for s → 0 (series (42)); the closed form sinh(√s)/√s would lose
    # all digits at |s| = 1e-12, the series does not
    state = states(fr, 0.14, 5.0)[0]
    ch = st.characteristic_function(state, 800.0)
    b = ch.series(2)
    for s in (1e-12, -1e-9, 1e-7j):
        ref = b[0] + b[1] * s + b[2] * s * s
        assert abs(ch(np.array([s]))[0] - ref) <= 1e-14 * abs(ref)


def test_delta_large_s_finite_and_accurate(fr):
    # regularized state of case 2 (paper notes §8): ε1 p_st β2 ≈ 7.8e5, so roots lie at |s| ~ 1e6
    reg = states(fr, 0.1, 20.0)[0]
    ch = st.characteristic_function(reg, 800.0)
    assert ch.p0 > 5e5
    th = np.linspace(-np.pi, np.pi, 73)
    for rho in (1e4, 1e6, 1e8):
        f, df, _ = ch.scaled(rho * np.exp(1j * th))
        assert np.all(np.isfinite(f)) and np.all(np.isfinite(df)) and np.all(f != 0)
        assert np.all(np.isfinite(ch.log_abs(rho * np.exp(1j * th))))
    # where the unscaled form still fits in a double (Re √s ≤ 640), it agrees with numpy's
    s = 4e5 * np.exp(1j * th)
    z = np.sqrt(s)
    S_n, C_n = np.sinh(z) / z, np.cosh(z)
    naive = (ch.p0 + s) * (s * S_n + ch.Bi * C_n) + (ch.q0 + ch.q1 * s) * S_n
    assert np.max(np.abs(ch(s) - naive) / np.abs(naive)) < 1e-11
    # at s = 1e6 (e^1000 overflows a double): log|Δ| against 40-digit decimal arithmetic
    with localcontext() as ctx:
        ctx.prec = 40
        x = Decimal(10) ** 6
        zd = x.sqrt()
        sinh, cosh = (zd.exp() - (-zd).exp()) / 2, (zd.exp() + (-zd).exp()) / 2
        Sd = sinh / zd
        Dd = (Decimal(ch.p0) + x) * (x * Sd + Decimal(ch.Bi) * cosh) + (
            Decimal(ch.q0) + Decimal(ch.q1) * x) * Sd
        log_ref = float(Dd.ln())
    assert abs(ch.log_abs(np.array([1e6 + 0j]))[0] - log_ref) < 1e-13 * log_ref


# --------------------------------------------------------------------------------------
# Stationary solutions (33)
# --------------------------------------------------------------------------------------


def test_every_root_satisfies_eq33(fr):
    for m0, Bi in ((0.14, 20.0), (0.1, 20.0), (0.1, 5.0), (0.14, 5.0), (0.07, 3.0)):
        for s in states(fr, m0, Bi):
            F, dF = fr.value_and_slope(s.v_st)
            assert abs(F - m0 / (1 + GAMMA * m0 * s.v_st / Bi)) < 1e-14
            assert s.nu == pytest.approx(GAMMA * F * s.v_st / Bi, rel=1e-14)  # paper notes §2
            assert s.p_st == pytest.approx(1 / (1 - s.nu), rel=1e-14)
            assert s.beta1 == pytest.approx(F / s.v_st) and s.beta2 == dF


def test_case1_stationary(fr):
    # section 5, case 1 (m0 = 0.14, Bi = 20): one solution v_st = 101.1, p_st = 2.32, ν = 0.57,
    # β1 = 0.6e-3, β2 = 0.4e-3
    (s,) = states(fr, 0.14, 20.0)
    assert s.v_st == pytest.approx(101.1, abs=0.05)
    assert s.p_st == pytest.approx(2.32, abs=0.005)
    assert s.nu == pytest.approx(0.57, abs=0.005)
    assert s.beta1 == pytest.approx(0.6e-3, abs=0.05e-3)
    assert s.beta2 == pytest.approx(0.4e-3, abs=0.05e-3)
    assert s.zone == "rising"


def test_case2_three_stationary(fr):
    # section 5, case 2 (m0 = 0.1, Bi = 20): 87.1 (p_st = 1.81 by paper notes §6, ν = 0.45),
    # 5.26 (ν = 0.05, β1 = 0.2e-1, β2 = -0.4e-2), and the regularized one, whose value with
    # (44) itself is ż ≈ 5.9e-5, β1 ≈ 1690, β2 ≈ 980 (paper notes §8)
    s1, s2, s3 = states(fr, 0.1, 20.0)
    assert s1.zone == "regularization"
    assert s1.v_st == pytest.approx(5.9e-5, rel=0.01)
    assert s1.beta1 == pytest.approx(1690, rel=0.005)
    assert s1.beta2 == pytest.approx(980, rel=0.005)
    assert s2.v_st == pytest.approx(5.26, abs=0.01)
    assert s2.nu == pytest.approx(0.05, abs=0.005)
    assert s2.beta1 == pytest.approx(0.02, abs=0.005)
    assert s2.beta2 == pytest.approx(-0.004, abs=0.0005)
    assert s2.c0 < 0  # the curves cross the "wrong" way: statically unstable
    assert s3.v_st == pytest.approx(87.1, abs=0.05)
    assert s3.p_st == pytest.approx(1.81, abs=0.005)
    assert s3.nu == pytest.approx(0.45, abs=0.005)


def test_case3_and_case4_single_stationary(fr):
    # section 5: case 3 (m0 = 0.1, Bi = 5) only the regularized state, p_st = 1.0;
    # case 4 (m0 = 0.14, Bi = 5): v_st = 27.8, p_st = 2.45, ν = 0.59, β1 = 0.2e-2, β2 = -0.58e-3
    (s,) = states(fr, 0.1, 5.0)
    assert s.zone == "regularization" and s.v_st == pytest.approx(5.9e-5, rel=0.01)
    assert s.p_st == pytest.approx(1.0, abs=1e-5)
    (s,) = states(fr, 0.14, 5.0)
    assert s.v_st == pytest.approx(27.8, abs=0.05)
    assert s.p_st == pytest.approx(2.45, abs=0.005)
    assert s.nu == pytest.approx(0.59, abs=0.005)
    assert s.beta1 == pytest.approx(0.2e-2, abs=0.1e-3)
    assert s.beta2 == pytest.approx(-0.58e-3, abs=0.005e-3)


def test_coulomb_closed_form():
    # constant friction f (section 5, ref. [21]): v_st = Bi (m0/f - 1)/(m0 γ)
    f = Friction(Coulomb(fc=0.1), V_STAR)
    for m0, Bi in ((0.14, 5.0), (0.3, 20.0)):
        sliding = [s for s in st.stationary_solutions(f, m0=m0, Bi=Bi, gamma=GAMMA)
                   if s.zone != "regularization"]
        assert len(sliding) == 1
        assert sliding[0].v_st == pytest.approx(Bi * (m0 / 0.1 - 1) / (m0 * GAMMA), rel=1e-13)
        assert sliding[0].zone == "flat"


def test_set_valued_has_stick_state():
    # set-valued friction: rest (ż = 0, p = 1) is stationary when m0 <= F0 = 0.12
    f = Friction(Stribeck(), V_STAR, mode="set-valued")
    ss = st.stationary_solutions(f, m0=0.1, Bi=20.0, gamma=GAMMA)
    assert ss[0].zone == "stick" and ss[0].v_st == 0.0
    assert [s.zone for s in ss[1:]] == ["falling", "rising"]
    assert st.analyse_state(ss[0], 800.0).verdict == "stick"
    assert [s.zone for s in st.stationary_solutions(f, m0=0.14, Bi=5.0, gamma=GAMMA)] == [
        "falling"]


def _fold_m0(fr, Bi, lo, hi):
    """m0 at which the falling part of F touches m0/(1 + γ m0 v/Bi): a saddle-node of (33)."""
    def r(w, m0):
        return fr.value_and_slope(w)[0] * (1 + GAMMA * m0 * w / Bi) - m0

    def rmin(m0):
        return minimize_scalar(lambda w: r(w, m0), bounds=(lo, hi), method="bounded",
                               options={"xatol": 1e-13}).fun

    m0 = brentq(rmin, 0.06, 0.1, xtol=1e-17)
    w = minimize_scalar(lambda w: r(w, m0), bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-13}).x
    return m0, w


def test_near_tangent_roots_are_not_missed(fr):
    # case-2 family (Bi = 20): lowering m0 from 0.1 the roots 5.26 and 87.1 merge at a fold
    # (m0 ≈ 0.0653, v ≈ 37.35). Just beyond it the curves nearly touch: two roots ~1e-3 apart.
    m0f, wf = _fold_m0(fr, 20.0, 1.0, 59.0)
    assert 0.065 < m0f < 0.066 and 37.0 < wf < 37.7
    sep = {}
    for rel in (1e-8, 1e-12):
        m0 = m0f * (1 + rel)
        near = [s for s in states(fr, m0, 20.0) if abs(s.v_st - wf) < 1.0]
        assert len(near) == 2, rel
        a, b = near
        sep[rel] = b.v_st - a.v_st
        assert a.c0 < 0 < b.c0  # the pair crosses in opposite directions
        # a plain sign-change scan on a fine log grid sees neither of them
        w = np.geomspace(1e-3, 59.0, 2000)
        r = np.array([fr.value_and_slope(x)[0] * (1 + GAMMA * m0 * x / 20) - m0 for x in w])
        if rel == 1e-12:
            assert not np.any(np.sign(r[:-1]) != np.sign(r[1:]))
    # a saddle-node: the separation grows like √(m0 - m0_fold), 1.3e-4 at 1e-12
    assert sep[1e-12] < 2e-4
    assert sep[1e-12] / sep[1e-8] == pytest.approx(1e-2, rel=0.02)
    # at the fold itself one double root (or two coincident ones), beyond it none
    at = [s for s in states(fr, m0f, 20.0) if abs(s.v_st - wf) < 1.0]
    assert sum(s.multiplicity for s in at) == 2
    assert not [s for s in states(fr, m0f * (1 - 1e-10), 20.0) if abs(s.v_st - wf) < 1.0]


def test_near_tangent_at_the_regularization_peak(fr):
    # F of (44) peaks at ż = ε0 = 1e-4 (a kink); for m0 just below the peak two roots straddle it
    Bi = 20.0
    k = GAMMA / Bi
    res = minimize_scalar(lambda w: -fr.value_and_slope(w)[0] * (1 + k * 0.12 * w),
                          bounds=(0.5e-4, 2e-4), method="bounded", options={"xatol": 1e-17})
    peak = -res.fun  # F(1 + γ m0 v/Bi) at ε0, m0 ≈ 0.12
    m0 = peak * (1 - 1e-9)
    small = [s for s in states(fr, m0, Bi) if s.v_st < 1e-3]
    assert len(small) == 2
    assert small[0].v_st < 1e-4 < small[1].v_st
    assert small[0].zone == "regularization" and small[1].zone == "falling"


# --------------------------------------------------------------------------------------
# The argument principle and root location
# --------------------------------------------------------------------------------------


def _poly_fun(roots):
    roots = np.asarray(roots, dtype=complex)

    def fun(s):
        s = np.asarray(s, dtype=complex)
        d = s[..., None] - roots
        f = np.prod(d, axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            df = f * np.sum(1 / d, axis=-1)
        return f, df, np.zeros(s.shape)

    return fun


def test_count_zeros_of_a_polynomial():
    fun = _poly_fun([1.0, 2 + 3j, 2 - 3j, -5.0, 0.3 + 0.001j])
    assert st.count_zeros(fun, st.Box(-1, 3, -4, 4)).n == 4
    assert st.count_zeros(fun, st.Box(-6, 3, -4, 4)).n == 5
    assert st.count_zeros(fun, st.Box(0.29, 0.31, 0.0005, 0.0015)).n == 1
    z, m, _ = st.find_zeros(fun, st.Box(-6, 3, -4, 4))
    assert np.all(m == 1)
    assert np.allclose(np.sort_complex(z), np.sort_complex(
        np.array([1.0, 2 + 3j, 2 - 3j, -5.0, 0.3 + 0.001j])), atol=1e-13)
    with pytest.raises(st.ContourError):
        st.count_zeros(fun, st.Box(1.0, 3, -1, 1))  # a zero on the edge


def test_count_zeros_resolves_a_close_pair():
    fun = _poly_fun([1.0 + 1e-7j, 1.0 - 1e-7j, 7.0])
    z, m, _ = st.find_zeros(fun, st.Box(-2, 10, -5, 5))
    assert int(m.sum()) == 3
    assert np.min(np.abs(z - (1 + 1e-7j))) < 1e-9


@pytest.mark.parametrize("inside", [False, True])
def test_count_zeros_double_root_next_to_an_edge(inside):
    # a (near-)double zero 1e-6 from an edge, midway between two initial nodes, turns
    # arg f by ≈ 2π between them: the arg test alone would miss it (count 1 instead of
    # 0 or 2); the Newton-distance test refines there
    r = 5.5 / 32 + (1e-6j if inside else -1e-6j)
    fun = _poly_fun([r, r * (1 + 1e-12)])
    assert st.count_zeros(fun, st.Box(0.0, 1.0, 0.0, 1.0), n_init=32).n == (2 if inside else 0)


def _newton_brute_force(ch, box, n=40):
    xs = np.linspace(box.re_min, box.re_max, n)
    ys = np.linspace(box.im_min, box.im_max, n)
    s = (xs[:, None] + 1j * ys[None, :]).ravel()
    with np.errstate(all="ignore"):
        for _ in range(80):
            f, df, _ = ch.scaled(s)
            step = f / df
            step[~np.isfinite(step)] = 0.0
            s = s - step
        f, df, _ = ch.scaled(s)
        ok = np.isfinite(s) & (np.abs(f / df) < 1e-11 * np.maximum(1, np.abs(s)))
    s = s[ok]
    s = s[(s.real > box.re_min) & (s.real < box.re_max) & (np.abs(s.imag) < box.im_max)]
    out = []
    for z in s:
        if all(abs(z - w) > 1e-7 * max(1, abs(z)) for w in out):
            out.append(z)
    return np.array(out)


@pytest.mark.parametrize(("m0", "Bi", "eps1"), [(0.14, 20.0, 800.0), (0.1, 20.0, 800.0),
                                                (0.14, 5.0, 400.0), (0.14, 5.0, 5e4),
                                                (0.14, 8.0, 2e4)])
def test_argument_principle_equals_brute_force_newton(fr, m0, Bi, eps1):
    # every root of Newton from a dense grid of starts in [-25, 40] x [-40, 40] is in the
    # guaranteed set, and every guaranteed root there is found by some start
    for state in states(fr, m0, Bi):
        ch = st.characteristic_function(state, eps1)
        rs = st.roots_of_characteristic(ch)
        box = st.Box(-25.0, 40.0, -40.0, 40.0)
        brute = _newton_brute_force(ch, box)
        ours = np.array([z for z in rs.roots if box.contains(z)])
        assert len(brute) == len(ours), (state.v_st, brute, ours)
        for z in brute:
            assert np.min(np.abs(ours - z)) < 1e-8 * max(1, abs(z))
        # and the count does not depend on the contour's resolution
        main = rs.boxes[0][0]
        fine = st.count_zeros(ch.scaled, main, n_init=200, max_darg=math.pi / 16, seg_tol=0.01,
                              max_nodes=2_000_000)
        assert fine.n == rs.boxes[0][1]
        assert abs(fine.winding - fine.n) < 0.05


def test_zero_free_radius_bound_holds():
    # |Δ/(leading term) - 1| ≤ the bound on |s| = R, Re s ≥ -c, for a spread of coefficients
    rng = np.random.default_rng(0)
    for _ in range(40):
        Bi, nu = 10 ** rng.uniform(-1, 2), rng.uniform(0, 0.99)
        b1, b2 = 10 ** rng.uniform(-4, 3), rng.choice([-1, 1]) * 10 ** rng.uniform(-5, 3)
        a = 10 ** rng.uniform(0, 5)
        ch = st.CharacteristicFunction(a * b2, 1.0, Bi * nu * a * b1, -Bi * nu, Bi)
        R = ch.zero_free_radius(30.0)
        s = R * np.exp(1j * np.linspace(-np.pi, np.pi, 4001))
        s = s[s.real >= -30.0]
        f, _, _ = ch.scaled(s)
        S, _, _, _ = st.sbar_cbar(s)
        r1 = np.abs(f / (s * s * S) - 1)
        r2 = np.abs(f / ((ch.p0 + s) * s * S) - 1)
        assert np.max(np.minimum(r1, r2)) <= ch._bound_terms(R, 30.0) * (1 + 1e-9) < 1


# --------------------------------------------------------------------------------------
# Roots of (41) for the paper's four cases
# --------------------------------------------------------------------------------------


def test_case1_roots(fr):
    (s,) = states(fr, 0.14, 20.0)
    r = st.leading_roots(s, 800.0, 2)
    # paper: s = -1.02 ± 1.57i, period T = 4; the exact root is -1.0018 ± 1.5711i (the
    # paper's real part is 0.018 off, also with γ = 1.87: -1.0015)
    assert r[0].real == pytest.approx(-1.02, abs=0.02)
    assert r[0].imag == pytest.approx(1.57, abs=0.005)
    assert 2 * math.pi / r[0].imag == pytest.approx(4.0, abs=0.01)
    # paper: at ε1 = 75.45 the root is s1 = -0.57 and for smaller ε1 the motion is
    # overdamped: the complex pair meets the real axis between 75.44 and 75.45
    r = st.leading_roots(s, 75.45, 2)
    assert r[0].real == pytest.approx(-0.57, abs=0.005) and abs(r[0].imag) < 0.01
    r = st.leading_roots(s, 75.44, 2)
    assert np.all(r.imag == 0) and np.all(r.real < 0)


def test_case2_roots(fr):
    s1, s2, s3 = states(fr, 0.1, 20.0)
    # paper notes §8: the regularized state has roots -2.24 and -20.2
    a = st.analyse_state(s1, 800.0)
    assert a.verdict == "stable"
    assert a.leading[0] == pytest.approx(-2.24, abs=0.005)
    assert a.leading[1] == pytest.approx(-20.2, abs=0.05)
    # the real root near -ε1 p_st β2 = -7.84e5 lies in the far box, reached with |s| ~ 1e6
    assert a.roots.far_roots.size >= 1
    assert np.min(np.abs(a.roots.far_roots + 800 * s1.p_st * s1.beta2)) < 0.01 * 7.8e5
    # paper: v_st = 5.26 is unstable with s1 = 2.84 (real)
    a = st.analyse_state(s2, 800.0)
    assert a.verdict == "unstable" and a.s1.imag == 0
    assert a.s1.real == pytest.approx(2.84, abs=0.005)
    assert a.critical.verdict == "always-unstable"
    # paper: v_st = 87.1 is stable with s = -0.93 ± 1.1i
    a = st.analyse_state(s3, 800.0)
    assert a.verdict == "stable"
    assert a.s1.real == pytest.approx(-0.93, abs=0.005)
    assert a.s1.imag == pytest.approx(1.1, abs=0.005)


def test_case3_roots(fr):
    # paper notes §8: -1.73 and -16.3 (paper: -1.7, -16.3)
    (s,) = states(fr, 0.1, 5.0)
    r = st.leading_roots(s, 800.0, 2)
    assert r[0] == pytest.approx(-1.73, abs=0.005)
    assert r[1] == pytest.approx(-16.3, abs=0.05)


def test_case4_roots_errata11(fr):
    # the paper's section 6, case 4: s = -0.12 ± 1.06i (T = 5.94) at ε1 = 400, ±1.29i
    # (T = 4.87) at 586.5, 0.14 ± 1.5i (T = 4.18) at 800
    (s,) = states(fr, 0.14, 5.0)
    a = st.analyse_state(s, 400.0)
    assert a.verdict == "stable"
    assert a.s1 == pytest.approx(-0.12 + 1.06j, abs=0.005)
    assert a.period == pytest.approx(5.94, abs=0.01)
    r = st.leading_roots(s, 586.5, 1)[0]
    assert abs(r.real) < 1e-4 and r.imag == pytest.approx(1.29, abs=0.005)
    assert 2 * math.pi / r.imag == pytest.approx(4.87, abs=0.01)
    a = st.analyse_state(s, 800.0)
    assert a.verdict == "unstable"
    assert a.s1 == pytest.approx(0.14 + 1.50j, abs=0.006)
    assert a.period == pytest.approx(4.18, abs=0.01)


def test_truncated_series_beside_exact(fr):
    # the series (42): coefficients b_m = ε1 p_st c_m + d_(m-1), and its long truncation
    # reproduces the leading roots, the cubic only roughly
    (s,) = states(fr, 0.14, 5.0)
    ch = st.characteristic_function(s, 800.0)
    b = ch.series(12)
    sv = np.array([0.3 + 0.4j, -1.2 + 0.7j])
    assert np.allclose(np.polyval(b[::-1], sv), ch(sv), rtol=1e-9)
    a = st.analyse_state(s, 800.0, poly_orders=(3, 10))
    exact = a.s1
    assert np.min(np.abs(a.poly_roots[10] - exact)) < 1e-6
    assert 1e-3 < np.min(np.abs(a.poly_roots[3] - exact)) < 0.05


# --------------------------------------------------------------------------------------
# Critical ε̃: exact and cubic (45)
# --------------------------------------------------------------------------------------


def test_cubic_coefficients_match_b1b2_minus_b0b3(fr):
    # (45) is b1 b2 - b0 b3 = A a² + B a + C with a = ε1 p_st, from the series (42)
    for m0, Bi in ((0.14, 5.0), (0.14, 8.0), (0.1, 20.0)):
        for s in states(fr, m0, Bi):
            cu = st.cubic_criterion(s)
            for eps1 in (10.0, 586.5, 1e4):
                b = st.characteristic_function(s, eps1).series(3)
                a = eps1 * s.p_st
                lhs = b[1] * b[2] - b[0] * b[3]
                assert lhs == pytest.approx(cu.A * a * a + cu.B * a + cu.C, rel=1e-10,
                                            abs=1e-12 * abs(cu.B * a))


def test_critical_eps1_case4(fr):
    (cr,) = st.critical_eps1(fr, 0.14, 5.0, GAMMA)
    # the paper's section 6: ε̃ = 586.5 with s = ±1.29i, T = 4.87, compared to half a unit
    # of the last printed digit (computed: 586.523, 1.29025, 4.8697)
    assert cr.verdict == "hopf"
    assert cr.eps_tilde == pytest.approx(586.5, abs=0.05)
    assert cr.omega == pytest.approx(1.29, abs=0.005)
    assert cr.period == pytest.approx(4.87, abs=0.005)
    # section 6 quotes ε̃ = 587 from the cubic (45): it is within a few % (here 0.2 %)
    assert cr.cubic.eps_tilde == pytest.approx(587.0, abs=1.0)
    assert abs(cr.relative_difference) < 0.01
    # the second root of (45) claims restabilization above it; the exact Δ never crosses back
    assert cr.cubic.second_root == "restabilization"
    assert len(cr.crossings) == 1
    (s,) = states(fr, 0.14, 5.0)
    assert n_unstable(s, 1.2 * cr.cubic.eps_second) == 2
    # the exact crossing is a true Hopf crossing of the guaranteed root count
    assert n_unstable(s, cr.eps_tilde * (1 - 1e-3)) == 0
    assert n_unstable(s, cr.eps_tilde * (1 + 1e-3)) == 2


def test_bi8_is_not_always_stable(fr):
    # at Bi = 8 the exact ε̃ of (41) is finite, while (45) has no real root (B² < 4AC: the
    # paper's "Bi > 8 is always stable")
    (cr,) = st.critical_eps1(fr, 0.14, 8.0, GAMMA)
    assert cr.verdict == "hopf" and math.isfinite(cr.eps_tilde)
    # ε̃ is a true crossing: the guaranteed root count of (41) goes from 0 to 2 across it
    (s,) = states(fr, 0.14, 8.0)
    assert n_unstable(s, cr.eps_tilde * (1 - 1e-3)) == 0
    assert n_unstable(s, cr.eps_tilde * (1 + 1e-3)) == 2
    assert cr.cubic.second_root == "complex" and math.isinf(cr.cubic.eps_tilde)
    # the cubic's own Hurwitz test fails much later, where b3 turns negative
    assert cr.cubic.hurwitz_reason == "b3 < 0" and cr.cubic.eps_hurwitz > 20 * cr.eps_tilde
    assert n_unstable(s, 2e4) == 2


def _bi_kink(fr, m0=0.14):
    """Bi where the stationary speed of (33) reaches the kink of (43), v_st = v_min/v*.

    Closed form: at w = v_min/v*, (33) F(w)(1 + γ m0 w/Bi) = m0 gives
    Bi = γ m0 w/(m0/F(w) − 1).
    """
    w_k = fr.law.vmin / V_STAR
    return GAMMA * m0 * w_k / (m0 / fr.law.value(fr.law.vmin) - 1), w_k


def test_always_stable_begins_at_the_kink(fr):
    # stability for every ε1 begins where v_st passes v_min/v* and F'(v_st) changes sign
    Bi_k, w_k = _bi_kink(fr)
    # the same point from the stationary states found by root finding in Bi: v_st(Bi) = w_k
    # (measured: equal to the closed form to 4e-16)
    Bi_root = brentq(lambda b: states(fr, 0.14, b)[0].v_st - w_k, 8.0, 9.5, xtol=1e-13)
    assert Bi_root == pytest.approx(Bi_k, rel=1e-12)
    # and there F' of the law changes sign: falling below, rising above
    (lo,) = states(fr, 0.14, Bi_k * (1 - 1e-6))
    (hi,) = states(fr, 0.14, Bi_k * (1 + 1e-6))
    assert lo.F_prime < 0.0 < hi.F_prime and (lo.zone, hi.zone) == ("falling", "rising")
    (below,) = st.critical_eps1(fr, 0.14, Bi_k * (1 - 1e-6), GAMMA)
    (above,) = st.critical_eps1(fr, 0.14, Bi_k * (1 + 1e-6), GAMMA)
    assert below.verdict == "hopf" and 3e4 < below.eps_tilde < 1e5  # finite, large
    assert above.verdict == "always-stable"
    (s,) = states(fr, 0.14, 9.0)
    for eps1 in (1e2, 1e4, 1e6, 1e8):
        assert n_unstable(s, eps1) == 0


def test_sweep_over_Bi(fr):
    sw = st.sweep_Bi(fr, m0=0.14, gamma=GAMMA, Bi_values=np.arange(2.0, 10.01, 1.0))
    d = sw.branch(0)
    assert sw.branches == [0]
    assert np.all(np.diff(d["v_st"]) > 0)  # Fig. 5b: v_st grows with Bi
    ex, cu = d["eps_exact"], d["eps_cubic"]
    assert np.all(np.diff(ex[np.isfinite(ex)]) > 0)  # paper: ε̃ grows with Bi
    i5 = int(np.nonzero(d["Bi"] == 5.0)[0][0])
    assert ex[i5] == pytest.approx(586.5, abs=0.05)  # the paper's section 6, as printed
    assert np.all(np.isinf(ex[d["Bi"] >= 9.0]))
    trans = {t["kind"]: t["Bi"] for t in sw.transitions}
    # the exact "always stable" starts at the kink of (43) (closed form above); the sweep
    # locates it by bisection: measured 1.35e-7 relative
    Bi_k, _ = _bi_kink(fr)
    assert trans["exact"] == pytest.approx(Bi_k, rel=1.3e-6)
    assert 7.5 < trans["cubic"] < 8.0  # the cubic's "always stable" starts before Bi = 8
    assert np.all(np.isinf(cu[d["Bi"] >= 8.0]))
    assert sw.Bi_kink[-1] == pytest.approx(Bi_k, rel=1e-12)  # the same closed form
    # cubic and exact agree to a few % up to Bi = 6
    ok = d["Bi"] <= 6.0
    assert np.all(np.abs(cu[ok] / ex[ok] - 1) < 0.03)


# --------------------------------------------------------------------------------------
# Velocity-driven equation, report, JSON, figures
# --------------------------------------------------------------------------------------


def test_velocity_driven_roots():
    # ν = 0: Δ1 = 0, the roots are -μ_m² with tan μ = Bi/μ, eq. (28)
    Bi = 5.0
    mu = [brentq(lambda m: m * math.sin(m) - Bi * math.cos(m), k * math.pi + 1e-9,
                 k * math.pi + math.pi / 2) for k in range(3)]
    rs = st.velocity_driven_roots(Bi, 0.0, re_min=-60.0)
    assert np.allclose(rs.roots[:3], [-m * m for m in mu], rtol=1e-12)
    # frictional thermo-elastic instability for ν > 1: a real positive root; none for ν < 1
    assert st.velocity_driven_roots(Bi, 1.5).roots[0].real > 0
    assert st.velocity_driven_roots(Bi, 0.9).roots[0].real < 0


def test_report_json_and_table(fr, tmp_path):
    rep = st.stability_report(fr, eps1=800.0, m0=0.1, Bi=20.0, gamma=GAMMA)
    table = st.write_stability(rep, tmp_path)
    data = json.loads((tmp_path / "stability.json").read_text())
    assert data["n_states"] == 3 == len(data["states"])
    s = data["states"][2]
    assert s["verdict"] == "stable"
    re, im = s["leading_roots"][0]
    assert re == pytest.approx(-0.93, abs=0.005) and im == pytest.approx(1.1, abs=0.005)
    assert s["critical"]["eps_tilde"] is None  # inf (always stable) is written as null
    assert s["critical"]["verdict"] == "always-stable"
    assert "roots" in s and s["roots"]["guarantee"].startswith("all ")
    for token in ("87.1", "5.26", "unstable", "cubic (45)"):
        assert token in table


def test_invalid_input(fr):
    with pytest.raises(ParameterError):
        st.stationary_solutions(fr, m0=-0.1, Bi=5.0, gamma=GAMMA)
    with pytest.raises(ParameterError):
        st.stationary_solutions(fr, m0=0.1, Bi=0.0, gamma=GAMMA)
    (s,) = states(fr, 0.14, 5.0)
    with pytest.raises(ParameterError):
        st.analyse_state(s, 0.0)


def test_make_figures(tmp_path):
    from fe_frog.analysis.stability_figures import make_figures

    paths = make_figures(tmp_path, Bi_range=(2.0, 10.0), n_Bi=17)
    for key in ("fig3", "fig4", "fig5a", "fig5b"):
        assert paths[key].suffix == ".png" and paths[key].stat().st_size > 10_000
        assert paths[f"{key}_csv"].is_file()
    rows = paths["fig4_csv"].read_text().splitlines()
    assert rows[0].startswith("Bi,branch,v_st,v_st_SI")
    assert len(rows) > 17
    roots = paths["fig3_roots_csv"].read_text().splitlines()
    assert len(roots) == 1 + 1 + 3 + 1 + 1  # header + the 6 roots of the four cases


def test_scene_entry_points():
    # the CLI's `fe-frog stability` and the run summary call these (fe_frog.cli, fe_frog.run)
    scene_mod = pytest.importorskip("fe_frog.config.scene")
    scene = scene_mod.Scene.default()  # the paper's case 4 at ε1 = 800
    rep = st.report_for_scene(scene)
    (ss,) = rep.states
    assert ss.verdict == "unstable" and not ss.stable
    assert ss.s1 == pytest.approx(0.14 + 1.50j, abs=0.006)  # the paper's section 6
    again = st.analyse_state(ss.state, eps1=400.0, Bi=scene.groups["Bi"])
    assert again.stable
    with pytest.raises(ParameterError):
        st.analyse_state(ss.state, eps1=400.0, Bi=6.0)
