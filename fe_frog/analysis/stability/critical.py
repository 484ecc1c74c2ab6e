"""The characteristic equation (41) of a stationary state and its critical ε̃, eqs. (41)-(45).

* :func:`characteristic_function` -- Δ(s) of eq. (41) for a state and ε1;
  :func:`leading_roots` its roots with the largest real parts, :func:`truncated_roots`
  those of the series (42);
* :func:`cubic_criterion` -- the cubic truncation and the paper's criterion (45), its
  second root and the full Hurwitz test;
* :func:`critical_eps1_of` / :func:`critical_eps1` -- the exact ε̃: Δ is linear in ε1,
  so Δ(iω) = 0 is a root find in ω; the cubic's (45) beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fe_frog.analysis.stability.characteristic import (
    CharacteristicFunction,
    _d1,
    _d2,
    roots_of_characteristic,
)
from fe_frog.analysis.stability.jsonable import _jsonable
from fe_frog.analysis.stability.stationary import StationaryState, stationary_solutions
from fe_frog.analysis.stability.zeros import TWO_PI, _scan_roots_1d
from fe_frog.core.parameters import ParameterError, check_range
from fe_frog.physics.friction import Friction

# ---------------------------------------------------------------------------------------
# The characteristic equation (41) of a state, and its roots
# ---------------------------------------------------------------------------------------


def characteristic_function(state: StationaryState, eps1: float) -> CharacteristicFunction:
    """Δ(s) of eq. (41) for ``state`` at ε1 (paper notes §4: the −F′ p_st ż* term)."""
    eps1 = check_range("eps1", eps1, 0.0, None, lo_open=True)
    if state.zone == "stick":
        raise ParameterError("the state at rest (set-valued friction) has no eq. (41)")
    a = eps1 * state.p_st
    bn = state.Bi * state.nu
    return CharacteristicFunction(a * state.beta2, 1.0, bn * a * state.beta1, -bn, state.Bi)


def _pq(state: StationaryState) -> tuple[CharacteristicFunction, CharacteristicFunction]:
    """Δ = ε1 p_st P(s) + Q(s): P = β2 Δ1 + Bi ν β1 S̄, Q = s (Δ1 − Bi ν S̄)."""
    bn = state.Bi * state.nu
    P = CharacteristicFunction(state.beta2, 0.0, bn * state.beta1, 0.0, state.Bi, name="P")
    Q = CharacteristicFunction(0.0, 1.0, 0.0, -bn, state.Bi, name="Q")
    return P, Q


def truncated_roots(state: StationaryState, eps1: float, order: int = 3) -> np.ndarray:
    """Roots of the series (42) truncated after s^order (order 3: the paper's cubic)."""
    return characteristic_function(state, eps1).truncated_roots(order)


def leading_roots(state: StationaryState, eps1: float, n: int = 4, **kw) -> np.ndarray:
    """The n roots of eq. (41) with the largest real parts, for the FE cross-check.

    The list is complete (see :func:`roots_of_characteristic`, which takes the keyword
    arguments): no root with a larger real part is missing.
    """
    return roots_of_characteristic(characteristic_function(state, eps1), **kw).roots[:n]


@dataclass
class CubicCriterion:
    """The cubic truncation (42) with m = 3 and the criterion (45).

    b_i = a c_i + d_{i−1} with a = ε1 p_st, so b1 b2 − b0 b3 = A a² + B a + C with
    A = c1 c2 − c0 c3, B = c1 d1 + c2 d0 − c0 d2, C = d0 d1 (as in the paper), and
    ε1 = a/p_st = a (1 − ν). C > 0, so at small ε1 the cubic is stable when c0 > 0.

    Attributes:
        A, B, C: the coefficients of (45).
        eps_formula: the paper's (45), (1 − ν)(−B − √(B² − 4AC))/(2A); None when
            B² < 4AC (no real root).
        eps_second: the other root (1 − ν)(−B + √(B² − 4AC))/(2A); None if complex.
        second_root: what the second root means: ``"negative"`` (A < 0: it is < 0,
            spurious), ``"restabilization"`` (A > 0, both > 0: the cubic would be
            stable again above it; spurious, see the note), ``"complex"`` or
            ``"non-positive"`` (both ≤ 0).
        eps_tilde: ε̃ by (45) as the paper uses it: the formula when it is a positive
            real number, inf when (45) has no positive root (the paper's "always
            stable"), 0 when c0 ≤ 0 (b0 ≤ 0: unstable for every ε1).
        omega: the cubic's crossing frequency √(b1/b3) at eps_tilde.
        eps_hurwitz: the smallest ε1 > 0 at which the cubic fails any Hurwitz condition
            (b0, b1, b2, b3 > 0 and b1 b2 > b0 b3). It differs from eps_tilde when a
            b_i changes sign first: for F′ < 0, c3 < 0 and b3 = a c3 + d2 turns
            negative at a = −d2/c3, which (45) ignores.
        hurwitz_reason: which condition fails at eps_hurwitz.
        note: the above in words.
    """

    A: float
    B: float
    C: float
    eps_formula: float | None
    eps_second: float | None
    second_root: str
    eps_tilde: float
    omega: float | None
    eps_hurwitz: float
    hurwitz_reason: str
    note: str

    def to_dict(self) -> dict:  # noqa: D102
        return {k: _jsonable(getattr(self, k)) for k in self.__dataclass_fields__}


def _cubic_cd(state: StationaryState) -> tuple[list[float], list[float]]:
    """c_m and d_m of eq. (42) for m = 0..3."""
    Bi, bn = state.Bi, state.Bi * state.nu
    d = [_d1(m, Bi) - bn * _d2(m) for m in range(4)]
    c = [state.beta2 * _d1(m, Bi) + bn * state.beta1 * _d2(m) for m in range(4)]
    return c, d


def cubic_criterion(state: StationaryState) -> CubicCriterion:
    """The cubic criterion (45) for ``state``, its second root, and the full Hurwitz test."""
    c, d = _cubic_cd(state)
    A = c[1] * c[2] - c[0] * c[3]
    B = c[1] * d[1] + c[2] * d[0] - c[0] * d[2]
    C = d[0] * d[1]
    one_nu = 1.0 - state.nu
    disc = B * B - 4.0 * A * C
    a_f = a_2 = None
    if A != 0.0 and disc >= 0.0:
        sq = math.sqrt(disc)
        a_f, a_2 = (-B - sq) / (2.0 * A), (-B + sq) / (2.0 * A)
    elif A == 0.0 and B != 0.0:
        a_f = -C / B
    eps_formula = None if a_f is None else one_nu * a_f
    eps_second = None if a_2 is None else one_nu * a_2
    if a_f is None:
        second = "complex"
    elif a_2 is None or a_2 < 0 < a_f or a_f < 0 < a_2:
        second = "negative"
    elif a_f > 0 and a_2 > 0:
        second = "restabilization"
    else:
        second = "non-positive"

    def b_of(a: float) -> list[float]:
        return [a * c[0]] + [a * c[m] + d[m - 1] for m in (1, 2, 3)]

    def failing(a: float) -> str:
        b = b_of(a)
        for i in range(4):
            if b[i] <= 0:
                return f"b{i} < 0"
        return "b1 b2 < b0 b3" if b[1] * b[2] - b[0] * b[3] <= 0 else ""

    omega = None
    if c[0] <= 0.0:
        eps_tilde, eps_h, reason = 0.0, 0.0, "b0 < 0"
        note = "c0 ≤ 0: b0 = ε1 p_st c0 ≤ 0, the cubic has a root s ≥ 0 for every ε1"
    else:
        pos = [x for x in (a_f, a_2) if x is not None and x > 0]
        eps_tilde = one_nu * a_f if (a_f is not None and a_f > 0) else math.inf
        if math.isfinite(eps_tilde):
            b = b_of(a_f)
            omega = math.sqrt(b[1] / b[3]) if b[1] > 0 and b[3] > 0 else None
        cands = sorted(pos + [-d[m - 1] / c[m] for m in (1, 2, 3)
                              if c[m] != 0 and -d[m - 1] / c[m] > 0])
        a_h, reason, prev = math.inf, "", 0.0
        for x in [*cands, math.inf]:
            probe = 0.5 * (prev + x) if math.isfinite(x) else 2.0 * prev + 1.0
            why = failing(probe)
            if why:
                a_h, reason = prev, why
                break
            prev = x
        eps_h = one_nu * a_h if math.isfinite(a_h) else math.inf
        parts = []
        if second == "complex":
            parts.append("B² < 4AC: (45) has no real root, b1 b2 > b0 b3 for every ε1 "
                         "(the paper's 'always stable')")
        elif second == "non-positive":
            parts.append("both roots of (45) are ≤ 0: b1 b2 > b0 b3 for every ε1 > 0")
        elif second == "negative":
            parts.append(f"A < 0: the second root {eps_second:.6g} is negative (spurious)")
        else:
            above = failing(1.001 * a_2)
            parts.append(f"A > 0: by (45) stability would return above the second root "
                         f"ε1 = {eps_second:.6g}, which is spurious; "
                         + (f"the cubic itself is unstable there ({above})" if above else
                            "the cubic itself is stable again there"))
        if eps_h < eps_tilde:
            parts.append(f"but the cubic already fails Hurwitz ({reason}) at ε1 = {eps_h:.6g}")
        note = "; ".join(parts)
    return CubicCriterion(A, B, C, eps_formula, eps_second, second, eps_tilde, omega,
                          eps_h, reason, note)


@dataclass
class CriticalEps1:
    """The critical ε̃ of one state: exact (from Δ(iω) = 0) and from the cubic (45).

    Attributes:
        v_st: the state's speed (non-dimensional).
        eps_tilde: the smallest ε1 > 0 at which a root of (41) reaches the imaginary
            axis: 0 if the state is unstable for every ε1 (c0 < 0), inf if it is stable
            for every ε1.
        omega: Im s at the crossing (None for 0/inf).
        period: 2π/ω (None for 0/inf).
        crossings: every (ε1, ω) with Δ(iω) = 0, ω > 0, sorted by ε1.
        verdict: ``"hopf"``, ``"always-stable"``, ``"always-unstable"`` (c0 < 0) or
            ``"fold"`` (c0 = 0: s = 0 is a root for every ε1).
        cubic: the cubic criterion (45).
        omega_range: the interval of ω that was scanned.
        note: exact against cubic, in words.
    """

    v_st: float
    eps_tilde: float
    omega: float | None
    period: float | None
    crossings: list[tuple[float, float]]
    verdict: str
    cubic: CubicCriterion
    omega_range: tuple[float, float]
    note: str = ""

    @property
    def relative_difference(self) -> float | None:
        """(ε̃_cubic − ε̃_exact)/ε̃_exact when both are finite and positive."""
        e, c = self.eps_tilde, self.cubic.eps_tilde
        if 0 < e < math.inf and 0 < c < math.inf:
            return (c - e) / e
        return None

    def to_dict(self) -> dict:  # noqa: D102
        d = {k: _jsonable(getattr(self, k)) for k in self.__dataclass_fields__ if k != "cubic"}
        d["cubic"] = self.cubic.to_dict()
        d["relative_difference"] = _jsonable(self.relative_difference)
        return d


def critical_eps1_of(state: StationaryState, *, n_per_decade: int = 160) -> CriticalEps1:
    """The exact critical ε̃ of ``state`` and the cubic estimate (45).

    Δ = a P(s) + Q(s) with a = ε1 p_st (see :func:`_pq`). On s = iω a root needs
    a = −Q(iω)/P(iω) real and positive, so the crossings are the zeros of
    Im(−Q/P)/|Q/P| with Re(−Q/P) > 0, found on a log grid of ω (sign changes and
    near-tangencies) and refined by Brent's method. ε̃ = min a (1 − ν). A state with
    c0 > 0 is stable for small ε1 (its one root near 0 is −a c0/(Bi(1−ν)) + O(a²) and the
    others are those of Δ1 − Bi ν S̄, stable since ν < 1), so ε̃ is where it first
    loses stability; if c0 < 0 it is unstable for every ε1 > 0.
    """
    if state.zone == "stick":
        raise ParameterError("the state at rest (set-valued friction) has no eq. (41)")
    cub = cubic_criterion(state)
    P, Q = _pq(state)
    one_nu = 1.0 - state.nu
    # frequency range: below the fold scale |c0/P'(0)| and beyond every O(1) scale
    _, dP0, _ = P.scaled(np.array([0j]))
    w_lo = min(1e-4, 1e-3 * abs(state.c0 / dP0[0].real)) if dP0[0] != 0 else 1e-4
    w_lo = max(w_lo, 1e-12)
    ratio = abs(state.beta1 / state.beta2) if state.beta2 != 0 else 1e12
    w_hi = min(max(1e3, 100.0 * (state.Bi * state.nu * (1 + ratio) + state.Bi**2)), 1e10)
    n = int(n_per_decade * math.log10(w_hi / w_lo)) + 2
    om = np.geomspace(w_lo, w_hi, n)

    def h(w):
        s = 1j * np.atleast_1d(np.asarray(w, dtype=float))
        fp, _, Lp = P.scaled(s)
        fq, _, Lq = Q.scaled(s)
        return -(fq / fp) * np.exp(Lq - Lp)

    def sin_phi(w: float) -> float:
        v = h(w)[0]
        return v.imag / abs(v)

    hv = h(om)
    y = hv.imag / np.abs(hv)
    crossings = []
    if state.c0 > 0:
        for w, _m in _scan_roots_1d(sin_phi, om, y, atol=1e-12, near=0.5):
            v = h(w)[0]
            if v.real > 0 and abs(v.imag) <= 1e-8 * abs(v):
                crossings.append((float(v.real * one_nu), float(w)))
        crossings.sort()
    if state.c0 < 0:
        verdict, eps_t, omega = "always-unstable", 0.0, None
    elif state.c0 == 0:  # a fold of (33): Δ(0) = 0 for every ε1
        verdict, eps_t, omega = "fold", 0.0, None
    elif crossings:
        verdict, (eps_t, omega) = "hopf", crossings[0]
    else:
        verdict, eps_t, omega = "always-stable", math.inf, None
    period = TWO_PI / omega if omega else None
    res = CriticalEps1(state.v_st, eps_t, omega, period, crossings, verdict, cub,
                       (float(w_lo), float(w_hi)))
    res.note = _critical_note(res)
    return res


def _critical_note(cr: CriticalEps1) -> str:
    cu = cr.cubic
    if cr.verdict == "always-unstable":
        return "c0 < 0: a real root s > 0 for every ε1 > 0 (exact and cubic agree)"
    if cr.verdict == "fold":
        return "c0 = 0: a fold of (33), s = 0 is a root for every ε1"
    if cr.verdict == "always-stable":
        ex = "exact: no root reaches the imaginary axis for any ε1 (stable for every ε1)"
    else:
        ex = f"exact: ε̃ = {cr.eps_tilde:.6g} at ω = {cr.omega:.6g}"
        if len(cr.crossings) == 1:
            ex += ", the only crossing, so unstable for every ε1 > ε̃"
        else:
            ex += f", crossings at ε1 = {', '.join(f'{e:.6g}' for e, _ in cr.crossings)}"
    if math.isinf(cu.eps_tilde):
        cb = "cubic (45): stable for every ε1"
        if math.isfinite(cr.eps_tilde):
            cb += " -- wrong"
    else:
        cb = f"cubic (45): ε̃ = {cu.eps_tilde:.6g}"
        if 0 < cr.eps_tilde < math.inf:
            cb += f" ({100 * (cu.eps_tilde - cr.eps_tilde) / cr.eps_tilde:+.2f}% vs exact)"
        else:
            cb += " -- wrong: the exact Δ has no crossing"
    if cu.second_root == "restabilization" and len(cr.crossings) <= 1:
        cb += f"; its second root {cu.eps_second:.6g} is spurious (no exact crossing back)"
    return f"{ex}; {cb}"


def critical_eps1(friction: Friction, m0: float, Bi: float, gamma: float) -> list[CriticalEps1]:
    """The critical ε̃ (exact and cubic) of every stationary state, ordered by v_st."""
    return [critical_eps1_of(s) for s in stationary_solutions(friction, m0=m0, Bi=Bi,
                                                              gamma=gamma)
            if s.zone != "stick"]
