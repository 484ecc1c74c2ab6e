"""Zeros with a guarantee: complex zeros in a box and real roots on a grid.

* :func:`count_zeros` -- the number of zeros of an analytic function in a box of the
  complex plane, by the argument principle on an adaptive contour;
* :func:`find_zeros` -- their location, by recursive subdivision until at most three are
  in a box, estimates from the contour power sums, and Newton polishing;
* ``_scan_roots_1d`` -- every real root of a piecewise-smooth function on a grid (sign
  changes, close pairs, tangencies), used for eq. (33) and for the crossings Δ(iω) = 0.

Nothing here knows the characteristic functions of section 5: a function is given as
s ↦ (f̂, f̂', L) with f = f̂ e^L (see
:meth:`~fe_frog.analysis.stability.characteristic.CharacteristicFunction.scaled`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fe_frog.core.parameters import ParameterError
from fe_frog.core.roots import brent_minimize, brent_root

TWO_PI = 2.0 * math.pi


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
        r = brent_root(fun, x[i], x[i + 1], xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=200)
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
                tm = brent_root(dfun, a, b, xtol=1e-300, rtol=4 * np.finfo(float).eps)
        if tm is None:
            tm = brent_minimize(h, a, b, xatol=1e-14 * max(abs(a), abs(b)))
        hm = h(tm)
        if hm < 0.0:
            for lo, hi in ((a, tm), (tm, b)):
                r = brent_root(fun, lo, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=200)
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
