"""Friction laws as plug-ins: the paper's (43), Coulomb, and a tabulated
f(v) from a CSV with monotone cubic interpolation; each with the regularization (44) or
set-valued at ż = 0.

References: eq. (43) and eq. (44) written out here independently of fe_frog.physics.friction;
scipy's PchipInterpolator (the same Fritsch-Butland slopes) on the interior intervals.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from fe_frog.core.parameters import ParameterError
from fe_frog.physics.friction import Coulomb, Friction, Stribeck, Tabulated, make_law, sgn_eps

V_STAR = 5.9e-4  # m/s, paper notes §10


def eq43(v, F0=0.12, fmin=0.05, b1=140.0, b2=10.0, b3=2.0, vmin=0.035):
    """Eq. (43) for v > 0 (m/s, b in s/m, paper notes §5)."""
    if v < vmin:
        return fmin + (F0 - fmin) * math.exp(-b1 * v)
    d = v - vmin
    return fmin + (F0 - fmin) * math.exp(-b1 * vmin) + b2 * b3 * d * d / (1 + b2 * d)


def eq44(x, eps0):
    if x > eps0:
        return 1.0
    if x < -eps0:
        return -1.0
    return (2 - abs(x) / eps0) * x / eps0


@pytest.mark.parametrize("v", [0.0, 1e-4, 0.01, 0.0349, 0.035, 0.0351, 0.05, 0.2, 3.0])
def test_stribeck_is_eq_43(v):
    f, df = Stribeck().value_and_slope(v)
    assert f == pytest.approx(eq43(v), rel=1e-14)
    h = 1e-7
    if abs(v - 0.035) > 2 * h and v > h:  # slope against a central difference, off the kink
        assert df == pytest.approx((eq43(v + h) - eq43(v - h)) / (2 * h), rel=1e-6, abs=1e-9)
    assert Stribeck().F0 == 0.12


def test_stribeck_continuous_at_vmin_and_minimal_there():
    st = Stribeck()
    left, right = st.value(0.035 - 1e-12), st.value(0.035 + 1e-12)
    assert left == pytest.approx(right, abs=1e-12)
    v = np.linspace(0.0, 0.2, 2001)
    assert v[np.argmin([st.value(x) for x in v])] == pytest.approx(0.035, abs=1e-4)


def test_coulomb_is_constant():
    c = Coulomb(fc=0.3)
    assert [c.value_and_slope(v) for v in (0.0, 0.1, 10.0)] == [(0.3, 0.0)] * 3
    assert c.F0 == 0.3
    with pytest.raises(ParameterError, match="fc"):
        Coulomb(fc=0.0)


@pytest.mark.parametrize("eps0", [1e-8, 1e-4, 0.5])
def test_sgn_eps_is_eq_44_and_c1(eps0):
    for x in np.r_[-2, -1, -0.7, -0.3, 0, 0.2, 0.999, 1, 1.5] * eps0:
        s, ds = sgn_eps(float(x), eps0)
        assert s == pytest.approx(eq44(x, eps0), rel=1e-14, abs=1e-300)
        h = 1e-6 * eps0
        if abs(abs(x) - eps0) > 2 * h:
            fd = (eq44(x + h, eps0) - eq44(x - h, eps0)) / (2 * h)
            assert ds == pytest.approx(fd, rel=1e-6, abs=1e-6 / eps0)
    assert sgn_eps(0.0, eps0)[1] == pytest.approx(2.0 / eps0)  # F'(0) = 2 F0 / ε0 (paper notes §8)
    assert sgn_eps(eps0 * (1 - 1e-12), eps0)[1] == pytest.approx(0.0, abs=1e-9 / eps0)  # C¹


@pytest.mark.parametrize("law", [Stribeck(), Coulomb(fc=0.1),
                                 Tabulated([0.0, 0.01, 0.05], [0.12, 0.06, 0.08])])  # fmt: skip
def test_both_modes_of_every_law(law):
    """Regularized: odd, continuous, F'(0) = 2 f(0)/ε0. Set-valued: sgn(ż) f, F(0) = 0."""
    reg = Friction(law, V_STAR, mode="regularized", eps0=1e-4)
    sv = Friction(law, V_STAR, mode="set-valued")
    f0 = law.value(0.0)
    assert reg.F0 == sv.F0 == f0  # the static bound of the set-valued law at rest
    assert reg.value_and_slope(0.0) == (0.0, pytest.approx(2 * f0 / 1e-4))
    for w in (3e-5, 1e-4, 2.0, 80.0):
        assert reg(-w) == -reg(w)
        assert sv(w) == law.value(V_STAR * w) == -sv(-w)
        assert reg(w) == pytest.approx(eq44(w, 1e-4) * law.value(V_STAR * w), rel=1e-14)
    assert sv(0.0) == 0.0


# --------------------------------------------------------------------------------------
# Tabulated: monotone piecewise-cubic Hermite
# --------------------------------------------------------------------------------------


def _random_tables(seed, n=14):
    rng = np.random.default_rng(seed)
    v = np.r_[0.0, np.cumsum(rng.uniform(0.01, 1.0, n - 1))]
    up = np.cumsum(rng.uniform(0.0, 1.0, n)) + 0.1
    up[4:6] = up[3]  # a flat stretch
    wavy = 1.0 + rng.uniform(0.0, 1.0, n)  # non-monotone data
    return v, [up, up[::-1].copy(), wavy]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_table_matches_pchip_on_interior_intervals(seed):
    v, tables = _random_tables(seed)
    for f in tables:
        tab, ref = Tabulated(v, f), PchipInterpolator(v, f)
        # interior intervals use the same (Fritsch-Butland) slopes at both ends
        for k in range(1, v.size - 2):
            x = np.linspace(v[k], v[k + 1], 17)
            got = np.array([tab.value(float(s)) for s in x])
            assert np.allclose(got, ref(x), rtol=0, atol=1e-13 * np.abs(f).max())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_table_has_no_overshoot(seed):
    """On every interval the interpolant stays between the two node values (monotone)."""
    v, tables = _random_tables(seed)
    for f in tables:
        tab = Tabulated(v, f)
        for k in range(v.size - 1):
            x = np.linspace(v[k], v[k + 1], 201)
            got = np.array([tab.value(float(s)) for s in x])
            lo, hi = min(f[k], f[k + 1]), max(f[k], f[k + 1])
            assert got.min() >= lo - 1e-14 and got.max() <= hi + 1e-14
            d = np.diff(got) * np.sign(f[k + 1] - f[k])
            assert np.all(d >= -1e-14)
        assert tab.value(v[-1] * 2.0) == f[-1]  # constant beyond the last point


def test_table_of_eq_43_converges_to_it():
    """Sampling (43) with v_min as a node: max error O(Δv²) (measured 1.9, 1.93, 1.96).

    Second order, not third: at the minimum v_min the monotone slope is set to 0, and the
    end slopes are one-sided.
    """
    st = Stribeck()
    ns = np.array([10, 20, 40, 80])
    x = np.linspace(0.0, 0.2, 4001)
    err = []
    for n in ns:
        v = np.unique(np.r_[np.linspace(0.0, st.vmin, n + 1), np.linspace(st.vmin, 0.2, n + 1)])
        tab = Tabulated(v, [st.value(float(s)) for s in v])
        err.append(max(abs(tab.value(float(s)) - st.value(float(s))) for s in x))
    slope = np.polyfit(np.log(1.0 / ns), np.log(err), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.2)


def test_table_csv(tmp_path):
    p = tmp_path / "f.csv"
    p.write_text("# speed, coefficient\nv [m/s],f\n0,0.12\n0.01,0.07\n0.05,0.09\n")
    law = make_law("table", table=str(p))
    assert (law.v.tolist(), law.f.tolist()) == ([0.0, 0.01, 0.05], [0.12, 0.07, 0.09])
    assert law.F0 == 0.12
    bad = {
        "0.01,0.1\n0.02,0.1\n": "start at 0",
        "0,0.1\n0.02,0.1\n0.01,0.1\n": "strictly increasing",
        "0,0.1\n0.02,-0.1\n": ">= 0",
        "0,0.1\n0.02,abc\n": "bad row",
        "0,0.1\n": "length >= 2",
        "0,0.1\n0.02,nan\n": "non-finite",
    }
    for text, msg in bad.items():
        p.write_text(text)
        with pytest.raises(ParameterError, match=msg):
            make_law("table", table=str(p))
    with pytest.raises(ParameterError, match="not found"):
        make_law("table", table=str(tmp_path / "missing.csv"))


# --------------------------------------------------------------------------------------
# every law in both modes, end to end through a scene
# --------------------------------------------------------------------------------------


def _events(comm, scene):
    from fe_frog.models.fe.problem import FrogSlider1D

    pb = FrogSlider1D(comm, scene)
    ev, stick_zd = [], []
    for info in pb.evolve():
        if info.event:
            ev.append((info.tau, info.event))
        if info.stick:
            stick_zd.append(info.zdot)
    pb.destroy()
    return ev, stick_zd


@pytest.mark.mpi
@pytest.mark.parametrize("mode", ["regularized", "set-valued"])
def test_scene_laws_end_to_end(comm, shared_tmp, mode):
    """law = stribeck | coulomb | table runs; a table sampled from (43) reproduces (43)."""
    from fe_frog.config.scene import Scene

    st = Stribeck()
    v = np.unique(np.r_[np.linspace(0.0, st.vmin, 81), np.linspace(st.vmin, 0.5, 201)])
    if comm.rank == 0:
        rows = "\n".join(f"{float(a)!r},{st.value(float(a))!r}" for a in v)
        (shared_tmp / "stribeck.csv").write_text("v,f\n" + rows + "\n")
        toml = '[friction]\nlaw = "table"\ntable = "stribeck.csv"\n'
        (shared_tmp / "scene.toml").write_text(toml)
    comm.barrier()
    common = [("friction", mode), ("tau_end", 9.0), ("cells", 16), ("outputs", ["series"]),
              ("scheme", "sdirk2"), ("adaptive", True)]  # fmt: skip
    ref = Scene.default(common)
    tab = Scene.from_toml(shared_tmp / "scene.toml", common)  # path relative to the scene
    assert tab.friction.F0 == 0.12 and tab.law.name == "table"
    ev_ref, zd_ref = _events(comm, ref)
    ev_tab, zd_tab = _events(comm, tab)
    coul, zd_c = _events(comm, Scene.default([*common, ("law", "coulomb"), ("fc", 0.1)]))
    if mode == "set-valued":
        assert [k for _, k in ev_tab] == [k for _, k in ev_ref] and len(ev_ref) == 4
        # interpolation error of the table ~2e-5 in f: events move by ~1e-4
        assert np.allclose([t for t, _ in ev_tab], [t for t, _ in ev_ref], atol=1e-3)
        assert zd_ref and zd_tab and all(z == 0.0 for z in zd_ref + zd_tab + zd_c)
    else:
        assert ev_ref == ev_tab == coul == []  # no modes with the regularization
