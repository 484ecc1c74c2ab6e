"""Parameters, groups (10)-(12) and the friction law (43)-(44), checked against the paper."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from fe_frog.core.parameters import ParameterError, Parameters
from fe_frog.physics.friction import Coulomb, Friction, Stribeck, sgn_eps


def test_steel_scales_and_groups():
    p = Parameters.resolve()
    # paper notes §10: γ = 1.868, t* = 16.95 s, v* = 5.9e-4 m/s, P* = 3.325e7 Pa
    assert p.gamma == pytest.approx(1.868, abs=5e-4)
    assert p.t_star == pytest.approx(16.95, abs=5e-3)
    assert p.v_star == pytest.approx(5.9e-4, rel=1e-12)
    assert p.P_star == pytest.approx(3.325e7, rel=1e-12)
    # default scene: the paper's fourth case
    assert (p.eps1, p.Bi, p.m0) == pytest.approx((800.0, 5.0, 0.14))


@pytest.mark.parametrize(("eps1", "m"), [(800.0, 2.4e9), (586.5, 3.25e9), (400.0, 4.8e9)])
def test_eps1_mass_section6(eps1, m):
    # section 6 masses (paper notes §7: 4.8e9, not 4.8e10), eps1 = 2 P* t*^2 / (m L)
    assert Parameters.resolve(m=m).eps1 == pytest.approx(eps1, rel=0.01)
    assert Parameters.resolve(eps1=eps1).m == pytest.approx(m, rel=0.01)


def test_groups_round_trip_through_si():
    p = Parameters.resolve(eps1=123.0, Bi=0.7, m0=0.31, gamma=2.5)
    q = Parameters.resolve(m=p.m, alpha_T=p.alpha_T, F_star=p.F_star, lambda1=p.lambda1)
    for k in ("eps1", "Bi", "m0", "gamma"):
        assert getattr(q, k) == pytest.approx(getattr(p, k), rel=1e-13)


@pytest.mark.parametrize(
    ("kw", "needle"),
    [
        ({"nu1": 0.5}, "nu1"),
        ({"nu1": -1.0}, "nu1"),
        ({"L": 0.0}, "L"),
        ({"E1": -1.0}, "E1"),
        ({"T0": math.nan}, "T0"),
        ({"eps1": math.inf}, "eps1"),
        ({"m": 1.0, "eps1": 2.0}, "either m"),
        ({"Bi": -1.0}, "Bi"),
    ],
)
def test_validation_names_the_parameter(kw, needle):
    with pytest.raises(ParameterError, match=needle):
        Parameters.resolve(**kw)


def test_range_message_states_the_interval():
    msg = r"nu1 = 0\.7 is outside its allowed range \(-1, 0\.5\)"
    with pytest.raises(ParameterError, match=msg):
        Parameters.resolve(nu1=0.7)


def test_stribeck_values_case4():
    f = Friction(Stribeck(), 5.9e-4)
    F, dF = f.value_and_slope(27.8)
    # section 5, case 4: F(v_st) from (33): m0 / (1 + γ m0 v_st / Bi) = 0.0570; β2 = -0.58e-3
    assert F == pytest.approx(0.14 / (1 + 1.8683 * 0.14 * 27.8 / 5), rel=2e-3)
    assert dF == pytest.approx(-0.58e-3, rel=0.01)
    # the law is continuous at v_min (kink only in the slope)
    law = Stribeck()
    lo, hi = law.value_and_slope(law.vmin * (1 - 1e-12)), law.value_and_slope(law.vmin)
    assert lo[0] == pytest.approx(hi[0], rel=1e-9)
    assert lo[1] < 0.0 == hi[1]


def test_regularization_44():
    eps0 = 1e-4
    # eq. (44): 1 outside, (2 - |x|/ε)(x/ε) inside, slope 2/ε at 0 (paper notes §8: β ≈ 2F0/ε0)
    assert sgn_eps(2 * eps0, eps0) == (1.0, 0.0)
    assert sgn_eps(-0.5 * eps0, eps0)[0] == pytest.approx(-0.75)
    assert sgn_eps(0.0, eps0)[1] == pytest.approx(2 / eps0)
    f = Friction(Stribeck(), 5.9e-4, eps0=eps0)
    assert f.value_and_slope(0.0)[1] == pytest.approx(2 * 0.12 / eps0, rel=1e-9)
    # derivative agrees with a finite difference inside and outside the zone
    for w in (0.3 * eps0, -0.7 * eps0, 3.0, 80.0):
        h = 1e-7 * max(abs(w), eps0)
        fd = (f(w + h) - f(w - h)) / (2 * h)
        assert f.value_and_slope(w)[1] == pytest.approx(fd, rel=1e-5, abs=1e-9)


def test_friction_validation():
    with pytest.raises(ParameterError, match="F0"):
        Stribeck(F0=0.01, fmin=0.05)
    with pytest.raises(ParameterError, match="eps0"):
        Friction(Coulomb(), 1.0, eps0=0.0)
    with pytest.raises(ParameterError, match="friction"):
        Friction(Coulomb(), 1.0, mode="sticky")


@pytest.mark.serial
def test_light_modules_import_without_dolfinx():
    code = (
        "import sys\n"
        "import fe_frog.core.parameters, fe_frog.physics.friction, fe_frog.config.scene\n"
        "import fe_frog.physics.body\n"
        "import fe_frog.engine.timestepping, fe_frog.analysis.diagnostics\n"
        "import fe_frog.output.series, fe_frog.engine.coupler\n"
        "import fe_frog.engine.checkpoint, fe_frog.core.expressions\n"
        "bad = [m for m in ('dolfinx', 'petsc4py', 'ufl', 'basix') if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
