"""The exact monodromy: tangent-linear step, trivial multiplier, saltation of events.

References are computed inside the tests: the discrete map itself (Taylor remainders,
central finite differences of the same map), a switched linear flow solved by hand, and
the order of the scheme (be 1, bdf2 and sdirk2 2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fe_frog.analysis.arclength import continue_orbits
from fe_frog.analysis.floquet import saltation
from fe_frog.analysis.shooting import ShootingProblem
from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError

#: a cheap discretization: 4 Robin modes, the scene's scheme
MODAL4 = {"model": "modal", "modes": 4}
#: Taylor-test step sizes: below 3e-5 the remainders are asymptotic (at 1e-4 SDIRK2's
#: slope is still 3.9), above 1e-6 they stay 10^3 above round-off
TAYLOR_EPS = np.array([3e-5, 1e-5, 3e-6, 1e-6])


def _taylor(pb: ShootingProblem, x, T, eps1, epsilons, *, seed: int = 3):
    """Remainders ||Φ(u + εδ) − Φ(u) − ε J δ|| of the map in (x, T, ε1), scaled."""
    xT, M, f, g = pb.jacobian(x, T, eps1, want_eps=True)
    rng = np.random.default_rng(seed)
    dx = rng.standard_normal(pb.n) * pb.xscale
    dT, de = 0.01, 0.01 * eps1
    lin = M @ dx + f * dT + g * de
    out = []
    for e in epsilons:
        xe, _x2, _r = pb.flow(x + e * dx, T + e * dT, eps1 + e * de)
        out.append(float(np.linalg.norm((xe - xT - e * lin) / pb.xscale)))
    return np.array(out)


def _slopes(epsilons, rem) -> np.ndarray:
    return np.diff(np.log(rem)) / np.diff(np.log(epsilons))


def _last_fraction(T: float, dt: float) -> float:
    n_full = max(math.ceil(T / dt - 1e-9) - 1, 0)
    return (T - n_full * dt) / dt


@pytest.mark.parametrize("scheme", ["be", "bdf2", "sdirk2"])
def test_tangent_linear_step_passes_the_taylor_test(comm, scheme):
    """Regularized stick-slip at eps1 = 800 (through the stiff band |zdot| < eps0)."""
    sc = Scene.default().replace(**MODAL4, dt=1e-2, scheme=scheme)
    pb = ShootingProblem(comm, sc)
    x, T = pb.guess_from_run(800.0, tau=15.0)
    assert 0.05 < _last_fraction(T, pb.dt) < 0.95  # T + ε dT stays in the same last step
    rem = _taylor(pb, x, T, 800.0, TAYLOR_EPS)
    # measured slopes 1.9985 ... 2.0003 (be, bdf2, sdirk2); a first-order error in J gives 1
    assert np.all(np.abs(_slopes(TAYLOR_EPS, rem) - 2.0) < 0.015), rem


def test_tangent_linear_step_of_the_fe_model(comm):
    """The default `fe-frog shoot` path: 1-D FE (here 8 P1 cells), BDF2, regularized."""
    sc = Scene.default().replace(cells=8, dt=1e-2)
    pb = ShootingProblem(comm, sc)
    assert pb.monodromy == "exact"
    x, T = pb.guess_from_run(800.0, tau=15.0)
    assert 0.05 < _last_fraction(T, pb.dt) < 0.95
    rem = _taylor(pb, x, T, 800.0, TAYLOR_EPS)
    assert np.all(np.abs(_slopes(TAYLOR_EPS, rem) - 2.0) < 0.015), rem  # measured 5e-4


def test_exact_monodromy_matches_finite_differences(comm):
    """Regularized: the tangent-linear M equals the FD monodromy to the FD error."""
    sc = Scene.default().replace(**MODAL4, dt=1e-2)
    pb = ShootingProblem(comm, sc)
    fd = ShootingProblem(comm, sc, monodromy="fd")
    x, T = pb.guess_from_run(800.0, tau=15.0)
    xT, M, f, g = pb.jacobian(x, T, 800.0, want_eps=True)
    xT2, M2, f2, g2 = fd.jacobian(x, T, 800.0, want_eps=True)
    assert np.array_equal(xT, xT2)  # the same map
    S = pb.xscale
    Ms, M2s = M * S[None, :] / S[:, None], M2 * S[None, :] / S[:, None]
    # one-sided FD with relative step 1e-7: measured 4.3e-7 (M), 1.2e-6 (f), 2.6e-7 (g)
    assert np.max(np.abs(Ms - M2s)) < 4e-6 * np.max(np.abs(Ms))
    assert np.max(np.abs((f - f2) / S)) < 1e-5 * np.max(np.abs(f / S))
    assert np.max(np.abs((g - g2) / S)) < 2.5e-6 * np.max(np.abs(g / S))


def test_trivial_multiplier_falls_at_the_order_of_bdf2(comm):
    """A smooth (unstable, never sticking) cycle: |mu_trivial - 1| = O(dt^2) for BDF2."""
    sc = Scene.default().replace(model="modal", modes=2, dt=1e-2, scheme="bdf2")
    br = continue_orbits(comm, sc, ds=0.3, ds_max=0.3, max_points=2)
    o = br.orbits[-1]
    kink = sc.friction.kinks()[-1]  # the Stribeck kink of (43), in zdot
    assert 10 * sc.friction.eps0 < o.stats["zdot_min"] and o.stats["zdot_max"] < kink
    assert o.stats["stick_fraction"] == 0.0
    dts = [1e-2, 5e-3, 2.5e-3]
    dist, guess = [], (o.x, o.T)
    for dt in dts:
        orb = ShootingProblem(comm, sc.replace(dt=dt)).solve(*guess, o.eps1)
        guess = (orb.x, orb.T)
        assert orb.trivial_distance == abs(orb.trivial - 1.0)
        dist.append(orb.trivial_distance)
    order = _slopes(np.array(dts), np.array(dist))
    # measured 1.83 and 1.93 (BE restart of BDF2 at the start: O(dt^2) per period)
    assert np.all(np.abs(order - 2.0) < 0.25), (dist, order)


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["be", "sdirk2"])
def test_trivial_multiplier_one_step_schemes(comm, scheme):
    """One-step schemes: with fixed steps the discrete map of whole steps conserves the
    flow direction of its modified equation; the deviation comes from the partial last
    step (length l <= dt), so it falls at least at the order p, with a coefficient that
    depends on l/dt. Measured (4 modes, cycle at eps1 = 533 / 529, dt = 1e-2 ... 1.25e-3):
    BE 2.7e-7, 5.5e-8, 9.2e-9, 1.7e-9 (orders 2.3 ... 2.6); SDIRK2 3.2e-9, 6.6e-10,
    1.0e-10, 3.1e-13 (2.3, 2.7, 8.4). Asserted: order > p - 0.25 for every halving.
    """
    sc = Scene.default().replace(**MODAL4, dt=5e-3, scheme=scheme)
    br = continue_orbits(comm, sc, ds=0.3, ds_max=0.3, max_points=2)
    o = br.orbits[-1]
    dts = [1e-2, 5e-3, 2.5e-3, 1.25e-3]
    dist, guess = [], (o.x, o.T)
    for dt in dts:
        orb = ShootingProblem(comm, sc.replace(dt=dt)).solve(*guess, o.eps1)
        guess = (orb.x, orb.T)
        dist.append(orb.trivial_distance)
    order = _slopes(np.array(dts), np.array(dist))
    p = {"be": 1, "sdirk2": 2}[scheme]
    assert np.all(order > p - 0.25), (dist, order)


# ---------------------------------------------------------------------- saltation
def test_saltation_matrix_of_a_switched_linear_flow():
    """x' = (1, a) for x1 < 0 and (1, b) after: the map over T has Jacobian [[1,0],[b-a,1]]."""
    a, b, T = 0.3, -1.7, 2.0

    def flow(x):  # crosses x1 = 0 at t_e = -x1
        te = -x[0]
        return np.array([x[0] + T, x[1] + a * te + b * (T - te)])

    x0 = np.array([-0.5, 0.2])
    h = 1e-6
    J = np.column_stack([(flow(x0 + h * e) - flow(x0 - h * e)) / (2 * h) for e in np.eye(2)])
    S = saltation([1.0, a], [1.0, b], [1.0, 0.0])
    # the flows on both sides have identity Jacobians, so the monodromy is S itself
    assert np.allclose(S, [[1.0, 0.0], [b - a, 1.0]], rtol=0, atol=1e-15)
    assert np.allclose(J, S, rtol=0, atol=1e-9)  # FD of an affine map: round-off 1e-10
    with pytest.raises(ArithmeticError, match="grazes"):
        saltation([0.0, 1.0], [1.0, 1.0], [1.0, 0.0])


def _fd_monodromy(pb: ShootingProblem, x, T, eps1, h: float = 1e-7) -> np.ndarray:
    cols = []
    for j in range(pb.n):
        d = np.zeros(pb.n)
        d[j] = h * pb.xscale[j]
        cols.append((pb.flow(x + d, T, eps1)[0] - pb.flow(x - d, T, eps1)[0]) / (2 * d[j]))
    return np.column_stack(cols)


def test_set_valued_monodromy_includes_the_saltation_of_its_events(comm):
    """Set-valued stick-slip at 800: located stop and start events on the orbit."""
    sc = Scene.default().replace(**MODAL4, dt=5e-3, friction="set-valued")
    pb = ShootingProblem(comm, sc)
    x0, T0 = pb.guess_from_run(800.0, tau=30.0)
    orb = pb.solve(x0, T0, 800.0)
    assert orb.stats["zdot_min"] == 0.0 and 0.2 < orb.stats["stick_fraction"] < 0.4
    _xT, M, _f, _g = pb.jacobian(orb.x, orb.T, 800.0)
    tl = pb.tangent(800.0)
    assert tl.events == 2  # slip-to-stop, stick-to-slip
    S = pb.xscale
    scaled = S[None, :] / S[:, None]
    Mfd = _fd_monodromy(pb, orb.x, orb.T, 800.0)
    err = np.max(np.abs((M - Mfd) * scaled)) / np.max(np.abs(M * scaled))
    # central FD with relative step 1e-7: measured 9.7e-8
    assert err < 1e-6, err
    # Without the events' terms (δh_e at the located step, the shifted grid at T) the
    # monodromy misses the discrete saltation: measured 4.2e-4 (7.7e-5, 2.9e-5 at
    # dt = 2.5e-3, 1.25e-3). Small, because in the limit these terms cancel here: the
    # continuous saltation of the stop is the jump map zdot := 0 alone (f+ - f- is
    # along zdot) and that of the start is I (the field is continuous, F0 p = m0 h_F).
    tl.with_events = False
    try:
        _xT, M0, _f0, _g0 = pb.jacobian(orb.x, orb.T, 800.0)
    finally:
        tl.with_events = True
    err0 = np.max(np.abs((M0 - Mfd) * scaled)) / np.max(np.abs(M * scaled))
    assert err0 > 4e-5, err0
    # the cycle forgets its state in the stick: one multiplier ~1, the rest ~0
    assert orb.stable and abs(orb.leading) < 1e-6
    # Taylor test through both events
    rem = _taylor(pb, orb.x, orb.T, 800.0, TAYLOR_EPS)
    assert np.all(np.abs(_slopes(TAYLOR_EPS, rem) - 2.0) < 0.015), rem  # measured 2.2e-3


@pytest.mark.slow
def test_set_valued_trivial_multiplier_falls_with_dt(comm):
    """SDIRK2 on the set-valued cycle (2 modes): |mu - 1| measured 4.8e-4, 1.1e-4, 2.7e-5,
    5.8e-6 for dt = 1e-2 ... 1.25e-3 (order 2.1, 2.0, 2.2). The coefficient depends on
    where the events and the period's end fall within a step (docs/bifurcation.md)."""
    sc = Scene.default().replace(model="modal", modes=2, dt=1e-2, scheme="sdirk2",
                                 friction="set-valued")  # fmt: skip
    pb = ShootingProblem(comm, sc)
    guess = pb.guess_from_run(800.0, tau=30.0)
    dts = [1e-2, 5e-3, 2.5e-3, 1.25e-3]
    dist = []
    for dt in dts:
        orb = ShootingProblem(comm, sc.replace(dt=dt)).solve(*guess, 800.0)
        guess = (orb.x, orb.T)
        dist.append(orb.trivial_distance)
    order = _slopes(np.array(dts), np.array(dist))
    assert np.all(np.abs(order - 2.0) < 0.5), (dist, order)


# ---------------------------------------------------------------------- input
@pytest.mark.parametrize(
    "change, monodromy, message",
    [
        ({"scheme": "etd1", "model": "modal"}, "exact", "scheme = 'etd1'"),
        ({"coupling": "staggered"}, "exact", "coupling = 'staggered'"),
        ({"friction": "set-valued"}, "fd", "set-valued"),
        ({}, "adjoint", "monodromy"),
    ],
)
def test_unsupported_combinations_are_parameter_errors(comm, change, monodromy, message):
    with pytest.raises(ParameterError, match=message):
        ShootingProblem(comm, Scene.default().replace(**change), monodromy=monodromy)


@pytest.mark.skip_in_parallel
def test_shoot_reports_the_trivial_distance(tmp_path, capsys):
    """`fe-frog shoot` prints |mu - 1| and writes it to orbit.json (in-process)."""
    import json

    from fe_frog.cli import main

    out = tmp_path / "shoot"
    rc = main(["shoot", "--set", 'model="modal"', "--set", "modes=4", "--set", "dt=1e-2",
               "--tau-guess", "15", "--out", str(out)])  # fmt: skip
    assert rc == 0
    d = json.loads((out / "orbit.json").read_text())
    assert d["monodromy"] == "exact"
    assert d["trivial_distance"] == pytest.approx(
        abs(complex(*d["trivial_multiplier"]) - 1.0), rel=1e-12
    )
    assert f"|mu - 1| = {d['trivial_distance']:.2e}" in capsys.readouterr().out
