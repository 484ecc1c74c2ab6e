"""Scalar root finding and bounded minimization (Brent's methods). NumPy-free, SciPy-free.

The run's summary computes the stationary states of section 5 (a handful of scalar roots)
in every run. ``scipy.optimize`` cost 0.5 s of CPU to import against 0.01 s for the
roots themselves, so the two methods those roots need are here:

* :func:`brent_root` -- Brent's method for a bracketed root (bisection, secant and inverse
  quadratic interpolation; R. P. Brent, *Algorithms for Minimization without
  Derivatives*, 1973, ch. 4): converges whenever f changes sign on [a, b], stops when the
  bracket is below ``xtol + rtol |x|``;
* :func:`brent_minimize` -- Brent's bounded minimization of a unimodal function
  (golden-section search with parabolic steps, ch. 5), to ``xatol``.

``tests/test_roots.py`` holds them to SciPy's ``brentq`` and ``minimize_scalar(method=
"bounded")`` on functions with simple, clustered and multiple roots.
"""

from __future__ import annotations

import math
from collections.abc import Callable

__all__ = ["brent_minimize", "brent_root"]

_EPS = 2.220446049250313e-16


def brent_root(f: Callable[[float], float], a: float, b: float, *, xtol: float = 2e-12,
               rtol: float = 4 * _EPS, maxiter: int = 200) -> float:  # fmt: skip
    """A root of ``f`` in [a, b], where f(a) and f(b) differ in sign.

    Returns the iterate x with |x − root| ≤ xtol + rtol |x| (the bracket's half-width).

    Raises:
        ValueError: f(a) and f(b) have the same sign.
        RuntimeError: no convergence in ``maxiter`` evaluations.
    """
    a, b = float(a), float(b)
    fa, fb = float(f(a)), float(f(b))
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    if (fa > 0.0) == (fb > 0.0):
        raise ValueError(f"f(a) and f(b) must differ in sign: f({a!r}) = {fa!r}, f({b!r}) = {fb!r}")
    c, fc = a, fa
    d = e = b - a
    for _ in range(maxiter):
        if (fb > 0.0) == (fc > 0.0):  # keep the root between b and c
            c, fc = a, fa
            d = e = b - a
        if abs(fc) < abs(fb):  # b is the best iterate
            a, fa = b, fb
            b, fb = c, fc
            c, fc = a, fa
        tol = 0.5 * (xtol + rtol * abs(b))
        m = 0.5 * (c - b)
        if abs(m) <= tol or fb == 0.0:
            return b
        if abs(e) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:  # secant
                p, q = 2.0 * m * s, 1.0 - s
            else:  # inverse quadratic interpolation through a, b, c
                q, r = fa / fc, fb / fc
                p = s * (2.0 * m * q * (q - r) - (b - a) * (r - 1.0))
                q = (q - 1.0) * (r - 1.0) * (s - 1.0)
            if p > 0.0:
                q = -q
            else:
                p = -p
            if 2.0 * p < min(3.0 * m * q - abs(tol * q), abs(e * q)):
                e, d = d, p / q  # the interpolation step is accepted
            else:
                d = e = m  # bisection
        else:
            d = e = m
        a, fa = b, fb
        b += d if abs(d) > tol else math.copysign(tol, m)
        fb = float(f(b))
    raise RuntimeError(f"brent_root: no convergence in {maxiter} evaluations on [{a!r}, {b!r}]")


def brent_minimize(f: Callable[[float], float], a: float, b: float, *, xatol: float = 1e-5,
                   maxiter: int = 500) -> float:  # fmt: skip
    """The minimizer of ``f`` on [a, b] (a unimodal f; a local minimizer otherwise).

    Stops when the minimizer is located to about ``xatol`` (plus √eps relative).
    """
    a, b = float(min(a, b)), float(max(a, b))
    golden = 0.5 * (3.0 - math.sqrt(5.0))
    sqrt_eps = math.sqrt(_EPS)
    x = w = v = a + golden * (b - a)
    fx = fw = fv = float(f(x))
    d = e = 0.0
    for _ in range(maxiter):
        mid = 0.5 * (a + b)
        tol = sqrt_eps * abs(x) + xatol / 3.0
        t2 = 2.0 * tol
        if abs(x - mid) <= t2 - 0.5 * (b - a):
            break
        golden_step = True
        if abs(e) > tol:  # try a parabola through x, w, v
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            e_prev, e = e, d
            if abs(p) < abs(0.5 * q * e_prev) and q * (a - x) < p < q * (b - x):
                d = p / q
                u = x + d
                if u - a < t2 or b - u < t2:
                    d = tol if x < mid else -tol
                golden_step = False
        if golden_step:
            e = (b - x) if x < mid else (a - x)
            d = golden * e
        u = x + (d if abs(d) >= tol else math.copysign(tol, d))
        fu = float(f(u))
        if fu <= fx:
            if u < x:
                b = x
            else:
                a = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v in (x, w):
                v, fv = u, fu
    return x
