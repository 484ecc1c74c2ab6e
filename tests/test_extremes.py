"""Stability at the extremes of the parameters, the step and the mesh.

Every corner either completes with a result that passes the checks below, or stops
early with a documented diagnosis (:class:`~fe_frog.engine.coupler.RunStopped` status
``runaway``, ``step-too-large``, ``dt-underflow`` or ``non-finite``, with a message).
The expected outcome of each corner is stated (measured, and explained), so a corner
cannot pass by stopping for the wrong reason. Never a NaN or an overflow.

Checks after every accepted step (θ0 = 0 unless stated, h_T = 1 for τ > 0):

* every reported scalar is finite;
* θ obeys the maximum principle for its data: min θ ≥ 0 (θ0 ≥ 0, h_T ≥ 0, frictional
  flux ≥ 0) and max θ ≤ max(max θ0, sup (h_T + g/Bi)) over the past: at a wall maximum
  the Robin condition (15) gives Bi θ ≤ Bi h_T + g. With lumped P1 mass both hold
  discretely (an M-matrix); the round-off allowance is 1e-13;
* p ≥ 0; no overshoot on the Robin jump (the same upper bound at the first steps);
* the scheme-consistent energy balance R = ∫θ − ∫θ0 − W − Q (W, Q integrated by the
  scheme's own stage weights, the StepInfo.energy_residual; a trapezoid-rule W, Q would
  close only to O(dt²) and is not used) closes to round-off: exact algebraically, each
  step adds the round-off of its stage solves, ≈ eps (|∫θ| + c ‖Kt‖ ‖θ‖₁), ‖Kt‖ ~ 4/h².
  Asserted: |R| ≤ 4 eps Σ_steps (max|∫θ| + 2 dt (cells·degree)² max θ). Measured: 4e-16
  per step at dt = 2e-3 (about one ulp of ∫θ ≈ 2), 3e-13 per step at dt = 10 on 32
  cells. The scaled residual (÷ max(1, |W| + |Q|, |∫θ|)) measured ≤ 1.0e-12 in every
  fast corner; it reaches 1e-12 only where little heat is exchanged over many steps
  (ε1 = 1: 5000 steps at |W| + |Q| ≈ 2).

Lumped mass is the default because of the discrete maximum principle; the last tests
measure what consistent mass and P2 do instead.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fe_frog.config.scene import Scene
from fe_frog.engine.coupler import RunStopped
from fe_frog.models.fe.problem import FrogSlider1D

BASE = [("outputs", ["series"]), ("fields", False), ("plots", False), ("checkpoint", False),
        ("cells", 32)]
SV = [("friction", "set-valued"), ("scheme", "sdirk2"), ("adaptive", True)]
DIAGNOSES = {"runaway", "step-too-large", "dt-underflow", "non-finite"}
ROUNDOFF = 1e-13
ENERGY_TOL = 1e-12  # the scaled residual of a long run whose exchanged heat grows with τ
GAMMA = Scene.default().groups["gamma"]


def run_checked(comm, extra):
    """Run a scene with the invariant checks after every step; returns what happened."""
    scene = Scene.default([*BASE, *extra])
    pb = FrogSlider1D(comm, scene)
    Bi = scene.groups["Bi"]
    eps, n_dof = np.finfo(float).eps, scene["cells"] * scene["degree"]
    bound = max(pb.now.theta.max()[1], 0.0)  # max θ0 (the data)
    theta0_min = pb.now.theta.min()[1]
    out = {"status": "completed", "message": "", "steps": 0, "theta_min": math.inf,
           "theta_excess": -math.inf, "p_min": math.inf, "energy": 0.0, "stick_zdot": 0.0,
           "dW_stick": 0.0, "last": None, "energy_abs": 0.0, "energy_bound": 0.0}
    try:
        for info in pb.evolve():
            out["steps"] += 1
            vals = (info.z, info.zdot, info.p, info.theta_wall, info.F, info.energy_residual)
            assert all(math.isfinite(x) for x in vals), vals
            g = max(pb.now.g, pb.prev.g, 0.0)
            bound = max(bound, pb.h_T(info.tau) + (g / Bi if Bi > 0 else math.inf))
            out["theta_min"] = min(out["theta_min"], pb.now.theta.min()[1])
            out["theta_excess"] = max(out["theta_excess"], pb.now.theta.max()[1] - bound)
            out["p_min"] = min(out["p_min"], info.p)
            out["energy"] = max(out["energy"], abs(info.energy_residual))
            E, now = pb.th.integral(pb.now.theta), pb.now
            out["energy_abs"] = abs((E - pb.E0) - ((now.W + now.Q) + (now.Wc + now.Qc)))
            t_max = max(pb.now.theta.max()[1], 1.0)
            out["energy_bound"] += 4 * eps * (max(abs(E), 1.0) + 2 * info.dt * n_dof**2 * t_max)
            assert out["energy_abs"] <= out["energy_bound"], out
            if info.stick:
                out["stick_zdot"] = max(out["stick_zdot"], abs(info.zdot))
                out["dW_stick"] = max(out["dW_stick"], abs(pb.now.dW) if not info.event else 0)
            out["last"] = info
    except RunStopped as exc:
        out["status"], out["message"] = exc.status, str(exc)
    out["fallbacks"] = pb.counters.extra.get("monotone_fallbacks", 0)
    pb.destroy()
    out["bound"] = bound
    scale = max(bound, 1.0)
    # the checks of every run (up to the stop, for a diagnosed run)
    if theta0_min >= 0.0:
        assert out["theta_min"] >= -ROUNDOFF * scale, out
    assert out["theta_excess"] <= ROUNDOFF * scale, out
    assert out["p_min"] >= -ROUNDOFF * scale, out

    assert out["stick_zdot"] == 0.0 and out["dW_stick"] == 0.0  # set-valued stick is exact
    assert out["status"] == "completed" or (out["status"] in DIAGNOSES and out["message"])
    return out


#: (id, scene, expected status). Fast representatives of every corner.
CORNERS = [
    # Bi from 1e-3 to 1e3: insulated (heat stays in, p grows, the body brakes to rest)
    # and isothermal walls (θ(±1) pinned near h_T + g/Bi).
    ("Bi=1e-3", [("Bi", 1e-3), ("tau_end", 10.0)], "completed"),
    ("Bi=1e-3 set-valued", [("Bi", 1e-3), ("tau_end", 10.0), *SV], "completed"),
    ("Bi=1e3", [("Bi", 1e3), ("tau_end", 10.0)], "completed"),
    ("Bi=1e3 set-valued", [("Bi", 1e3), ("tau_end", 10.0), *SV], "completed"),
    # ε1 from 1 (heavy body) to 1e5 (light body, stiff body stage)
    ("eps1=1", [("eps1", 1.0), ("tau_end", 10.0)], "completed"),
    ("eps1=1e5", [("eps1", 1e5), ("tau_end", 5.0)], "completed"),
    ("eps1=1e5 set-valued", [("eps1", 1e5), ("tau_end", 5.0), *SV], "completed"),
    # ε0 down to 1e-8: F'(0) = 2 F0/ε0 = 2.4e7, the implicit body stage has no limit
    ("eps0=1e-8", [("eps0", 1e-8), ("tau_end", 5.0)], "completed"),
    ("eps0=1e-8 adaptive", [("eps0", 1e-8), ("tau_end", 5.0), ("scheme", "sdirk2"),
                            ("adaptive", True)], "completed"),
    # velocity drive with ν = 2 > 1: exponential growth until the runaway stop
    ("velocity nu=2", [("drive", "velocity"), ("law", "coulomb"), ("fc", 0.1),
                       ("zdot_drive", 2 * 5 / (GAMMA * 0.1)), ("tau_end", 40.0),
                       ("scheme", "sdirk2"), ("adaptive", True)], "runaway"),
    # the same with backward Euler and dt = 1 > 1/s1: no admissible implicit stage
    ("velocity nu=2 dt=1", [("drive", "velocity"), ("law", "coulomb"), ("fc", 0.1),
                            ("zdot_drive", 2 * 5 / (GAMMA * 0.1)), ("tau_end", 40.0),
                            ("scheme", "be"), ("dt", 1.0)], "step-too-large"),
    # dt much larger than the thermal time (1, and h^2 = 1e-3): heat only, and rest
    ("dt=10 heat only be", [("m0", 0.0), ("dt", 10.0), ("output_dtau", 10.0),
                            ("tau_end", 100.0), ("scheme", "be")], "completed"),
    ("dt=10 heat only bdf2", [("m0", 0.0), ("dt", 10.0), ("output_dtau", 10.0),
                              ("tau_end", 100.0)], "completed"),
    ("dt=10 heat only sdirk2", [("m0", 0.0), ("dt", 10.0), ("output_dtau", 10.0),
                                ("tau_end", 100.0), ("scheme", "sdirk2")], "completed"),
    ("dt=10 case 3 rest", [("m0", 0.1), ("dt", 10.0), ("output_dtau", 10.0),
                           ("tau_end", 100.0), ("friction", "set-valued")], "completed"),
    # ... and with friction heating (case 4): the coupled stage amplifies p > 2x per step
    ("dt=2 case 4", [("dt", 2.0), ("output_dtau", 2.0), ("tau_end", 40.0)], "step-too-large"),
    # adaptive with a huge dt_max: steps grow far past the thermal time at rest
    ("adaptive dt_max=50 case 3", [("m0", 0.1), ("dt_max", 50.0), ("tau_end", 400.0),
                                   ("output_dtau", 100.0), *SV], "completed"),
    # the adaptive stepper may not go below dt_min (the Robin jump needs ~3e-6)
    ("dt_min=1e-4", [("dt_min", 1e-4), ("tau_end", 1.0), *SV], "dt-underflow"),
    # 1 or 2 cells
    ("cells=1", [("cells", 1), ("tau_end", 10.0)], "completed"),
    ("cells=1 set-valued", [("cells", 1), ("tau_end", 10.0), *SV], "completed"),
    ("cells=2", [("cells", 2), ("tau_end", 10.0)], "completed"),
    ("cells=2 set-valued", [("cells", 2), ("tau_end", 10.0), *SV], "completed"),
    # absurd load (h_F ~ 1e300): the body stage has no solution at any step; diagnosed
    ("h_F=1e300 tau", [("h_F", "1e300*tau"), ("tau_end", 1.0)], "step-too-large"),
]


@pytest.mark.parametrize(("extra", "expected"), [c[1:] for c in CORNERS],
                         ids=[c[0] for c in CORNERS])
def test_corner(comm, extra, expected):
    out = run_checked(comm, extra)
    if dict(extra).get("dt", 2e-3) <= 0.2:  # second-order steps stay in bounds: no fallback
        assert out["fallbacks"] == 0
    assert out["status"] == expected, out["message"]
    assert out["steps"] >= 1 or expected != "completed"


def test_large_dt_reaches_the_exact_stationary_states(comm):
    """dt = 10 ≫ 1: L-stable schemes land on the discrete stationary state, which P1
    represents exactly: θ ≡ 1 without friction, and at rest in case 3 p = 1 (eq. 32 with
    v_st = 0, ν = 0). BDF2 and SDIRK2 overshoot the data bound on the Robin jump at this
    step (max θ = 1.025 and 1.20, measured before the fix); those steps are redone with
    backward Euler (counted), so the maximum principle holds."""
    for extra, p_st in (([("m0", 0.0)], 1.0), ([("m0", 0.1), ("friction", "set-valued")], 1.0)):
        for scheme in ("be", "bdf2", "sdirk2"):
            out = run_checked(comm, [*extra, ("dt", 10.0), ("output_dtau", 10.0),
                                     ("tau_end", 200.0), ("scheme", scheme)])
            assert out["last"].p == pytest.approx(p_st, abs=1e-12)
            assert out["last"].theta_wall == pytest.approx(1.0, abs=1e-12)
            assert out["last"].zdot == 0.0 or extra[0][1] == 0.0
            assert (out["fallbacks"] > 0) == (scheme != "be")


@pytest.mark.parametrize("margin", [1e-3, 1e-9])
def test_static_threshold(comm, margin):
    """m0 just below / above F0 p at rest with θ0 = h_T = 1 (p ≡ 1): stick forever / slip.

    Set-valued: exact at any margin. The regularized law (44) cannot hold a load above
    max F(ż) = f(v* ε0) = F0 − 5.8e-7 (paper notes §8): between that and F0 it creeps away,
    so it is checked only at the 1e-3 margin.
    """
    F0 = 0.12
    for fr in ("set-valued", "regularized"):
        if fr == "regularized" and margin < 1e-5:
            continue
        extra = [("theta0", 1.0), ("tau_end", 10.0), ("friction", fr), ("scheme", "sdirk2"),
                 ("adaptive", True)]
        below = run_checked(comm, [*extra, ("m0", F0 * (1 - margin))])
        above = run_checked(comm, [*extra, ("m0", F0 * (1 + margin))])
        assert below["status"] == above["status"] == "completed"
        if fr == "set-valued":
            assert below["last"].stick and below["last"].zdot == 0.0
            assert below["last"].p == pytest.approx(1.0, abs=1e-13)  # θ ≡ 1 exactly
            assert not above["last"].stick or above["last"].tau > 1.0
        else:  # creep at |ż| < ε0 (F = m0 at the root of the regularized law)
            assert abs(below["last"].zdot) < 1e-4
        assert above["last"].z > 1.0  # the body slid away


def test_consistent_mass_undershoots_and_lumped_does_not(comm):
    """The reason lumped mass is the default: on the Robin jump at τ = 0 with small steps
    (dt ≪ h²) consistent P1 mass gives θ < 0 near the walls (measured -2.7e-3 at dt = 1e-4,
    h = 1/32); lumped mass stays ≥ 0."""
    got = {}
    for mass in ("lumped", "consistent"):
        sc = Scene.default([*BASE, ("mass", mass), ("scheme", "be"), ("dt", 1e-4),
                            ("tau_end", 0.002), ("output_dtau", 0.002)])
        pb = FrogSlider1D(comm, sc)
        got[mass] = min(pb.now.theta.min()[1] for _ in pb.evolve())
        pb.destroy()
    assert got["lumped"] >= 0.0
    assert got["consistent"] < -1e-3


def test_p2_lumped_undershoot_is_small_and_bounded(comm):
    """P2 has no discrete maximum principle even lumped (its stiffness is not an
    M-matrix): measured min θ = -3.6e-4 with adaptive steps of 3e-6 on the jump
    (64 cells). Documented, and bounded here by 1e-3."""
    out = {"min": math.inf}
    sc = Scene.default([*BASE, ("degree", 2), ("cells", 64), ("scheme", "sdirk2"),
                        ("adaptive", True), ("tau_end", 0.5)])
    pb = FrogSlider1D(comm, sc)
    for _ in pb.evolve():
        out["min"] = min(out["min"], pb.now.theta.min()[1])
    pb.destroy()
    assert -1e-3 < out["min"] < 0.0


def test_long_run_energy_balance_does_not_drift(comm):
    """τ_end = 100 (fast version of the τ_end = 1000 test below).

    The balance closes per step to round-off of the step (eps |∫θ|): the absolute
    residual grows at most linearly in the number of steps, and its scaled value stays
    flat (no drift of W, Q themselves: they are compensated sums).
    """
    _energy_drift(comm, 100.0)


@pytest.mark.slow
def test_tau_end_1000_energy_balance_does_not_drift(comm):
    _energy_drift(comm, 1000.0)


def _energy_drift(comm, tau_end):
    sc = Scene.default([*BASE, ("cells", 64), ("tau_end", tau_end), ("output_dtau", 10.0), *SV])
    pb = FrogSlider1D(comm, sc)
    E_max, rows = 0.0, []
    for info in pb.evolve():
        E = pb.th.integral(pb.now.theta)
        E_max = max(E_max, abs(E))
        if info.milestone:
            now = pb.now
            absolute = (E - pb.E0) - ((now.W + now.Q) + (now.Wc + now.Qc))
            rows.append((info.tau, pb.counters.steps, absolute, info.energy_residual))
    pb.destroy()
    tau, steps, absolute, scaled = (np.array(c) for c in zip(*rows, strict=True))
    # round-off bound of the per-step closure: 4 eps max|∫θ| per step (measured 1.5e-16 E)
    assert np.all(np.abs(absolute) <= 4 * np.finfo(float).eps * E_max * steps)
    assert np.abs(scaled).max() <= ENERGY_TOL
    half = tau > tau_end / 2
    assert np.abs(scaled[half]).max() <= 3.0 * np.abs(scaled[~half]).max() + 1e-15


# --------------------------------------------------------------------------------------
# slow: the full sweeps over the corners
# --------------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("Bi", [1e-3, 1e-2, 1e-1, 1.0, 10.0, 1e2, 1e3])
@pytest.mark.parametrize("fr", [[("scheme", "bdf2")], SV])
def test_sweep_Bi(comm, Bi, fr):
    assert run_checked(comm, [("Bi", Bi), ("tau_end", 40.0), *fr])["status"] == "completed"


@pytest.mark.slow
@pytest.mark.parametrize("eps1", [1.0, 10.0, 100.0, 1e3, 1e4, 1e5])
@pytest.mark.parametrize("fr", [[("scheme", "bdf2")], SV])
def test_sweep_eps1(comm, eps1, fr):
    assert run_checked(comm, [("eps1", eps1), ("tau_end", 20.0), *fr])["status"] == "completed"


@pytest.mark.slow
@pytest.mark.parametrize("eps0", [1e-2, 1e-4, 1e-6, 1e-8])
@pytest.mark.parametrize("scheme", ["be", "bdf2", "sdirk2"])
def test_sweep_eps0(comm, eps0, scheme):
    out = run_checked(comm, [("eps0", eps0), ("tau_end", 20.0), ("scheme", scheme)])
    assert out["status"] == "completed"


@pytest.mark.slow
@pytest.mark.parametrize("cells", [1, 2])
@pytest.mark.parametrize("fr", [[("scheme", "bdf2")], [("scheme", "be")], SV])
def test_sweep_cells(comm, cells, fr):
    out = run_checked(comm, [("cells", cells), ("tau_end", 40.0), *fr])
    assert out["status"] == "completed"


@pytest.mark.slow
@pytest.mark.parametrize("nu", [1.1, 2.0, 10.0, 100.0])
def test_sweep_velocity_drive(comm, nu):
    """p ≈ e^(s1 τ)/(ν − 1) passes 1e6 before τ = 400 (ν = 1.1: s1 = 0.19; at ν = 1.01,
    s1 ≈ 0.02, it would need τ ≈ 500)."""
    zd = nu * 5 / (GAMMA * 0.1)
    out = run_checked(comm, [("drive", "velocity"), ("law", "coulomb"), ("fc", 0.1),
                             ("zdot_drive", zd), ("tau_end", 400.0), ("scheme", "sdirk2"),
                             ("adaptive", True)])
    assert out["status"] == "runaway"

