"""Brent's root finder and minimizer (fe_frog.core.roots) against SciPy and closed forms."""

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from fe_frog.core.roots import brent_minimize, brent_root

EPS = np.finfo(float).eps

# (f, a, b, the root in closed form)
ROOTS = [
    (lambda x: x - 0.3, -1.0, 2.0, 0.3),
    (lambda x: math.cos(x) - x, 0.0, 1.0, None),  # the Dottie number
    (lambda x: x**3 - 2 * x - 5, 2.0, 3.0, None),  # Wallis's cubic
    (lambda x: math.exp(x) - 7.0, -3.0, 5.0, math.log(7.0)),
    (lambda x: (x - 1.25) ** 3, 0.0, 4.0, 1.25),  # a triple root: flat at the root
    (lambda x: (x - 0.5) ** 9, -2.0, 3.0, 0.5),
    (lambda x: math.atan(1e6 * (x - 0.7)), 0.0, 1.0, 0.7),  # a near step
    (lambda x: 1e-200 * (x - 2.0), 0.0, 5.0, 2.0),  # tiny values
    (lambda x: x * x - 1e-20, 0.0, 1.0, 1e-10),  # a root near 0
]


@pytest.mark.parametrize("case", range(len(ROOTS)))
def test_brent_root_agrees_with_scipy_and_the_closed_form(case):
    f, a, b, exact = ROOTS[case]
    kw = {"xtol": 1e-300, "rtol": 4 * EPS, "maxiter": 200}  # the stability module's call
    r = brent_root(f, a, b, **kw)
    ref = brentq(f, a, b, **kw)
    # both stop once the bracket is below xtol + rtol |x|: they agree to that width
    assert abs(r - ref) <= 8 * EPS * abs(ref) + 1e-300, (r, ref)
    if exact is not None:
        assert abs(r - exact) <= 8 * EPS * abs(exact), (r, exact)
    assert brent_root(f, b, a, **kw) == pytest.approx(r, rel=8 * EPS, abs=1e-300)


def test_brent_root_endpoints_and_a_bracket_without_a_sign_change():
    assert brent_root(lambda x: x - 1.0, 1.0, 2.0) == 1.0
    assert brent_root(lambda x: x - 2.0, 1.0, 2.0) == 2.0
    with pytest.raises(ValueError, match="differ in sign"):
        brent_root(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(RuntimeError, match="no convergence"):
        brent_root(lambda x: math.cos(x) - x, 0.0, 1.0, xtol=0.0, rtol=0.0, maxiter=3)


def test_brent_root_on_random_polynomials_matches_scipy():
    rng = np.random.default_rng(7)
    for _ in range(200):
        roots = np.sort(rng.uniform(-5, 5, 3))
        coef = np.poly(roots)

        def f(x, coef=coef):
            return float(np.polyval(coef, x))

        a = roots[0] - rng.uniform(0.01, 1.0)
        b = 0.5 * (roots[0] + roots[1])
        r = brent_root(f, a, b, xtol=1e-300, rtol=4 * EPS)
        ref = brentq(f, a, b, xtol=1e-300, rtol=4 * EPS)
        assert abs(r - ref) <= 1e-12 * max(1.0, abs(ref)), (r, ref, roots)


# (f, a, b, the minimizer in closed form)
MINIMA = [
    (lambda x: (x - 0.37) ** 2 + 3.0, -2.0, 4.0, 0.37),
    (lambda x: math.cos(x), 2.0, 4.0, math.pi),
    (lambda x: (x - 1.5) ** 4, 0.0, 2.0, 1.5),  # flat: located to about the 4th root of eps
    (lambda x: abs(x - 0.2), -1.0, 1.0, 0.2),  # a kink
    (lambda x: x, 1.0, 3.0, 1.0),  # at the bound
]


@pytest.mark.parametrize("case", range(len(MINIMA)))
def test_brent_minimize_agrees_with_scipy_and_the_closed_form(case):
    f, a, b, exact = MINIMA[case]
    x = brent_minimize(f, a, b, xatol=1e-14 * max(abs(a), abs(b)))
    ref = minimize_scalar(f, bounds=(a, b), method="bounded",
                          options={"xatol": 1e-14 * max(abs(a), abs(b))}).x  # fmt: skip
    # a quartic is flat to eps within |x − x*| ~ eps^(1/4): that is all any method sees
    tol = 1e-3 if case == 2 else 1e-7
    assert abs(x - exact) <= tol, (x, exact)
    assert abs(x - ref) <= 2 * tol, (x, ref)
    assert a <= x <= b


def test_the_summarys_stationary_analysis_imports_no_scipy():
    """The stationary states of a run's summary need no SciPy (its import was 0.5 s of CPU)."""
    code = (
        "import sys\n"
        "from fe_frog.config.scene import Scene\n"
        "from fe_frog.postprocess import stationary_states\n"
        "st = stationary_states(Scene.from_dict({}))\n"
        "assert st and st[0]['verdict'] in ('stable', 'unstable'), st\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
