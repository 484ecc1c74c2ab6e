"""The coupled transient: temporal order, a clean start, and the stationary state of section 5."""

from __future__ import annotations

import numpy as np
import pytest

from fe_frog.config.scene import Scene
from fe_frog.models.fe.problem import FrogSlider1D
from fe_frog.studies.verification import CASE1, slope
from fe_frog.studies.verification import coupled_final_state as _final


@pytest.fixture(scope="module")
def reference(comm):
    # converged reference: SDIRK2 at dt = 6.25e-5 (8x below the finest test step)
    return _final(comm, 6.25e-5, "sdirk2")


@pytest.mark.parametrize(
    ("scheme", "coupling", "order"),
    [("be", "implicit", 1.0), ("bdf2", "implicit", 2.0), ("sdirk2", "implicit", 2.0),
     ("bdf2", "fixed-point", 2.0),
     # a one-pass lagged coupling is first order whatever the scheme
     ("bdf2", "staggered", 1.0)],
)  # fmt: skip
def test_coupled_order(comm, reference, scheme, coupling, order):
    dts = np.array([0.004, 0.002, 0.001, 0.0005])
    err = np.array([np.abs(_final(comm, dt, scheme, coupling) - reference) for dt in dts])
    # per component: z, zdot, p. Measured for bdf2: 1.87, 2.00, 1.98 (z still approaches 2
    # from below here: the backward-Euler start adds a dt^2 term of the other sign)
    for k in range(3):
        rate = slope(dts, err[:, k])
        assert rate == pytest.approx(order, abs=0.15), (k, rate)


@pytest.mark.parametrize("scheme", ["be", "bdf2", "sdirk2"])
def test_start_does_not_ring_on_the_robin_jump(comm, scheme):
    """θ(x, 0) = 0 and h_T = 1 for τ > 0, with dt = 50 h^2: no undershoot, no oscillation."""
    sc = Scene.default([("dt", 0.05), ("tau_end", 0.5), ("cells", 64), ("scheme", scheme),
                        ("outputs", ["series"]), ("m0", 0.0)])  # fmt: skip
    pb = FrogSlider1D(comm, sc)
    walls, mins = [], []
    for info in pb.evolve():
        walls.append(info.theta_wall)
        mins.append(comm.allreduce(pb.now.theta.array_r.min(initial=np.inf), op=_min()))
    pb.destroy()
    assert min(mins) >= -1e-14  # discrete maximum principle (lumped mass)
    assert np.all(np.diff(walls) > 0.0)  # wall temperature rises monotonically towards h_T
    assert max(walls) <= 1.0 + 1e-14


def _min():
    from mpi4py import MPI

    return MPI.MIN


def test_long_transient_reaches_the_stationary_state(comm):
    """Case 4 at eps1 = 400 (below the bistable window, paper notes §13), tau_end = 150.

    Section 5: v_st = 27.8, p_st = theta_st = 2.45. Re s1 = -0.118, so after tau = 150
    the perturbation has decayed by e^-17.7. The stationary θ is uniform, which P1
    represents exactly, so the FE state must equal the root of (33) closely.
    """
    sc = Scene.default([("eps1", 400.0), ("tau_end", 150.0), ("dt", 0.005),
                        ("scheme", "bdf2"), ("outputs", ["series"]),
                        ("output_dtau", 10.0), ("cells", 16)])  # fmt: skip
    pb = FrogSlider1D(comm, sc)
    for _ in pb.evolve():
        pass
    zd, p, wall = pb.now.zd, pb.now.p, 0.5 * pb.now.wall
    pb.destroy()
    # the paper's printed digits
    assert zd == pytest.approx(27.8, abs=0.05)
    assert p == pytest.approx(2.45, abs=0.005)
    assert wall == pytest.approx(p, rel=1e-6)
    # the exact root of (33) for this friction law: F(v) (1 + γ m0 v / Bi) = m0
    g = sc.groups
    F = sc.friction(zd)
    assert F * (1 + g["gamma"] * g["m0"] * zd / g["Bi"]) == pytest.approx(g["m0"], rel=1e-6)
    nu = g["gamma"] * F * zd / g["Bi"]
    assert p == pytest.approx(1 / (1 - nu), rel=1e-6)


@pytest.mark.mpi
def test_fixed_point_subiterations_converge_to_the_implicit_coupling(comm):
    """Sub-iterating heat -> elasticity -> pressure -> body reaches the exact coupling."""
    a = _final(comm, 0.002, "sdirk2", "implicit")
    b = _final(comm, 0.002, "sdirk2", "fixed-point")
    assert np.max(np.abs(a - b) / np.abs(a)) < 1e-10  # coupling_tol = 1e-12 on g
    c = _final(comm, 0.002, "sdirk2", "staggered")
    assert np.max(np.abs(a - c) / np.abs(a)) > 1e-5  # while one lagged pass is not


@pytest.mark.mpi
def test_fixed_point_gives_up_with_a_diagnosis(comm):
    """Too few sub-iterations for a long step: the run stops, it does not drift."""
    from fe_frog.engine.coupler import RunStopped

    sc = Scene.default([*CASE1, ("dt", 0.05), ("tau_end", 2.0), ("coupling", "fixed-point"),
                        ("coupling_max_iter", 2), ("coupling_tol", 1e-14)])  # fmt: skip
    pb = FrogSlider1D(comm, sc)
    with pytest.raises(RunStopped, match="fixed-point coupling did not converge"):
        for _ in pb.evolve():
            pass
    pb.destroy()
