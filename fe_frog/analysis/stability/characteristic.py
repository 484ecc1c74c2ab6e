"""S̄, C̄ and the characteristic functions Δ(s) of section 5, eqs. (23), (41), (42), and their zeros.

* :func:`sbar_cbar` -- S̄(s) = sinh(√s)/√s and C̄(s) = cosh(√s) of eq. (23), scaled so that
  they neither overflow nor cancel from s ≈ 0 to |s| ~ 10⁶;
* :class:`CharacteristicFunction` -- Δ(s) = (p0 + p1 s) Δ1(s) + (q0 + q1 s) S̄(s), the
  shape of eq. (41) and of the velocity-driven Δ1 − Bi ν S̄, with its series (42) and an
  a-priori zero-free radius;
* :func:`roots_of_characteristic` -- every zero with Re s ≥ −c, as a :class:`RootSet` with
  the guarantee in words; :func:`velocity_driven_roots` for the prescribed constant speed.

The region searched is the box [−c, R] × [−R, R] where R is an a-priori bound: no zero of
Δ with Re s ≥ −c has |s| ≥ R (see :meth:`CharacteristicFunction.zero_free_radius`). So
every root with Re s ≥ −c is found. States in the regularization zone of (44) have
ε1 p_st β2 ~ 10⁶ and a real root near −ε1 p_st β2; a second box around it is searched too.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from fe_frog.analysis.stability.jsonable import _cplx
from fe_frog.analysis.stability.zeros import (
    Box,
    RootFindingError,
    _sort_roots,
    _symmetrize,
    count_zeros,
    find_zeros,
)
from fe_frog.core.parameters import ParameterError, check_range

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
# The zeros of a characteristic function with Re s ≥ −c, with the guarantee
# ---------------------------------------------------------------------------------------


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
