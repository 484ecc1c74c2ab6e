"""Stationary sliding states and their linear stability, section 5: eqs. (32)-(45).

Everything here is non-dimensional unless a name ends in ``_SI``:

* :func:`stationary_solutions` -- all roots v_st of eq. (33) over the whole speed range,
  including the regularization zone of (44) and the kinks of the friction law;
* :class:`CharacteristicFunction` -- Δ(s) of eq. (41) (and the other functions of the
  same shape), evaluated with scaled hyperbolic functions so that it neither overflows
  nor cancels from s ≈ 0 to |s| ~ 10⁶;
* :func:`count_zeros` / :func:`find_zeros` -- zeros in a box of the complex plane with
  a guarantee: an argument-principle count on an adaptive contour, then location by
  recursive subdivision and Newton polishing;
* :func:`analyse_state` / :func:`leading_roots` -- the roots of (41) for one state and
  one ε1, the verdict and the expected period 2π/Im s1, with the roots of the
  truncated series (42) beside them;
* :func:`critical_eps1` -- the critical ε̃: exact (Δ is linear in ε1, so Δ(iω) = 0 is a
  root find in ω) and from the cubic truncation, eq. (45);
* :func:`sweep_Bi` -- ε̃, the period at the boundary and v_st against Bi (Figs. 4, 5);
* :func:`stability_report` (:func:`stability_report_for` a parameter set,
  :func:`report_for_scene` a scene), :func:`format_table`, :func:`write_stability` --
  the ``fe-frog stability`` output;
* :func:`velocity_driven_roots` -- zeros of Δ1 − Bi ν S̄ (prescribed constant speed).

The region searched for roots of (41) is the box [−c, R] × [−R, R] where R is an
a-priori bound: no zero of Δ with Re s ≥ −c has |s| ≥ R (see
:meth:`CharacteristicFunction.zero_free_radius`). So every root with Re s ≥ −c is found,
and the stability verdict does not depend on a guessed search window. States in the
regularization zone of (44) have ε1 p_st β2 ~ 10⁶ and a real root near −ε1 p_st β2;
a second box around it is searched too.

This module imports neither DOLFINx nor MPI; it writes files only when asked to.
"""

from __future__ import annotations

import itertools
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from fe_frog.core.parameters import ParameterError, Parameters, check_range
from fe_frog.physics.friction import Friction

__all__ = [
    "BiSweep",
    "Box",
    "CharacteristicFunction",
    "ContourCount",
    "ContourError",
    "CriticalEps1",
    "CubicCriterion",
    "RootFindingError",
    "RootSet",
    "StabilityReport",
    "StateStability",
    "StationaryState",
    "analyse_state",
    "characteristic_function",
    "count_zeros",
    "critical_eps1",
    "critical_eps1_of",
    "cubic_criterion",
    "find_zeros",
    "format_table",
    "leading_roots",
    "report_for_scene",
    "roots_of_characteristic",
    "sbar_cbar",
    "stability_report",
    "stability_report_for",
    "stationary_solutions",
    "sweep_Bi",
    "truncated_roots",
    "velocity_driven_characteristic",
    "velocity_driven_roots",
    "write_stability",
]

TWO_PI = 2.0 * math.pi

# ---------------------------------------------------------------------------------------
# S̄(s) = sinh(√s)/√s and C̄(s) = cosh(√s), eq. (23): entire functions of s
# ---------------------------------------------------------------------------------------

#: |s| up to which the Taylor series is used (beyond it the closed form does not cancel).
SERIES_RADIUS = 4.0
_N_SERIES = 26  # 4^26 / 52! ~ 1e-52: the truncation is far below rounding
_INV_FACT_EVEN = np.array([1.0 / math.factorial(2 * k) for k in range(_N_SERIES)])
_INV_FACT_ODD = np.array([1.0 / math.factorial(2 * k + 1) for k in range(_N_SERIES)])
_DS_COEF = np.array([(k + 1) / math.factorial(2 * k + 3) for k in range(_N_SERIES - 1)])


def _horner(c: np.ndarray, x: np.ndarray) -> np.ndarray:
    out = np.full_like(x, c[-1])
    for ck in c[-2::-1]:
        out = out * x + ck
    return out


def sbar_cbar(s) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Scaled S̄(s), C̄(s), dS̄/ds and the log-scale, eq. (23).

    The true values are ``S̄ = S * exp(L)``, ``C̄ = C * exp(L)``, ``S̄' = dS * exp(L)``
    (and C̄' = S̄/2). For |s| ≤ :data:`SERIES_RADIUS` the Taylor series
    C̄ = Σ sᵏ/(2k)!, S̄ = Σ sᵏ/(2k+1)! is summed and L = 0; beyond it,
    L = Re √s and exp(±√s − L) never overflows. A positive real factor changes
    neither the zeros nor the argument of a function built from these.

    Args:
        s: complex array (any shape).

    Returns:
        (S, C, dS, L) with the shape of ``s``.
    """
    s = np.asarray(s, dtype=complex)
    S = np.empty_like(s)
    C = np.empty_like(s)
    dS = np.empty_like(s)
    L = np.zeros(s.shape)
    small = np.abs(s) <= SERIES_RADIUS
    if np.any(small):
        x = s[small]
        S[small] = _horner(_INV_FACT_ODD, x)
        C[small] = _horner(_INV_FACT_EVEN, x)
        dS[small] = _horner(_DS_COEF, x)
    big = ~small
    if np.any(big):
        x = s[big]
        z = np.sqrt(x)
        re = z.real
        ep = np.exp(1j * z.imag)
        em = np.exp(-2.0 * re - 1j * z.imag)
        c = 0.5 * (ep + em)
        sb = 0.5 * (ep - em) / z
        C[big] = c
        S[big] = sb
        dS[big] = (c - sb) / (2.0 * x)
        L[big] = re
    return S, C, dS, L


# ---------------------------------------------------------------------------------------
# Characteristic functions Δ(s) = (p0 + p1 s) Δ1(s) + (q0 + q1 s) S̄(s)
# ---------------------------------------------------------------------------------------


def _d1(m: int, Bi: float) -> float:
    """d_m^(1) = (2m + Bi)/(2m)!, the series coefficients of Δ1, eq. (42)."""
    return (2 * m + Bi) / math.factorial(2 * m)


def _d2(m: int) -> float:
    """d_m^(2) = 1/(2m + 1)!, the series coefficients of S̄, eq. (42)."""
    return 1.0 / math.factorial(2 * m + 1)


@dataclass(frozen=True)
class CharacteristicFunction:
    """Δ(s) = (p0 + p1 s) Δ1(s) + (q0 + q1 s) S̄(s), with Δ1 = s S̄ + Bi C̄, eq. (23).

    Eq. (41) is ``p0 = ε1 p_st β2, p1 = 1, q0 = Bi ν ε1 p_st β1, q1 = −Bi ν``. The
    velocity-driven equation Δ1 − Bi ν S̄ = 0 is ``p0 = 1, p1 = 0, q0 = −Bi ν, q1 = 0``.
    Δ is entire in s (S̄ and C̄ are even in √s), real on the real axis, and
    Δ(s̄) = conj Δ(s).
    """

    p0: float
    p1: float
    q0: float
    q1: float
    Bi: float
    name: str = "Δ"

    def __post_init__(self) -> None:
        for k in ("p0", "p1", "q0", "q1", "Bi"):
            v = getattr(self, k)
            if not math.isfinite(v):
                raise ParameterError(f"characteristic function coefficient {k} = {v!r}")
        if self.p1 not in (0.0, 1.0):
            raise ParameterError("p1 must be 0 or 1 (scale the coefficients)")

    def scaled(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (Δ̂, Δ̂', L) with Δ = Δ̂ e^L and Δ' = Δ̂' e^L, for a complex array s."""
        s = np.asarray(s, dtype=complex)
        S, C, dS, L = sbar_cbar(s)
        d1 = s * S + self.Bi * C
        dd1 = S + s * dS + 0.5 * self.Bi * S
        a = self.p0 + self.p1 * s
        b = self.q0 + self.q1 * s
        f = a * d1 + b * S
        df = self.p1 * d1 + a * dd1 + self.q1 * S + b * dS
        return f, df, L

    def __call__(self, s):
        """Δ(s) itself (overflows to inf only where |Δ| exceeds the float range)."""
        f, _, L = self.scaled(s)
        return f * np.exp(L)

    def log_abs(self, s) -> np.ndarray:
        """log|Δ(s)|, finite wherever Δ ≠ 0, for any |s| (no overflow)."""
        f, _, L = self.scaled(s)
        with np.errstate(divide="ignore"):
            return np.log(np.abs(f)) + L

    def series(self, order: int) -> np.ndarray:
        """Coefficients b_0..b_order of Δ(s) = Σ b_m s^m, eq. (42)."""
        b = np.empty(order + 1)
        for m in range(order + 1):
            v = self.p0 * _d1(m, self.Bi) + self.q0 * _d2(m)
            if m >= 1:
                v += self.p1 * _d1(m - 1, self.Bi) + self.q1 * _d2(m - 1)
            b[m] = v
        return b

    def truncated_roots(self, order: int) -> np.ndarray:
        """Roots of the series (42) truncated after s^order, sorted by decreasing Re."""
        b = self.series(order)
        nz = np.nonzero(b)[0]
        if nz.size == 0 or nz[-1] == 0:
            return np.zeros(0, dtype=complex)
        r = np.roots(b[: nz[-1] + 1][::-1]).astype(complex)
        return _sort_roots(r)

    def _bound_terms(self, rho: float, c: float) -> float:
        """An upper bound of |Δ/(leading term) − 1| on {|s| = rho, Re s ≥ −c}."""
        Bi = self.Bi
        x = math.sqrt(max(rho - c, 0.0) / 2.0)  # Re √s ≥ x there
        if x <= 0.0:
            return math.inf
        K = 1.0 / math.tanh(x)  # |coth √s| ≤ coth(Re √s)
        rz = math.sqrt(rho)
        base = Bi * K / rz
        p0, q0, q1 = abs(self.p0), abs(self.q0), abs(self.q1)
        if self.p1 == 0.0:  # Δ = p0 s S̄ (1 + Bi coth/√s + (q0 + q1 s)/(p0 s))
            return base + q0 / (p0 * rho) + q1 / p0
        # Δ = s² S̄ (1 + p0/s)(1 + Bi coth/√s) + (q0 + q1 s) S̄
        t1 = base + p0 / rho + p0 * base / rho + q0 / rho**2 + q1 / rho
        # Δ = (p0 + s) s S̄ (1 + Bi coth/√s + (q0 + q1 s)/((p0 + s) s))
        dist = rho - p0
        if self.p0 > c:
            dist = max(dist, self.p0 - c)  # |p0 + s| ≥ Re(p0 + s) ≥ p0 − c
        t2 = base + (q0 + q1 * rho) / (dist * rho) if dist > 0.0 else math.inf
        return min(t1, t2)

    def zero_free_radius(self, c: float, *, margin: float = 0.8) -> float:
        """Radius R such that Δ has no zero with |s| ≥ R and Re s ≥ −c.

        Outside |s| = R the bound of :meth:`_bound_terms` is below ``margin`` < 1, so Δ
        differs from a zero-free leading term by less than itself. Each bound is
        decreasing in |s|, so R is found by bisection.
        """
        if self.p1 == 0.0 and (self.p0 == 0.0 or abs(self.q1) >= 0.5 * margin * abs(self.p0)):
            raise RootFindingError("no zero-free radius: with p1 = 0 it needs |q1| < |p0|/2")
        lo = max(2.0 * c, 8.0)
        if self._bound_terms(lo, c) <= margin:
            return lo
        hi = lo
        while self._bound_terms(hi, c) > margin:
            hi *= 2.0
            if hi > 1e15:
                raise RootFindingError("no zero-free radius below 1e15")
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            if self._bound_terms(mid, c) > margin:
                lo = mid
            else:
                hi = mid
            if hi / lo < 1.001:
                break
        return hi

    def describe(self) -> dict:
        """The coefficients, for JSON."""
        return {"name": self.name, "p0": self.p0, "p1": self.p1, "q0": self.q0,
                "q1": self.q1, "Bi": self.Bi}


def velocity_driven_characteristic(Bi: float, nu: float) -> CharacteristicFunction:
    """Δ_v(s) = Δ1(s) − Bi ν S̄(s): the motion at a prescribed constant speed.

    Its zeros are the roots of the linearised problem with ż* = 0; for ν > 1 there is
    a positive real root (frictional thermo-elastic instability, section 5).
    """
    Bi = check_range("Bi", Bi, 0.0, None, lo_open=True)
    nu = check_range("nu", nu, 0.0, None)
    return CharacteristicFunction(1.0, 0.0, -Bi * nu, 0.0, Bi, name="Δ1 − Bi ν S̄")


# ---------------------------------------------------------------------------------------
# Zeros in a box: argument principle on an adaptive contour, subdivision, Newton
# ---------------------------------------------------------------------------------------


class RootFindingError(RuntimeError):
    """The zeros could not be counted or located to the stated guarantee."""


class ContourError(RootFindingError):
    """The contour passes through (or too close to) a zero; move the contour."""


ScaledFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Box:
    """The closed rectangle re_min ≤ Re s ≤ re_max, im_min ≤ Im s ≤ im_max."""

    re_min: float
    re_max: float
    im_min: float
    im_max: float

    def __post_init__(self) -> None:
        if not (self.re_max > self.re_min and self.im_max > self.im_min):
            raise ParameterError(f"empty box {self}")

    @property
    def width(self) -> float:  # noqa: D102
        return self.re_max - self.re_min

    @property
    def height(self) -> float:  # noqa: D102
        return self.im_max - self.im_min

    @property
    def center(self) -> complex:  # noqa: D102
        return complex(0.5 * (self.re_min + self.re_max), 0.5 * (self.im_min + self.im_max))

    def contains(self, s: complex, tol: float = 0.0) -> bool:
        """Whether s lies in the box grown by ``tol``."""
        return (
            self.re_min - tol <= s.real <= self.re_max + tol
            and self.im_min - tol <= s.imag <= self.im_max + tol
        )

    def split(self, frac: float) -> tuple[Box, Box]:
        """Two boxes, cutting the longer side at ``frac`` of its length."""
        if self.width >= self.height:
            x = self.re_min + frac * self.width
            return (Box(self.re_min, x, self.im_min, self.im_max),
                    Box(x, self.re_max, self.im_min, self.im_max))
        y = self.im_min + frac * self.height
        return (Box(self.re_min, self.re_max, self.im_min, y),
                Box(self.re_min, self.re_max, y, self.im_max))

    def as_list(self) -> list[float]:
        """[re_min, re_max, im_min, im_max]."""
        return [self.re_min, self.re_max, self.im_min, self.im_max]


@dataclass
class ContourCount:
    """Result of :func:`count_zeros`.

    Attributes:
        box: the box whose boundary was traced (counter-clockwise).
        n: the number of zeros inside, with multiplicity.
        winding: (1/2πi)∮Δ'/Δ ds by the trapezoidal rule on the final nodes; it is
            an independent estimate of n and is checked to be within 0.25 of it.
        n_nodes: the number of contour nodes after refinement.
        max_darg: the largest change of arg Δ between consecutive nodes.
    """

    box: Box
    n: int
    winding: float
    n_nodes: int
    max_darg: float
    nodes: np.ndarray = field(repr=False)
    g: np.ndarray = field(repr=False)

    def moments(self, k_max: int, center: complex, scale: float) -> np.ndarray:
        """(1/2πi)∮((s − center)/scale)^k Δ'/Δ ds for k = 0..k_max (power sums of zeros)."""
        s, g = self.nodes, self.g
        ds = np.diff(s)
        w = (s - center) / scale
        out = np.empty(k_max + 1, dtype=complex)
        for k in range(k_max + 1):
            h = w**k * g
            out[k] = np.sum(ds * 0.5 * (h[1:] + h[:-1])) / (2j * math.pi)
        return out


def count_zeros(
    fun: ScaledFunction,
    box: Box,
    *,
    max_darg: float = math.pi / 4,
    seg_tol: float = 0.05,
    n_init: int = 32,
    max_nodes: int = 400_000,
) -> ContourCount:
    """Count the zeros of an analytic function in ``box`` by the argument principle.

    The boundary is refined adaptively until, on every segment, (i) the change of
    arg f is below ``max_darg``, (ii) the trapezoidal integral of f'/f agrees with the
    change of log f to within ``seg_tol``, and (iii) the segment is shorter than the
    Newton distance |f/f'| at its nodes (a cluster of zeros next to a segment can turn
    arg f by a multiple of 2π between two nodes; (iii) forces nodes closer than the
    cluster's distance). The total winding number from the arg increments is an
    integer by construction; the trapezoidal winding is an independent estimate and
    must lie within 0.25 of it.

    Args:
        fun: s ↦ (f̂, f̂', L), f = f̂ e^L (see :meth:`CharacteristicFunction.scaled`).
        box: the rectangle.
        max_darg: the bound on the change of arg f between neighbouring nodes.
        seg_tol: per-segment tolerance of the trapezoidal check.
        n_init: initial nodes per edge.
        max_nodes: refinement limit.

    Raises:
        ContourError: f vanishes on (or numerically at) the contour.
        RootFindingError: the refinement did not converge within ``max_nodes``.
    """
    c = [complex(box.re_min, box.im_min), complex(box.re_max, box.im_min),
         complex(box.re_max, box.im_max), complex(box.re_min, box.im_max)]
    t = np.linspace(0.0, 1.0, n_init, endpoint=False)
    s = np.concatenate([c[k] + (c[(k + 1) % 4] - c[k]) * t for k in range(4)] + [np.array([c[0]])])
    f, df, L = fun(s)
    scale = max(box.width, box.height)
    while True:
        with np.errstate(divide="ignore", invalid="ignore"):
            g = df / f
            logf = np.log(np.abs(f)) + L
        bad_node = ~(np.isfinite(g) & np.isfinite(logf) & (f != 0))
        if np.any(bad_node):
            raise ContourError(f"f = 0 or non-finite on the boundary of {box}")
        ds = np.diff(s)
        darg = np.angle(f[1:] / f[:-1])
        trap = ds * 0.5 * (g[1:] + g[:-1])
        dlog = np.diff(logf)
        newton = 1.0 / np.abs(g)  # |f/f'|: a zero may lie about this far from a node
        bad = (
            (np.abs(darg) > max_darg)
            | (np.abs(trap.imag - darg) > seg_tol)
            | (np.abs(trap.real - dlog) > seg_tol)
            | (np.minimum(newton[1:], newton[:-1]) < np.abs(ds))
        )
        if not np.any(bad):
            break
        idx = np.nonzero(bad)[0]
        if np.min(np.abs(ds[idx])) < 1e-13 * (scale + np.max(np.abs(s[idx]))):
            raise ContourError(f"a zero lies on or next to the boundary of {box}")
        if s.size + idx.size > max_nodes:
            raise RootFindingError(f"contour of {box} needs more than {max_nodes} nodes")
        mid = 0.5 * (s[idx] + s[idx + 1])
        fm, dfm, Lm = fun(mid)
        s = np.insert(s, idx + 1, mid)
        f = np.insert(f, idx + 1, fm)
        df = np.insert(df, idx + 1, dfm)
        L = np.insert(L, idx + 1, Lm)
    n_arg = float(np.sum(darg)) / TWO_PI
    n = round(n_arg)
    wind = float(np.sum(trap).imag) / TWO_PI
    if abs(n_arg - n) > 1e-6 or abs(wind - n) > 0.25:
        raise RootFindingError(
            f"winding number on {box} is not an integer: arg sum {n_arg:.6f}, "
            f"trapezoid {wind:.6f}"
        )
    if n < 0:
        raise RootFindingError(f"negative winding number {n} on {box}: f has poles?")
    return ContourCount(box, n, wind, int(s.size), float(np.max(np.abs(darg))), s, g)


def _newton(fun: ScaledFunction, s0: complex, *, mult: int = 1, maxit: int = 80,
            rtol: float = 4e-15) -> tuple[complex, bool]:
    """Newton's method (step × multiplicity) from s0; return (root, converged)."""
    s = complex(s0)
    last = math.inf
    for _ in range(maxit):
        f, df, _ = fun(np.array([s]))
        f, df = complex(f[0]), complex(df[0])
        if f == 0:
            return s, True
        if df == 0 or not (math.isfinite(abs(f)) and math.isfinite(abs(df))):
            return s, False
        step = mult * f / df
        s -= step
        a = abs(step)
        if a <= rtol * max(1.0, abs(s)):
            return s, True
        if a >= last and a <= 1e-8 * max(1.0, abs(s)):  # rounding floor reached
            return s, True
        last = a
    return s, False


def _roots_from_moments(cc: ContourCount) -> np.ndarray:
    """Estimates of the n zeros inside cc.box from the contour power sums (Newton's identities)."""
    n = cc.n
    center = cc.box.center
    scale = 0.5 * math.hypot(cc.box.width, cc.box.height)
    p = cc.moments(n, center, scale)
    e = np.zeros(n + 1, dtype=complex)
    e[0] = 1.0
    for k in range(1, n + 1):
        acc = 0.0
        for i in range(1, k + 1):
            acc += (-1) ** (i - 1) * e[k - i] * p[i]
        e[k] = acc / k
    coef = np.array([(-1) ** k * e[k] for k in range(n + 1)])
    return center + scale * np.roots(coef)


_SPLITS = (0.5 + 0.0371, 0.5 - 0.0629, 0.5 + 0.1137, 0.5 - 0.1571)


def find_zeros(
    fun: ScaledFunction,
    box: Box,
    *,
    count: ContourCount | None = None,
    max_depth: int = 80,
    **contour_kw,
) -> tuple[np.ndarray, np.ndarray, list[ContourCount]]:
    """Locate all zeros in ``box``: count, subdivide until ≤ 3 per box, then moments + Newton.

    A box with n ≤ 3 zeros gets estimates from the contour power sums, polished by
    Newton's method; they are accepted only if each converged, they are distinct and
    they lie in the box. Otherwise the box is cut in two (the cut is moved if it passes
    through a zero, i.e. the counts of the halves do not add up).

    Returns:
        (zeros, multiplicities, the leaf contour counts). The multiplicities add up to
        the count of ``box``; a multiplicity > 1 is reported only for a cluster that
        is still unresolved at a box size of 1e-9 of the original box.

    Raises:
        RootFindingError: the zeros could not be located to match the count.
    """
    top = count if count is not None else count_zeros(fun, box, **contour_kw)
    size0 = max(box.width, box.height)
    found: list[complex] = []
    mults: list[int] = []
    leaves: list[ContourCount] = []
    stack = [(top, 0)]
    while stack:
        cc, depth = stack.pop()
        if cc.n == 0:
            continue
        b = cc.box
        tol_in = 1e-9 * max(b.width, b.height) + 1e-14 * abs(b.center)
        if cc.n <= 3:
            est = _roots_from_moments(cc)
            pol = [_newton(fun, e) for e in est]
            ok = all(conv for _, conv in pol) and all(b.contains(r, tol_in) for r, _ in pol)
            rs = [r for r, _ in pol]
            if ok and cc.n > 1:
                d = min(abs(rs[i] - rs[j]) for i in range(len(rs)) for j in range(i))
                ok = d > 1e-10 * max(1.0, max(abs(r) for r in rs))
            if ok:
                found.extend(rs)
                mults.extend([1] * cc.n)
                leaves.append(cc)
                continue
        if max(b.width, b.height) < 1e-9 * size0 or depth >= max_depth:
            r, _ = _newton(fun, complex(np.mean(_roots_from_moments(cc))), mult=cc.n)
            found.append(r)
            mults.append(cc.n)
            leaves.append(cc)
            continue
        for frac in _SPLITS:
            b1, b2 = b.split(frac)
            try:
                c1 = count_zeros(fun, b1, **contour_kw)
                c2 = count_zeros(fun, b2, **contour_kw)
            except ContourError:
                continue
            if c1.n + c2.n == cc.n:
                stack.append((c1, depth + 1))
                stack.append((c2, depth + 1))
                break
        else:
            raise RootFindingError(f"could not subdivide {b} consistently")
    z = np.array(found, dtype=complex)
    m = np.array(mults, dtype=int)
    if int(m.sum()) != top.n:
        raise RootFindingError(f"located {int(m.sum())} zeros, counted {top.n} in {box}")
    for i in range(z.size):  # a zero found from two boxes would hide a missed one
        for j in range(i):
            if abs(z[i] - z[j]) <= 1e-10 * max(1.0, abs(z[i])):
                raise RootFindingError(f"zero {z[i]} located twice in {box}")
    order = np.lexsort((-np.abs(z.imag), -z.real))
    return z[order], m[order], leaves


def _sort_roots(r: np.ndarray) -> np.ndarray:
    """Sort by decreasing Re; a conjugate pair with + Im first."""
    r = np.asarray(r, dtype=complex)
    rr = np.round(r.real, 12)
    order = np.lexsort((-r.imag, -rr))
    return r[order]


def _symmetrize(z: np.ndarray, m: np.ndarray, tol: float = 1e-9):
    """Make the zeros of a real function exactly conjugate-symmetric (and real ones real)."""
    z = z.copy()
    for i in range(z.size):
        if abs(z[i].imag) <= tol * max(1.0, abs(z[i])):
            continue
        j = int(np.argmin(np.abs(z - np.conj(z[i]))))
        if j != i and abs(z[j] - np.conj(z[i])) <= 1e-6 * max(1.0, abs(z[i])):
            re = 0.5 * (z[i].real + z[j].real)
            im = 0.5 * (abs(z[i].imag) + abs(z[j].imag))
            z[i] = complex(re, math.copysign(im, z[i].imag))
            z[j] = complex(re, -math.copysign(im, z[i].imag))
    # a zero with |Im| below tol of a real function is real (its twin would be nearby)
    realish = np.abs(z.imag) <= tol * np.maximum(1.0, np.abs(z))
    z[realish] = z[realish].real
    order = np.lexsort((-z.imag, -np.round(z.real, 12)))
    return z[order], m[order]


@dataclass
class RootSet:
    """Zeros of a characteristic function in a stated region, with the guarantee.

    Attributes:
        roots: the zeros in the main box, sorted by decreasing Re (conjugates adjacent).
        multiplicities: multiplicity of each (1 unless an unresolved cluster).
        re_min: left edge −c of the main box.
        radius: the zero-free radius R: no zero with Re s ≥ re_min has |s| ≥ R.
        boxes: every box searched, with its argument-principle count.
        far_roots: zeros in the box around the far-left real root (regularized states).
        guarantee: the statement the result satisfies, in words.
        n_evaluations: total contour nodes used.
        seconds: wall time.
    """

    roots: np.ndarray
    multiplicities: np.ndarray
    re_min: float
    radius: float
    boxes: list[tuple[Box, int]]
    far_roots: np.ndarray
    guarantee: str
    n_evaluations: int
    seconds: float

    @property
    def count(self) -> int:
        """Number of zeros with Re s ≥ re_min (with multiplicity)."""
        return int(self.multiplicities.sum())

    def to_dict(self) -> dict:
        """JSON-ready form (complex as [re, im])."""
        return {
            "roots": _cplx(self.roots),
            "multiplicities": self.multiplicities.tolist(),
            "re_min": self.re_min,
            "radius": self.radius,
            "boxes": [{"box": b.as_list(), "count": n} for b, n in self.boxes],
            "far_roots": _cplx(self.far_roots),
            "guarantee": self.guarantee,
            "n_evaluations": self.n_evaluations,
            "seconds": self.seconds,
        }


def _pick_left_edge(char: CharacteristicFunction, c: float) -> float:
    """Move the left edge within [c, 1.25c] to where |Δ| on the real axis is largest."""
    x = -np.linspace(c, 1.25 * c, 97)
    la = char.log_abs(x + 0j)
    return float(-x[int(np.argmax(la))])


def roots_of_characteristic(
    char: CharacteristicFunction,
    *,
    re_min: float = -30.0,
    im_min: float = 20.0,
    far: bool = True,
) -> RootSet:
    """All zeros of ``char`` with Re s ≥ re_min (about; the edge is moved off the zeros).

    The main box is [−c, R] × [−R, R] with R = :meth:`~CharacteristicFunction.zero_free_radius`
    (at least ``im_min``, and at least 2c), so it holds every zero with Re s ≥ −c. It is
    counted as a whole and, when R is large, the inner box [−c, im_min] × [−im_min, im_min]
    and the three rectangles around it are counted and searched separately. When
    ``far`` and p0 ≫ c (regularized states, p0 = ε1 p_st β2 ~ 10⁶), the box of
    half-width π√p0 around −p0 is searched too (it holds the mechanical root).
    """
    t0 = time.perf_counter()
    if re_min >= 0:
        raise ParameterError(f"re_min = {re_min!r} must be negative")
    c = _pick_left_edge(char, -re_min)
    fun = char.scaled
    last_err: Exception | None = None
    for attempt in range(4):
        try:
            R = max(char.zero_free_radius(c), float(im_min), 2.0 * c)
            main = Box(-c, R, -R, R)
            top = count_zeros(fun, main)
            boxes: list[tuple[Box, int]] = [(main, top.n)]
            nev = top.n_nodes
            H = float(im_min) * (1.0 + 0.0137 * attempt)
            if R > 4.0 * H:
                inner = Box(-c, H, -H, H)
                parts = [inner, Box(-c, R, H, R), Box(-c, R, -R, -H), Box(H, R, -H, H)]
                counts = [count_zeros(fun, b) for b in parts]
                nev += sum(k.n_nodes for k in counts)
                if sum(k.n for k in counts) != top.n:
                    raise RootFindingError(
                        f"counts of the sub-boxes {[k.n for k in counts]} do not add up "
                        f"to {top.n}"
                    )
                boxes += [(k.box, k.n) for k in counts]
            else:
                counts = [top]
            zs, ms = [], []
            for k in counts:
                z, m, leaves = find_zeros(fun, k.box, count=k)
                zs.append(z)
                ms.append(m)
                nev += sum(lf.n_nodes for lf in leaves)
            break
        except RootFindingError as err:  # a zero on a contour: move the edges and retry
            last_err = err
            c *= 1.0 + 0.037 * (attempt + 1)
    else:
        raise RootFindingError(f"no consistent contour after 4 tries: {last_err}")
    z, m = _symmetrize(np.concatenate(zs), np.concatenate(ms))
    far_roots = np.zeros(0, dtype=complex)
    far_txt = ""
    if far and char.p1 == 1.0 and char.p0 > 50.0 * c:
        w = min(math.pi * math.sqrt(char.p0), 0.25 * char.p0)
        fb = None
        for shift in (0.0, 0.1, -0.17, 0.23):
            try:
                fb = Box(-char.p0 - w * (1 + shift), -char.p0 + w * (1 - shift), -w, w)
                fc = count_zeros(fun, fb)
                fz, fm, leaves = find_zeros(fun, fb, count=fc)
                break
            except RootFindingError:
                fb = None
        if fb is not None:
            far_roots, _ = _symmetrize(fz, fm)
            boxes.append((fb, fc.n))
            nev += fc.n_nodes + sum(lf.n_nodes for lf in leaves)
            far_txt = (f"; and all {fc.n} zeros in the far box "
                       f"[{fb.re_min:.6g}, {fb.re_max:.6g}] × [{-w:.6g}, {w:.6g}]")
        else:
            far_txt = f"; the far box around s = {-char.p0:.6g} could not be searched"
    guarantee = (
        f"all {int(m.sum())} zeros with Re s ≥ {-c:.6g} (none has |s| ≥ {R:.6g} there, "
        f"by the a-priori bound), counted by the argument principle on "
        f"[{-c:.6g}, {R:.6g}] × [{-R:.6g}, {R:.6g}]{far_txt}"
    )
    return RootSet(z, m, -c, R, boxes, far_roots, guarantee, nev, time.perf_counter() - t0)


def velocity_driven_roots(Bi: float, nu: float, *, re_min: float = -30.0,
                          im_min: float = 20.0) -> RootSet:
    """Zeros of Δ1(s) − Bi ν S̄(s) with Re s ≥ re_min (unstable for ν > 1)."""
    return roots_of_characteristic(velocity_driven_characteristic(Bi, nu), re_min=re_min,
                                   im_min=im_min, far=False)


# ---------------------------------------------------------------------------------------
# Real roots of a piecewise-smooth function on a grid
# ---------------------------------------------------------------------------------------


def _scan_roots_1d(
    fun: Callable[[float], float],
    x: np.ndarray,
    y: np.ndarray,
    *,
    atol: float,
    dfun: Callable[[float], float] | None = None,
    near: float = math.inf,
) -> list[tuple[float, int]]:
    """All roots of a smooth function on [x[0], x[-1]] from samples y = fun(x).

    Sign changes are refined by Brent's method. A local minimum of |y| without a sign
    change (two close roots, or a tangency) is refined by locating the extremum (root
    of ``dfun`` if it changes sign, else bounded minimization): if the extremum changes
    sign there are two roots, if it is within ``atol`` of zero a double root. Only
    minima with |y| ≤ ``near`` are examined.
    """
    roots: list[tuple[float, int]] = []
    n = x.size
    sg = np.sign(y)
    for i in np.nonzero(y == 0.0)[0]:
        roots.append((float(x[i]), 1))
    for i in np.nonzero(sg[:-1] * sg[1:] < 0)[0]:
        r = brentq(fun, x[i], x[i + 1], xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=200)
        roots.append((float(r), 1))
    ay = np.abs(y)
    for i in range(n):
        if y[i] == 0.0 or ay[i] > near:
            continue
        lo_i, hi_i = max(i - 1, 0), min(i + 1, n - 1)
        if ay[i] > ay[lo_i] or ay[i] > ay[hi_i]:
            continue
        if not (sg[lo_i] == sg[i] == sg[hi_i]):
            continue
        if lo_i == hi_i:
            continue
        a, b = float(x[lo_i]), float(x[hi_i])
        sgn = float(sg[i])

        def h(t, sgn=sgn):
            return sgn * fun(t)

        tm = None
        if dfun is not None:
            da, db = dfun(a), dfun(b)
            if da * db < 0:
                tm = brentq(dfun, a, b, xtol=1e-300, rtol=4 * np.finfo(float).eps)
        if tm is None:
            res = minimize_scalar(h, bounds=(a, b), method="bounded",
                                  options={"xatol": 1e-14 * max(abs(a), abs(b))})
            tm = float(res.x)
        hm = h(tm)
        if hm < 0.0:
            for lo, hi in ((a, tm), (tm, b)):
                r = brentq(fun, lo, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=200)
                roots.append((float(r), 1))
        elif hm <= atol:
            roots.append((float(tm), 2))
    roots.sort()
    out: list[tuple[float, int]] = []
    for r, m in roots:
        if out and abs(r - out[-1][0]) <= 1e-14 * max(abs(r), 1e-300):
            continue
        out.append((r, m))
    return out


# ---------------------------------------------------------------------------------------
# Stationary solutions, eqs. (32)-(33)
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StationaryState:
    """A stationary sliding state, eqs. (32)-(33).

    Attributes:
        v_st: non-dimensional speed ż = v_st (v_st_SI = v_st v* in m/s).
        v_st_SI: dimensional speed [m/s].
        p_st: pressure p_st = 1/(1 − ν).
        theta_st: temperature θ_st = p_st.
        nu: ν = γ F(v_st) v_st / Bi (paper notes §2).
        F: F(v_st).
        F_prime: F′(v_st) (right derivative at a kink).
        beta1: β1 = F(v_st)/v_st, eq. (39).
        beta2: β2 = F′(v_st), eq. (39).
        c0: Bi(β2 + ν β1) = Δ(0)/(ε1 p_st); c0 < 0 means a real positive root for every
            ε1 (the curves of (33) cross the "wrong" way), c0 = 0 at a fold.
        zone: ``"regularization"`` (|ż| < ε0), ``"falling"``, ``"rising"`` or ``"flat"``
            (sign of F′), ``"kink"`` (at a kink of the law), ``"stick"`` (set-valued
            rest: ż = 0, p = 1; F is then the friction that holds the body, m0).
        multiplicity: 2 for a tangency (double root of (33)), else 1.
        m0, Bi, gamma: the groups the state was computed for.
        v_star: the velocity scale [m/s].
        in_contact: whether the state presses on the walls (p_st > 0), i.e. exists as a
            state of unilateral contact. With the walls at h_T = 1 every root of (33) with
            m0 > 0 does (m0 = F p_st needs p_st > 0); a plate off the walls has no
            friction and accelerates under the drive, so it has no stationary state.
    """

    v_st: float
    v_st_SI: float
    p_st: float
    theta_st: float
    nu: float
    F: float
    F_prime: float
    beta1: float
    beta2: float
    c0: float
    zone: str
    multiplicity: int
    m0: float
    Bi: float
    gamma: float
    v_star: float
    in_contact: bool = True

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return {k: _jsonable(getattr(self, k)) for k in self.__dataclass_fields__}


def _friction_floor(friction: Friction) -> float:
    """A lower bound of f(v) over v ≥ 0 (used for an upper bound of v_st)."""
    v = np.concatenate([np.geomspace(1e-9, 1e4, 600), np.array(friction.law.kinks())])
    vals = [friction.law.value(float(x)) for x in v]
    for attr in ("fmin", "f"):
        if hasattr(friction.law, attr):
            vals.append(float(np.min(getattr(friction.law, attr))))
    return 0.5 * min(vals)


def stationary_solutions(
    friction: Friction,
    *,
    m0: float,
    Bi: float,
    gamma: float,
    n_per_piece: int = 500,
) -> list[StationaryState]:
    """All stationary states: every root v_st ≥ 0 of eq. (33), F(v) = m0/(1 + γ m0 v/Bi).

    The residual r(v) = F(v)(1 + γ m0 v/Bi) − m0 is scanned on [0, V] with
    V = Bi/(γ f_lo), where f_lo bounds the friction from below (every root has
    ν = γ F v/Bi < 1, so v F(v) < Bi/γ). The range is split at the kinks of F
    (the law's and ±ε0 of (44)), each piece is sampled on a combined linear and
    log-spaced grid, sign changes are refined by Brent's method and local minima of
    |r| are examined for close pairs and tangencies (see :func:`_scan_roots_1d`).
    In set-valued mode the state at rest (ż = 0, p = 1) is included when m0 ≤ F0.

    Returns:
        The states sorted by v_st.
    """
    m0 = check_range("m0", m0, 0.0, None, lo_open=True)
    Bi = check_range("Bi", Bi, 0.0, None, lo_open=True)
    gamma = check_range("gamma", gamma, 0.0, None, lo_open=True)
    k = gamma * m0 / Bi

    def r(w: float) -> float:
        return friction.value_and_slope(w)[0] * (1.0 + k * w) - m0

    def dr(w: float) -> float:
        F, dF = friction.value_and_slope(w)
        return dF * (1.0 + k * w) + k * F

    f_lo = _friction_floor(friction)
    vmax = Bi / (gamma * f_lo) if f_lo > 0 else 1e9
    kinks = [x for x in friction.kinks() if 0.0 < x < vmax]
    vmax = max(vmax, 2.0 * max(kinks, default=0.0))
    edges = [0.0, *sorted(set(kinks)), vmax]
    found: list[tuple[float, int]] = []
    for lo, hi in itertools.pairwise(edges):
        start = lo if (lo > 0.0 or friction.regularized) else 1e-12 * hi
        x = np.unique(np.concatenate([
            np.linspace(start, hi, n_per_piece // 3),
            np.geomspace(max(start, 1e-12 * hi, 1e-300), hi, n_per_piece),
            np.array([start, hi]),
        ]))
        y = np.array([r(float(t)) for t in x])
        found += _scan_roots_1d(r, x, y, atol=64 * np.finfo(float).eps * m0, dfun=dr)
    found.sort()
    roots: list[tuple[float, int]] = []
    for w, m in found:
        if roots and abs(w - roots[-1][0]) <= 1e-12 * w:
            roots[-1] = (roots[-1][0], max(m, roots[-1][1]))
            continue
        roots.append((w, m))
    states = [_make_state(friction, w, m, m0=m0, Bi=Bi, gamma=gamma) for w, m in roots if w > 0]
    if not friction.regularized and m0 <= friction.F0:
        states.insert(0, StationaryState(0.0, 0.0, 1.0, 1.0, 0.0, m0, 0.0, math.inf, 0.0,
                                         math.inf, "stick", 1, m0, Bi, gamma, friction.v_star))
    return states


def _make_state(friction: Friction, w: float, mult: int, *, m0: float, Bi: float,
                gamma: float) -> StationaryState:
    F, dF = friction.value_and_slope(w)
    nu = gamma * F * w / Bi
    p = 1.0 / (1.0 - nu)
    beta1 = F / w
    kinks = friction.kinks()
    if any(abs(w - kk) <= 1e-9 * kk for kk in kinks):
        zone = "kink"
    elif friction.regularized and w < friction.eps0:
        zone = "regularization"
    else:
        zone = "falling" if dF < 0 else ("rising" if dF > 0 else "flat")
    return StationaryState(
        v_st=w, v_st_SI=w * friction.v_star, p_st=p, theta_st=p, nu=nu, F=F, F_prime=dF,
        beta1=beta1, beta2=dF, c0=Bi * (dF + nu * beta1), zone=zone, multiplicity=mult,
        m0=m0, Bi=Bi, gamma=gamma, v_star=friction.v_star, in_contact=p > 0.0,
    )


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


@dataclass
class StateStability:
    """One stationary state at one ε1: roots of (41), verdict, period, critical ε̃.

    Attributes:
        state: the stationary state.
        eps1: ε1.
        verdict: ``"stable"`` (every root has Re s < 0), ``"unstable"``, or
            ``"neutral"`` (the leading root is on the imaginary axis to 1e-9), or
            ``"stick"`` for the state at rest of set-valued friction.
        s1: the leading root (largest Re; + Im of a pair).
        period: 2π/|Im s1| when s1 is complex, else None.
        roots: the guaranteed root set of (41) (None for a stick state).
        leading: the first n_leading roots.
        poly_roots: {order: roots of the truncated series (42)}.
        critical: exact and cubic ε̃.
    """

    state: StationaryState
    eps1: float
    verdict: str
    s1: complex | None
    period: float | None
    roots: RootSet | None
    leading: np.ndarray
    poly_roots: dict[int, np.ndarray]
    critical: CriticalEps1 | None

    @property
    def stable(self) -> bool:
        """Whether every root of (41) has Re s < 0 (or the body sticks at rest)."""
        return self.verdict in ("stable", "stick")

    def to_dict(self) -> dict:  # noqa: D102
        return {
            "state": self.state.to_dict(),
            "eps1": self.eps1,
            "verdict": self.verdict,
            "s1": _jsonable(self.s1),
            "period": _jsonable(self.period),
            "leading_roots": _cplx(self.leading),
            "roots": self.roots.to_dict() if self.roots is not None else None,
            "truncated_series_roots": {str(k): _cplx(v) for k, v in self.poly_roots.items()},
            "critical": self.critical.to_dict() if self.critical is not None else None,
        }


def analyse_state(
    state: StationaryState,
    eps1: float,
    *,
    Bi: float | None = None,
    n_leading: int = 4,
    poly_orders: Sequence[int] = (3, 10),
    re_min: float = -30.0,
    im_min: float = 20.0,
) -> StateStability:
    """Roots of (41), verdict and period for one state at ε1, with (42) and ε̃ beside.

    ``Bi`` is optional: the state carries its Bi; if given it must be the same.
    """
    eps1 = check_range("eps1", eps1, 0.0, None, lo_open=True)
    if Bi is not None and not math.isclose(Bi, state.Bi, rel_tol=1e-12):
        raise ParameterError(f"Bi = {Bi!r} differs from the state's Bi = {state.Bi!r}")
    if state.zone == "stick":
        return StateStability(state, eps1, "stick", None, None, None,
                              np.zeros(0, complex), {}, None)
    char = characteristic_function(state, eps1)
    rs = roots_of_characteristic(char, re_min=re_min, im_min=im_min)
    s1 = complex(rs.roots[0]) if rs.roots.size else None
    if s1 is None:
        verdict = "stable"
    else:
        tol = 1e-9 * max(1.0, abs(s1))
        verdict = "unstable" if s1.real > tol else ("stable" if s1.real < -tol else "neutral")
    period = TWO_PI / abs(s1.imag) if s1 is not None and abs(s1.imag) > 1e-9 else None
    poly = {int(k): char.truncated_roots(int(k)) for k in poly_orders}
    return StateStability(state, eps1, verdict, s1, period, rs, rs.roots[:n_leading], poly,
                          critical_eps1_of(state))


# ---------------------------------------------------------------------------------------
# Sweep over Bi (Figs. 4, 5)
# ---------------------------------------------------------------------------------------


@dataclass
class BiSweep:
    """ε̃, the period at the boundary and v_st against Bi (Figs. 4, 5a, 5b).

    Each stationary state found at each Bi is one row; ``branch`` numbers the
    continuous families (matched from one Bi to the next by the nearest log v_st among
    states with the same sign of c0). ε̃ is inf where the state is stable for every ε1
    and 0 where it is unstable for every ε1; a missing ω or period is nan.

    Attributes:
        m0, gamma, v_star: the fixed groups and the velocity scale [m/s].
        rows: one dict per (Bi, state) with keys Bi, branch, v_st, v_st_SI, F_prime,
            c0, zone, eps_exact, omega_exact, period_exact, eps_cubic, omega_cubic,
            period_cubic, eps_formula, eps_second, eps_cubic_hurwitz, verdict.
        Bi_kink: the Bi at which a root of (33) sits on each kink of F
            (for Stribeck: v_st = v_min/v*, and ε0 of (44)).
        v_kink: the non-dimensional kink speeds, same order.
        transitions: where, along a branch, ε̃ (``"exact"``) or the cubic's (45)
            (``"cubic"``) changes between finite and inf, located by bisection in Bi to
            1e-6 relative: dicts with keys kind, branch, Bi, below, above.
    """

    m0: float
    gamma: float
    v_star: float
    rows: list[dict]
    Bi_kink: list[float]
    v_kink: list[float]
    transitions: list[dict]

    def branch(self, k: int) -> dict[str, np.ndarray]:
        """The rows of one branch as arrays."""
        rows = [r for r in self.rows if r["branch"] == k]
        return {key: np.array([r[key] for r in rows]) for key in rows[0]} if rows else {}

    @property
    def branches(self) -> list[int]:  # noqa: D102
        return sorted({r["branch"] for r in self.rows})

    def to_dict(self) -> dict:  # noqa: D102
        return _jsonable({"m0": self.m0, "gamma": self.gamma, "v_star": self.v_star,
                          "Bi_kink": self.Bi_kink, "v_kink": self.v_kink,
                          "transitions": self.transitions,
                          "rows": self.rows})


def _sweep_row(st: StationaryState, branch: int) -> dict:
    cr = critical_eps1_of(st)
    cu = cr.cubic
    return {
        "Bi": st.Bi, "branch": branch, "v_st": st.v_st, "v_st_SI": st.v_st_SI,
        "F_prime": st.F_prime, "c0": st.c0, "zone": st.zone,
        "eps_exact": cr.eps_tilde, "omega_exact": cr.omega or math.nan,
        "period_exact": cr.period or math.nan,
        "eps_cubic": cu.eps_tilde, "omega_cubic": cu.omega or math.nan,
        "period_cubic": TWO_PI / cu.omega if cu.omega else math.nan,
        "eps_formula": math.nan if cu.eps_formula is None else cu.eps_formula,
        "eps_second": math.nan if cu.eps_second is None else cu.eps_second,
        "eps_cubic_hurwitz": cu.eps_hurwitz,
        "verdict": cr.verdict,
    }


def _branch_state(friction: Friction, *, m0: float, gamma: float, Bi: float, v_ref: float,
                  sign: float) -> StationaryState | None:
    """The state at Bi nearest to v_ref (log scale) with c0 of the given sign."""
    cands = [s for s in stationary_solutions(friction, m0=m0, Bi=Bi, gamma=gamma)
             if s.zone != "stick" and math.copysign(1.0, s.c0) == sign]
    if not cands:
        return None
    return min(cands, key=lambda s: abs(math.log(s.v_st / v_ref)))


def sweep_Bi(
    friction: Friction,
    *,
    m0: float,
    gamma: float,
    Bi_values: Sequence[float],
    locate_transitions: bool = True,
) -> BiSweep:
    """ε̃ (exact and cubic), the period 2π/ω̃ at the boundary and v_st over Bi."""
    rows: list[dict] = []
    last: dict[int, tuple[float, float]] = {}  # branch -> (log v, sign c0)
    next_branch = 0
    for Bi in Bi_values:
        states = [s for s in stationary_solutions(friction, m0=m0, Bi=float(Bi), gamma=gamma)
                  if s.zone != "stick"]
        # match states to the branches of the previous Bi: same sign of c0, nearest log v
        pairs = sorted(
            (abs(math.log(st.v_st) - lvb), i, b)
            for i, st in enumerate(states)
            for b, (lvb, sgb) in last.items()
            if sgb == math.copysign(1.0, st.c0)
        )
        assign: dict[int, int] = {}
        taken: set[int] = set()
        for dist, i, b in pairs:
            if i in assign or b in taken or dist > math.log(50.0):
                continue
            assign[i] = b
            taken.add(b)
        new_last: dict[int, tuple[float, float]] = {}
        for i, st in enumerate(states):
            if i not in assign:
                assign[i] = next_branch
                next_branch += 1
            new_last[assign[i]] = (math.log(st.v_st), math.copysign(1.0, st.c0))
            rows.append(_sweep_row(st, assign[i]))
        last = new_last
    transitions: list[dict] = []
    if locate_transitions:
        for b in sorted({r["branch"] for r in rows}):
            br = [r for r in rows if r["branch"] == b]
            for kind, key in (("exact", "eps_exact"), ("cubic", "eps_cubic")):
                for r0, r1 in itertools.pairwise(br):
                    f0, f1 = math.isfinite(r0[key]), math.isfinite(r1[key])
                    if f0 == f1 or r0[key] == 0.0 or r1[key] == 0.0:
                        continue
                    lo, hi = r0["Bi"], r1["Bi"]
                    sign = math.copysign(1.0, r0["c0"])
                    v_ref = r0["v_st"]
                    while hi - lo > 1e-6 * hi:
                        mid = 0.5 * (lo + hi)
                        st = _branch_state(friction, m0=m0, gamma=gamma, Bi=mid, v_ref=v_ref,
                                           sign=sign)
                        if st is None:
                            break
                        val = _sweep_row(st, b)[key]
                        if math.isfinite(val) == f0:
                            lo, v_ref = mid, st.v_st
                        else:
                            hi = mid
                    transitions.append({"kind": kind, "branch": b, "Bi": 0.5 * (lo + hi),
                                        "below": "finite" if f0 else "inf",
                                        "above": "finite" if f1 else "inf"})
    kb = _kink_Bi(friction, m0=m0, gamma=gamma)
    return BiSweep(m0, gamma, friction.v_star, rows, [b for b, _ in kb], [w for _, w in kb],
                   transitions)


def _kink_Bi(friction: Friction, *, m0: float, gamma: float) -> list[tuple[float, float]]:
    """(Bi, w_k) with a root of (33) on each kink w_k of F: Bi = γ m0 w_k/(m0/F(w_k) − 1)."""
    out = []
    for wk in friction.kinks():
        F = friction.value_and_slope(wk)[0]
        if 0 < F < m0:
            out.append((gamma * m0 * wk / (m0 / F - 1.0), wk))
    return sorted(out)


# ---------------------------------------------------------------------------------------
# The report of `fe-frog stability`
# ---------------------------------------------------------------------------------------


@dataclass
class StabilityReport:
    """Everything ``fe-frog stability`` prints and writes.

    Attributes:
        eps1, m0, Bi, gamma: the groups.
        v_star: the velocity scale [m/s].
        friction: the friction description.
        states: one :class:`StateStability` per stationary state.
        seconds: wall time.
    """

    eps1: float
    m0: float
    Bi: float
    gamma: float
    v_star: float
    friction: dict
    states: list[StateStability]
    seconds: float

    def to_dict(self) -> dict:  # noqa: D102
        return {
            "groups": {"eps1": self.eps1, "m0": self.m0, "Bi": self.Bi, "gamma": self.gamma},
            "v_star": self.v_star,
            "friction": self.friction,
            "n_states": len(self.states),
            "states": [s.to_dict() for s in self.states],
            "seconds": self.seconds,
        }


def stability_report(
    friction: Friction,
    *,
    eps1: float,
    m0: float,
    Bi: float,
    gamma: float,
    n_leading: int = 4,
    poly_orders: Sequence[int] = (3, 10),
    re_min: float = -30.0,
    im_min: float = 20.0,
) -> StabilityReport:
    """The stability report: every stationary state of (33), analysed at ε1.

    For a :class:`~fe_frog.core.parameters.Parameters` ``p``, call it with
    ``eps1=p.eps1, m0=p.m0, Bi=p.Bi, gamma=p.gamma`` and a friction built with
    ``v_star=p.v_star``.
    """
    t0 = time.perf_counter()
    eps1 = check_range("eps1", eps1, 0.0, None, lo_open=True)
    states = stationary_solutions(friction, m0=m0, Bi=Bi, gamma=gamma)
    out = [analyse_state(s, eps1, n_leading=n_leading, poly_orders=poly_orders,
                         re_min=re_min, im_min=im_min) for s in states]
    return StabilityReport(eps1, m0, Bi, gamma, friction.v_star, friction.describe(), out,
                           time.perf_counter() - t0)


def stability_report_for(params: Parameters, friction: Friction, **kw) -> StabilityReport:
    """:func:`stability_report` with the groups of a resolved parameter set.

    Raises:
        ParameterError: ``friction`` was built with another velocity scale than
            ``params.v_star``.
    """
    if not math.isclose(friction.v_star, params.v_star, rel_tol=1e-12):
        raise ParameterError(
            f"friction v_star = {friction.v_star:g} m/s differs from the parameters' "
            f"v* = {params.v_star:g} m/s"
        )
    return stability_report(friction, eps1=params.eps1, m0=params.m0, Bi=params.Bi,
                            gamma=params.gamma, **kw)


def report_for_scene(scene) -> StabilityReport:
    """:func:`stability_report_for` of a :class:`~fe_frog.config.scene.Scene`.

    Uses the scene's params and friction.
    """
    return stability_report_for(scene.params, scene.friction)


def _fmt_c(z: complex | None, prec: int = 4) -> str:
    if z is None:
        return "-"
    z = complex(z)
    if z.imag == 0:
        return f"{z.real:.{prec}g}"
    return f"{z.real:.{prec}g}{'+' if z.imag >= 0 else '-'}{abs(z.imag):.{prec}g}i"


def _fmt_f(x: float | None, prec: int = 4) -> str:
    if x is None:
        return "-"
    if math.isinf(x):
        return "inf"
    return f"{x:.{prec}g}"


def _pairs(r: np.ndarray) -> list[str]:
    """Roots as strings, a conjugate pair once as a ± bi."""
    out = []
    for z in r:
        if z.imag < 0 and any(abs(w - np.conj(z)) < 1e-12 * max(1, abs(z)) for w in r):
            continue
        if z.imag > 0:
            out.append(f"{z.real:.5g} ± {z.imag:.5g}i")
        else:
            out.append(f"{z.real:.5g}")
    return out


def format_table(report: StabilityReport) -> str:
    """A printable summary: one row per stationary state, then the roots of each."""
    head = (f"stationary states of eq. (33): eps1 = {report.eps1:g}, m0 = {report.m0:g}, "
            f"Bi = {report.Bi:g}, gamma = {report.gamma:.6g}, v* = {report.v_star:.4g} m/s")
    cols = ["#", "v_st", "v_st [m/s]", "p_st=θ_st", "ν", "β1", "β2=F′", "verdict", "s1",
            "T=2π/Im s1", "ε̃ exact", "ω̃", "ε̃ cubic", "contact"]
    rows = []
    for i, ss in enumerate(report.states, 1):
        st, cr = ss.state, ss.critical
        rows.append([
            str(i), f"{st.v_st:.6g}", f"{st.v_st_SI:.4g}", f"{st.p_st:.5g}", f"{st.nu:.4g}",
            _fmt_f(st.beta1), f"{st.beta2:.4g}", ss.verdict, _fmt_c(ss.s1), _fmt_f(ss.period),
            _fmt_f(cr.eps_tilde if cr else None, 6), _fmt_f(cr.omega if cr else None),
            _fmt_f(cr.cubic.eps_tilde if cr else None, 6),
            "yes" if st.in_contact else "no (p_st <= 0)",
        ])
    widths = [max(len(c), *(len(r[k]) for r in rows)) if rows else len(c)
              for k, c in enumerate(cols)]
    lines = [head, "  ".join(c.rjust(w) for c, w in zip(cols, widths, strict=True))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(r, widths, strict=True)) for r in rows]
    if not rows:
        lines.append("  (no stationary state)")
    for i, ss in enumerate(report.states, 1):
        if ss.roots is None:
            continue
        lines.append(f"state {i} ({ss.state.zone}): roots of (41): "
                     + ", ".join(_pairs(ss.leading)))
        lines.append(f"    region: {ss.roots.guarantee}")
        if ss.roots.far_roots.size:
            lines.append("    far roots: " + ", ".join(_pairs(ss.roots.far_roots)))
        for k, r in ss.poly_roots.items():
            lines.append(f"    series (42) to s^{k}: " + ", ".join(_pairs(r)))
        if ss.critical is not None:
            cu = ss.critical.cubic
            lines.append(f"    cubic (45): formula ε̃ = {_fmt_f(cu.eps_formula, 6)}, second root "
                         f"{_fmt_f(cu.eps_second, 6)} ({cu.second_root}); {cu.note}")
            lines.append(f"    critical: {ss.critical.note}")
    lines.append(f"({report.seconds:.2f} s)")
    return "\n".join(lines)


def write_stability(report: StabilityReport, out_dir: str | Path) -> str:
    """Write ``out_dir/stability.json`` and return the table of :func:`format_table`.

    Complex numbers are written as [re, im]; inf and nan as null. Call it on one MPI
    rank only.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "stability.json").open("w") as fh:
        json.dump(report.to_dict(), fh, indent=1, allow_nan=False)
    return format_table(report)


# ---------------------------------------------------------------------------------------
# JSON helpers
# ---------------------------------------------------------------------------------------


def _jsonable(x):
    """Floats (inf/nan → None), complex → [re, im], arrays → lists, recursively."""
    if x is None or isinstance(x, (str, bool)):
        return x
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, (complex, np.complexfloating)):
        return [_jsonable(x.real), _jsonable(x.imag)]
    if isinstance(x, np.ndarray):
        return [_jsonable(v) for v in x.tolist()]
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    raise TypeError(f"cannot serialize {type(x)}")


def _cplx(r) -> list:
    return [[float(z.real), float(z.imag)] for z in np.asarray(r, dtype=complex)]
