"""Verification studies: the code behind both the tests and ``make verify``.

Each study returns plain numbers (errors, fitted slopes, measured rates); the tests
assert on them and ``tools/verify.py`` writes them into ``docs/verification.md``.
Every function is collective over ``comm``.
"""

from __future__ import annotations

import numpy as np

from fe_frog.analysis import stability
from fe_frog.analysis.diagnostics import diagnose
from fe_frog.config.scene import Scene

__all__ = [
    "CASE1",
    "converged_cycle",
    "coupled_final_state",
    "cycle_metrics",
    "fe_vs_linear",
    "heat_mms_error",
    "pressure_errors",
    "richardson",
    "slope",
]

# ---------------------------------------------------------------- helpers


def slope(x, y) -> float:
    """Least-squares slope of log y against log x."""
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


def richardson(coarse: float, fine: float, ratio: float = 2.0, order: float = 2.0) -> float:
    """Richardson extrapolation of two values at steps ``h`` and ``h/ratio`` (error ∝ h^order).

    ``fine + (fine - coarse)/(ratio^order - 1)``; its distance from ``fine`` estimates the
    error of ``fine``.
    """
    return fine + (fine - coarse) / (ratio**order - 1.0)


def _run_to_end(comm, scene: Scene):
    """Build the scene's model (its ``model`` key) and run it; (model, rows of τ, z, ż, p, θ)."""
    from fe_frog.run import make_model

    pb = make_model(comm, scene)
    rows = [(i.tau, i.z, i.zdot, i.p, i.theta_wall) for i in pb.evolve()]
    return pb, np.array(rows)


# ---------------------------------------------------------------- heat MMS

MMS_MU, MMS_BI, MMS_TAU = 2.0, 5.0, 0.4


def heat_mms_error(comm, cells: int, degree: int, dt: float, scheme: str,
                   mass: str = "consistent") -> tuple[float, float]:  # fmt: skip
    """L2 error of θ and error of p at τ = 0.4 for θ = exp(−μ²τ) cos(μx), μ = 2, Bi = 5.

    The Robin data of (15) for this θ is q(τ) = exp(−μ²τ)(Bi cos μ − μ sin μ). Velocity
    drive with ż = 0 switches the frictional flux off and h_T = q/Bi carries the data,
    so the run goes through exactly the stage solves of a production run.
    """
    from fe_frog.fem._dolfinx import fem, ufl
    from fe_frog.models.fe.problem import FrogSlider1D

    mu, bi, tau = MMS_MU, MMS_BI, MMS_TAU
    q = f"exp(-{mu**2}*tau)*({bi}*cos({mu}) - {mu}*sin({mu}))/{bi}"
    scene = Scene.default(
        [("Bi", bi), ("drive", "velocity"), ("zdot_drive", 0.0), ("h_T", q),
         ("theta0", f"cos({mu}*x)"), ("cells", cells), ("degree", degree), ("mass", mass),
         ("dt", dt), ("scheme", scheme), ("tau_end", tau), ("output_dtau", tau),
         ("outputs", ["series"])]
    )  # fmt: skip
    pb = FrogSlider1D(comm, scene)
    for _ in pb.evolve():
        pass
    th = pb.update_fields()["theta"]
    x = ufl.SpatialCoordinate(pb.msh)
    exact = ufl.exp(-(mu**2) * tau) * ufl.cos(mu * x[0])
    err2 = fem.assemble_scalar(fem.form((th - exact) ** 2 * ufl.dx(degree=2 * degree + 4)))
    p_err = abs(pb.now.p - np.exp(-(mu**2) * tau) * np.sin(mu) / mu)
    pb.destroy()
    return float(np.sqrt(comm.allreduce(err2))), float(p_err)


# ---------------------------------------------------------------- pressure


def _pressure_theta(x):
    return np.exp(2.0 * x[0]) + np.cos(3.0 * x[0])


#: ½ ∫_{-1}^{1} (e^{2x} + cos 3x) dx: eq. (9) of the continuous field of _pressure_theta
PRESSURE_EXACT = 0.5 * (np.sinh(2.0) + 2.0 * np.sin(3.0) / 3.0)


def pressure_errors(comm, cells: int, degree: int) -> dict[str, float]:
    """Reaction vs eq. (9) of θ_h, and the pointwise wall stress vs the exact p.

    Returns the two wall reactions, ½∫θ_h, the pointwise −σ_xx(±1) and their relative
    error against the continuous p, for θ = e^{2x} + cos 3x interpolated on the mesh.
    """
    from fe_frog.fem._dolfinx import fem, ufl
    from fe_frog.fem.elasticity import Elasticity
    from fe_frog.fem.heat import Heat
    from fe_frog.fem.mesh import interval

    msh, tags = interval(comm, cells)
    V = fem.functionspace(msh, ("Lagrange", degree))
    ds = ufl.Measure("ds", domain=msh, subdomain_data=tags)
    heat, el = Heat(V, ds, 5.0), Elasticity(V, tags)
    th = fem.Function(V)
    th.interpolate(_pressure_theta)
    u = el.solve(th.x.petsc_vec)
    el.u.x.scatter_forward()
    r_left, r_right = el.reactions(u, th.x.petsc_vec)
    s_left, s_right = el.pointwise_wall_stress(el.u, th)
    out = {
        "reaction_left": r_left,
        "reaction_right": -r_right,
        "eq9": 0.5 * heat.integral(th.x.petsc_vec),
        "pointwise_left": -s_left,
        "pointwise_right": -s_right,
    }
    out["pointwise_rel_error"] = max(
        abs(out["pointwise_left"] - PRESSURE_EXACT), abs(out["pointwise_right"] - PRESSURE_EXACT)
    ) / PRESSURE_EXACT
    out["reaction_minus_eq9"] = max(
        abs(out["reaction_left"] - out["eq9"]), abs(out["reaction_right"] - out["eq9"])
    )
    el.destroy()
    heat.destroy()
    return out


# ---------------------------------------------------------------- coupled order

#: Case 1 of section 5 (m0 = 0.14, Bi = 20): decays to steady sliding, a smooth transient.
CASE1 = (("m0", 0.14), ("Bi", 20.0), ("eps1", 800.0), ("cells", 32), ("outputs", ["series"]))


def coupled_final_state(comm, dt: float, scheme: str, coupling: str = "implicit",
                        tau_end: float = 4.0) -> np.ndarray:  # fmt: skip
    """(z, ż, p) at τ_end of case 1 from rest."""
    scene = Scene.default([*CASE1, ("dt", dt), ("scheme", scheme), ("tau_end", tau_end),
                           ("output_dtau", tau_end), ("coupling", coupling)])  # fmt: skip
    pb, _ = _run_to_end(comm, scene)
    out = np.array([pb.now.z, pb.now.zd, pb.now.p])
    pb.destroy()
    return out


# ---------------------------------------------------------------- FE vs (41)


def _peaks(t, y):
    """Local maxima of y refined by a parabola through three samples."""
    i = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    a, b, c = y[i - 1], y[i], y[i + 1]
    d = 0.5 * (a - c) / (a - 2 * b + c)
    return t[i] + d * (t[i + 1] - t[i]), b - 0.25 * (a - c) * d


def fe_vs_linear(comm, eps1: float, *, dt: float = 0.005, cells: int = 32,
                 delta: float = 1e-4, tau_end: float = 50.0) -> dict:  # fmt: skip
    """Growth rate and frequency of a small perturbation of case 4's stationary state.

    Starts at (θ_st, v_st + delta), runs SDIRK2 with P2, and measures σ and ω of
    ż − v_st from its peaks after τ = 10 (the fast heat modes have died out).
    Returns the measured σ, ω, the leading root s1 of (41) and the largest |ż − v_st|.
    """
    base = Scene.default([("eps1", eps1)])
    g = base.groups
    states = stability.stationary_solutions(base.friction, m0=g["m0"], Bi=g["Bi"], gamma=g["gamma"])
    (st,) = [s for s in states if s.v_st > 1.0]  # case 4: one sliding state, v_st = 27.8
    s1 = stability.leading_roots(st, eps1)[0]
    scene = base.replace(theta0=st.theta_st, zdot0=st.v_st + delta, tau_end=tau_end, dt=dt,
                         cells=cells, degree=2, scheme="sdirk2", outputs=["series"],
                         output_dtau=tau_end)  # fmt: skip
    pb, rows = _run_to_end(comm, scene)
    pb.destroy()
    t, y = rows[:, 0], rows[:, 2] - st.v_st
    m = t > 10.0
    tp, yp = _peaks(t[m], y[m])
    return {
        "sigma": float(np.polyfit(tp, np.log(yp), 1)[0]),
        "omega": float(2 * np.pi / np.mean(np.diff(tp))),
        "s1": complex(s1),
        "peaks": int(tp.size),
        "max_abs_perturbation": float(np.abs(y[m]).max()),
    }


# ---------------------------------------------------------------- limit cycle


def cycle_metrics(comm, scene: Scene) -> dict:
    """Period, max ż and max p of the attractor reached by ``scene`` (tail diagnosis)."""
    pb, rows = _run_to_end(comm, scene)
    steps = pb.counters.steps
    pb.destroy()
    d = diagnose(rows[:, 0], rows[:, 2], rows[:, 3], rows[:, 4], eps0=scene.friction.eps0)
    return {
        "regime": d["regime"],
        "period": d.get("period"),
        "zdot_max": d["amplitudes"]["zdot_max"],
        "p_max": d["amplitudes"]["p_max"],
        "steps": steps,
    }


def converged_cycle(eps1: float = 800.0, *, modes: int = 32, dt: float = 2e-3,
                    tau_end: float = 60.0) -> dict:  # fmt: skip
    """Case 4's attractor from rest, converged: the reference the tests compare cycles with.

    Computed independently of the FE discretization: the Robin-eigenmode model (28) with
    ``modes`` modes (error M⁻⁵ in p; M = 32 and 64 differ by 4e-10 in the period), SDIRK2
    (second order) at ``dt`` and ``dt/2``, Richardson-extrapolated to dt → 0 with order 2.
    Runs on COMM_SELF (no DOLFINx; the compiled loop where it can be built).

    Returns:
        ``period``, ``zdot_max``, ``p_max`` extrapolated, and ``error``: for each, the
        relative distance between the extrapolated and the finer run (an upper estimate
        of the extrapolated value's error; measured 4e-8 for the period at ε1 = 800
        with the defaults, where a run at dt/4 agrees with the extrapolation to 3e-8).
    """
    from mpi4py import MPI

    keys = ("period", "zdot_max", "p_max")
    runs = []
    for step in (dt, dt / 2):
        sc = Scene.default([("model", "modal"), ("modes", modes), ("scheme", "sdirk2"),
                            ("dt", step), ("eps1", eps1), ("tau_end", tau_end),
                            ("outputs", ["series"]), ("output_dtau", 1.0)])  # fmt: skip
        m = cycle_metrics(MPI.COMM_SELF, sc)
        if m["regime"] != "stick-slip" or m["period"] is None:
            raise RuntimeError(f"converged_cycle: no stick-slip cycle at eps1 = {eps1}")
        runs.append(m)
    out = {k: richardson(runs[0][k], runs[1][k]) for k in keys}
    out["error"] = {k: abs(out[k] / runs[1][k] - 1.0) for k in keys}
    return out
