"""Periodic orbits by shooting: the stick-slip cycle, Floquet multipliers, the Hopf branch."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from fe_frog.analysis import stability
from fe_frog.analysis.arclength import (
    continue_orbits,
    locate_fold,
    stop_at_grazing,
    stop_at_stability_change,
)
from fe_frog.analysis.shooting import ShootingProblem
from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.studies import verification as studies

#: The cheap discretization of the branch tests: 16 Robin modes, BDF2, dt = 5e-3 (its
#: stick-slip period at ε1 = 800 is 1.4e-5 below the converged one of
#: studies.converged_cycle).
MODAL = {"model": "modal", "modes": 16, "dt": 5e-3}


@pytest.fixture(scope="module")
def hopf():
    """The Hopf point of case 4 from (41): ``eps_tilde`` and ``omega`` (critical_eps1).

    test_stability.py holds it to the paper's section 6 (ε̃ = 586.5, s = ±1.29i).
    """
    sc = Scene.default()
    g = sc.groups
    (crit,) = stability.critical_eps1(sc.friction, g["m0"], g["Bi"], g["gamma"])
    return crit


def _diagnosis(scene: Scene, tau_end: float) -> dict:
    from mpi4py import MPI

    from fe_frog.analysis.diagnostics import diagnose
    from fe_frog.models import make_coupler

    m = make_coupler(MPI.COMM_SELF, scene.replace(outputs=["series"], fields=False))
    rows = [(0.0, m.now.zd, m.now.p, 0.5 * m.now.wall)]
    for i in m.evolve(tau_end=tau_end):
        rows.append((i.tau, i.zdot, i.p, i.theta_wall))
    m.destroy()
    a = np.array(rows)
    d = diagnose(a[:, 0], a[:, 1], a[:, 2], a[:, 3])
    assert d["regime"] == "stick-slip"
    return d


@pytest.mark.parametrize(
    "change, message",
    [
        ({"coupling": "staggered"}, "coupling = 'staggered'"),  # exact monodromy: implicit only
        ({"drive": "velocity", "zdot_drive": 1.0}, "drive = 'force'"),
        ({"adaptive": True, "scheme": "sdirk2"}, "adaptive = false"),
        ({"h_F": "1 - exp(-tau)"}, "autonomous"),
        ({"model": "auto"}, "use fe, modal or lumped"),
    ],
)
def test_shooting_rejects_what_it_cannot_do(comm, change, message):
    with pytest.raises(ParameterError, match=message):
        ShootingProblem(comm, Scene.default().replace(**change))


def test_equilibrium_and_its_monodromy_match_eq41(comm, hopf):
    """At the stationary state, the FD monodromy over T0 has the eigenvalues exp(s T0)."""
    sc = Scene.default().replace(**MODAL)
    pb = ShootingProblem(comm, sc)
    x_eq = pb.equilibrium(400.0)
    # eq. (33): v_st = 27.797, p_st = 2.4542 (the discrete equilibrium is exact)
    assert x_eq[-1] == pytest.approx(pb.state.v_st, rel=1e-10)
    assert pb.pressure(x_eq) == pytest.approx(pb.state.p_st, rel=1e-10)
    T0 = 2 * math.pi / hopf.omega
    for eps1, tol in ((400.0, 5e-4), (800.0, 1e-3)):
        _w, mult, _c = pb.hopf_plane(eps1, T0, x_eq)
        s = stability.leading_roots(pb.state, eps1, n=2)
        want = np.sort_complex(np.exp(s * T0))
        got = np.sort_complex(mult[:2])
        # BDF2 at dt = 5e-3 moves s by O((|s| dt)^2) ~ 1e-5 relative, over T0; measured
        # 5.1e-5 (ε1 = 400) and 1.5e-4 (800)
        assert np.max(np.abs(got - want) / np.abs(want)) < tol
        assert abs(mult[2]) < 1e-6  # the other roots of (41) have Re s < -15


def test_stable_stick_slip_cycle_at_800(comm):
    """Shooting = time stepping on the same (16-cell FE) discretization; multipliers ~ 0."""
    sc = Scene.default().replace(cells=16)
    pb = ShootingProblem(comm, sc)
    x0, T0 = pb.guess_from_run(800.0, tau=40.0)
    orb = pb.solve(x0, T0, 800.0)
    d = _diagnosis(sc, 40.0)
    # the BE restart of BDF2 at the section changes one step by O(dt^2): measured 1.9e-8
    assert orb.T == pytest.approx(d["period"], rel=1.5e-7)
    # the converged period (Robin modes, extrapolated to dt -> 0, to 4e-8): 16 P1 cells
    # are measured 7.3e-5 above it
    ref = studies.converged_cycle(800.0)
    assert orb.T == pytest.approx(ref["period"], rel=1e-4)
    assert orb.residual < 1e-10
    assert orb.stable
    # the stick phase resets the state: every nontrivial multiplier is ~e^{-mu_2^2 t_stick};
    # from the exact (tangent-linear) monodromy: measured max 1.2e-11
    assert np.all(np.abs(orb.nontrivial) < 1.2e-10)
    # the trivial one is 1 up to the time step at the regularized stick transitions
    # (measured 5.4e-3; it falls with dt, test_floquet.py)
    assert abs(orb.trivial - 1.0) < 0.02
    st = orb.stats
    assert st["zdot_min"] < pb.eps0 < st["zdot_max"]
    # it sticks for part of the cycle, as the time-stepped run does: measured 0.294 (ż < ε0
    # on the orbit) against 0.315 (the diagnosis's own stick threshold)
    assert 0.1 < st["stick_fraction"] == pytest.approx(d["stick_fraction"], abs=0.05)


@pytest.mark.slow
def test_stable_cycle_at_800_fe_default(comm):
    """The FE default discretization (64 P1, BDF2, dt 2e-3): shooting = time stepping, and
    the period is converged."""
    sc = Scene.default()
    pb = ShootingProblem(comm, sc)
    x0, T0 = pb.guess_from_run(800.0, tau=40.0)
    orb = pb.solve(x0, T0, 800.0)
    assert orb.T == pytest.approx(_diagnosis(sc, 40.0)["period"], rel=1e-5)
    # against the converged period of studies.converged_cycle: the 64-cell time-stepped
    # period (τ = 60) is measured 2.6e-6 above it
    assert orb.T == pytest.approx(studies.converged_cycle(800.0)["period"], rel=2e-5)
    assert np.all(np.abs(orb.nontrivial) < 1e-3)
    assert abs(orb.trivial - 1.0) < 0.02


def test_unstable_cycles_born_at_the_hopf_point(comm, hopf):
    """Subcritical Hopf: small unstable cycles below eps_tilde, A^2 ~ eps_tilde - eps1."""
    sc = Scene.default().replace(**MODAL)
    br = continue_orbits(comm, sc, ds=0.02, ds_max=0.02, max_points=3)
    orbs = br.orbits
    assert len(orbs) == 3
    eps = np.array([o.eps1 for o in orbs])
    amp = np.array([o.amplitude for o in orbs])
    assert np.all(eps < hopf.eps_tilde) and np.all(np.diff(eps) < 0) and np.all(np.diff(amp) > 0)
    for o in orbs:
        assert not o.stable and o.leading.imag == 0.0 and o.leading.real > 1.0
        # smooth cycles, exact monodromy: measured 1.4e-7 ... 2.9e-7 (the time step)
        assert abs(o.trivial - 1.0) < 3e-6
        assert o.stats["stick_fraction"] == 0.0
    lead = np.array([o.leading.real for o in orbs])
    assert np.all(np.diff(lead) > 0)  # -> 1 as the cycle shrinks onto the Hopf point
    # eps1 = eps_h - c A^2: the intercept is the Hopf point of (41); measured 0.0092 above
    # it (the discretization: 16 modes, BDF2 at dt = 5e-3)
    c = np.polyfit(amp**2, eps, 1)
    assert c[0] < 0
    assert c[1] == pytest.approx(hopf.eps_tilde, abs=0.05)
    # A ∝ (ε̃ − ε1)^(1/2): measured slope 0.49944
    slope = np.polyfit(np.log(c[1] - eps), np.log(amp), 1)[0]
    assert slope == pytest.approx(0.5, abs=5e-3)
    # the frequency tends to Im s of (41) at ε̃: measured 5.7e-6 relative
    om = 2 * math.pi / np.array([o.T for o in orbs])
    om0 = np.polyval(np.polyfit(amp**2, om, 1), 0.0)
    assert om0 == pytest.approx(hopf.omega, rel=5e-5)


@pytest.mark.slow
def test_fold_of_cycles_ends_the_bistable_window(comm):
    """Unstable (from Hopf) and stable (from 800) branches meet at the fold; time stepping
    from the stable cycle stays on it just above the fold and leaves it just below."""
    sc = Scene.default().replace(**MODAL)
    pb = ShootingProblem(comm, sc)
    unstable = continue_orbits(comm, sc, problem=pb, ds=0.02, stop=stop_at_grazing(pb.eps0))
    # followed until it (nearly) grazes zdot = 0: measured zdot_min = 3.9e-3 at the end
    assert unstable.orbits[-1].stats["zdot_min"] < 0.01
    assert all(not o.stable for o in unstable.orbits)
    x0, T0 = pb.guess_from_run(800.0, tau=60.0)
    start = pb.solve(x0, T0, 800.0)
    stable = continue_orbits(comm, sc, problem=pb, start=start, direction=-1, ds=0.1,
                             ds_max=0.1, stop=stop_at_stability_change(True), max_points=200)
    fold = locate_fold(unstable, stable)
    e_f = fold["eps1"]
    # paper notes §13: from rest, runs from about 440 up end on the cycle
    assert 430.0 < e_f < 445.0
    assert fold["eps1_grazing"] == pytest.approx(e_f, abs=0.5)
    assert fold["unstable_side"]["leading_multiplier"] > 1.0
    assert abs(fold["stable_side"]["leading_multiplier"]) < 1.0
    # time stepping from the stable cycle nearest the fold
    near = min((o for o in stable.orbits if o.stable), key=lambda o: o.eps1)
    for eps1, stays in ((e_f + 1.0, True), (e_f - 1.0, False)):
        m = pb.model(eps1)
        pb.set_state(m, near.x)
        zd = []
        for info in m.evolve(tau_end=300.0):
            zd.append(info.zdot)
        tail = np.array(zd[-len(zd) // 5 :])
        assert (tail.max() - tail.min() > 10.0) == stays


@pytest.mark.slow
@pytest.mark.serial
def test_bifurcation_demo_quick(tmp_path, hopf):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    r = subprocess.run([sys.executable, str(ROOT / "demos" / "bifurcation.py"), "--quick",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=1800,
                       env={**env, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"})  # fmt: skip
    assert r.returncode == 0, r.stderr
    for name in ("bifurcation.png", "continuation.csv", "orbits.csv", "stationary.csv"):
        assert (tmp_path / name).stat().st_size > 0
    assert f"Hopf eps_tilde = {hopf.eps_tilde:.3f}" in r.stdout  # the value of (41)


@pytest.mark.serial
def test_cli_shoot(tmp_path):
    import json

    from conftest import run_cli

    r = run_cli("shoot", "--set", 'model="modal"', "--set", "dt=5e-3", "--set", "eps1=700",
                "--out", str(tmp_path))  # fmt: skip
    assert r.returncode == 0, r.stderr
    orb = json.loads((tmp_path / "orbit.json").read_text())
    assert orb["eps1"] == pytest.approx(700.0, rel=1e-12) and orb["stable"]
    # the period of time stepping (τ = 60) on the same discretization: measured 1.7e-7
    d = _diagnosis(Scene.default().replace(model="modal", dt=5e-3, eps1=700.0), 60.0)
    assert orb["T"] == pytest.approx(d["period"], rel=1.5e-6)
    assert "stable: leading multiplier" in r.stdout


@pytest.mark.mpi
def test_continuation_up_and_down_shows_the_hysteresis_window(comm, shared_tmp):
    """Continuation in ε1 (fe_frog.studies.continuation): at ε1 = 500, between the fold of cycles
    (located by test_fold_of_cycles_ends_the_bistable_window between 430 and 445) and the
    subcritical Hopf ε̃ (computed here from (41)), the
    upward chain stays on the stationary state and the downward chain on the stick-slip
    cycle; below the fold both chains are stationary, above ε̃ both are on the cycle."""
    from fe_frog.studies.continuation import (
        classify,
        hysteresis_edges,
        hysteresis_spec,
        run_hysteresis,
    )

    sc = Scene.default()
    g = sc.groups
    (crit,) = stability.critical_eps1(sc.friction, g["m0"], g["Bi"], g["gamma"])
    eps_tilde = crit.eps_tilde
    eps = (400.0, 500.0, 800.0)
    assert eps[0] < 430.0 and 445.0 < eps[1] < eps_tilde < eps[2]
    spec = hysteresis_spec(eps, scene={"modes": 8, "dt": 1e-2},
                           settle={"chunk": 50.0, "tau_max": 600.0})  # fmt: skip
    res = run_hysteresis(comm, shared_tmp / "hyst", spec)
    up = {r["eps1"]: classify(r) for r in res["up"]}
    down = {r["eps1"]: classify(r) for r in res["down"]}
    assert up == {400.0: "stationary", 500.0: "stationary", 800.0: "cycle"}, up
    assert down == {800.0: "cycle", 500.0: "cycle", 400.0: "stationary"}, down
    edges = hysteresis_edges(res)
    assert (edges["up_last_stationary"], edges["up_first_cycle"]) == (500.0, 800.0)
    assert (edges["down_last_cycle"], edges["down_first_stationary"]) == (500.0, 400.0)
