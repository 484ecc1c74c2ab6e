"""Pseudo-arclength continuation of periodic orbits in ε1, and the fold of cycles.

A branch point is a solution u = (x, T, ε1) of the shooting equations (*) of
:mod:`fe_frog.analysis.shooting`. :func:`continue_orbits` follows the branch of cycles
born at the Hopf point ε̃ by pseudo-arclength continuation in (x, T, ε1), starting on
the critical eigenplane of the equilibrium's monodromy, through the fold of cycles
(where ε1 turns and a multiplier passes +1) onto the stable stick-slip branch. The time
stepping cannot see the unstable part of this branch. Each step is an Euler predictor
along the tangent (the null vector of the bordered Jacobian) and a Newton corrector on
(*) plus the arclength condition. :func:`locate_fold` finds the fold on the branches;
:func:`stop_at_grazing` and :func:`stop_at_stability_change` are stop rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fe_frog.analysis.shooting import Orbit, ShootingError, ShootingProblem
from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError

__all__ = [
    "Branch",
    "BranchPoint",
    "continue_orbits",
    "locate_fold",
    "stop_at_grazing",
    "stop_at_stability_change",
]


@dataclass
class BranchPoint:
    """A point of a continued branch: the orbit and its arclength."""

    orbit: Orbit
    s: float


@dataclass
class Branch:
    """A continued branch of periodic orbits and why the continuation stopped."""

    points: list[BranchPoint]
    stop_reason: str = ""

    @property
    def orbits(self) -> list[Orbit]:
        """The orbits in continuation order."""
        return [b.orbit for b in self.points]

    def column(self, name: str) -> np.ndarray:
        """One quantity along the branch: an Orbit attribute or a key of its stats."""
        out = []
        for o in self.orbits:
            v = getattr(o, name) if hasattr(o, name) else o.stats[name]
            out.append(v)
        return np.array(out)


def stop_at_grazing(eps0: float, factor: float = 10.0):
    """A stop rule: the orbit reaches ż ≤ factor·ε0 (it grazes the stick zone of (44))."""

    def stop(o: Orbit) -> str | None:
        if o.stats["zdot_min"] <= factor * eps0:
            return f"grazing: zdot_min = {o.stats['zdot_min']:.3g} <= {factor:g} eps0"
        return None

    return stop


def stop_at_stability_change(stable: bool):
    """A stop rule: the orbit's stability differs from ``stable``."""

    def stop(o: Orbit) -> str | None:
        if o.stable != stable:
            return f"stability changed at eps1 = {o.eps1:.6g} (leading multiplier {o.leading:.3g})"
        return None

    return stop


def continue_orbits(
    comm,
    scene: Scene,
    *,
    start: Orbit | None = None,
    direction: int = -1,
    eps_stop: tuple[float, float] = (300.0, 820.0),
    ds: float = 0.05,
    ds_max: float = 0.4,
    ds_min: float = 1e-4,
    max_points: int = 80,
    tol: float = 1e-8,
    trivial_tol: float = 0.05,
    stop=None,
    callback=None,
    problem: ShootingProblem | None = None,
) -> Branch:
    """A branch of periodic orbits by pseudo-arclength continuation in (x, T, ε1).

    Without ``start`` the branch born at the Hopf point is followed: it starts at the
    exact ε̃ of eq. (41) (:func:`fe_frog.analysis.stability.critical_eps1_of`) on the critical
    eigenplane of the equilibrium's monodromy. With ``start`` (a solved orbit) the
    branch through it is followed in the direction of ε1 given by ``direction``.
    Steps are measured in the weighted norm of (θ/p_st, ż/v_st, T/T, ε1/ε1) and
    adapted (grown after an easy corrector, halved after a failed one). The
    continuation stops when ε1 leaves ``eps_stop``, after ``max_points`` orbits, when
    the step falls below ``ds_min``, when ``stop(orbit)`` returns a reason (see
    :func:`stop_at_grazing`, :func:`stop_at_stability_change`), or when the trivial
    multiplier is off 1 by more than ``trivial_tol`` (the time discretization then no
    longer resolves the orbit: that happens where a cycle grazes ż = 0 and crosses the
    band |ż| < ε0 of (44) inside one time step, see docs/bifurcation.md). Collective
    over ``comm``.
    """
    pb = problem or ShootingProblem(comm, scene)
    n = pb.n
    if start is None:
        from fe_frog.analysis import stability
        crit = stability.critical_eps1_of(pb.state)
        eps_h, omega = crit.eps_tilde, crit.omega
        if not (0 < eps_h < math.inf) or omega is None:
            raise ParameterError(f"continuation: the state has no Hopf point ({crit.verdict})")
        T0 = 2 * math.pi / omega
        x_eq = pb.equilibrium(eps_h)
        w, _mult, _crit = pb.hopf_plane(eps_h, T0, x_eq)
        # the virtual first point: the equilibrium at the Hopf point, tangent along w
        u = np.concatenate([x_eq, [T0, eps_h]])
        t = np.concatenate([w, [0.0, 0.0]])
    else:
        u = np.concatenate([start.x, [start.T, start.eps1]])
        _xT, M, f, gcol = pb.jacobian(start.x, start.T, start.eps1, want_eps=True)
        J = _bordered(pb, M, f, gcol)
        W = _weights_full(pb, u)
        _U, _S, Vt = np.linalg.svd(J / W[None, :])
        t = pb._bcast(Vt[-1] / W)
        if np.sign(t[-1]) != np.sign(direction):
            t = -t
    t /= _wnorm(pb, t, u)
    points: list[BranchPoint] = []
    s_total = 0.0
    h = ds
    reason = f"max_points = {max_points} reached"
    while len(points) < max_points:
        pred = u + h * t
        try:
            sol, J, it, orbit = _correct(pb, pred, t, u, tol=tol)
        except (ShootingError, np.linalg.LinAlgError, ArithmeticError, RuntimeError) as exc:
            h *= 0.5
            if h < ds_min:
                reason = (f"step below ds_min = {ds_min:g} after eps1 = {u[-1]:.6g} "
                          f"({type(exc).__name__}: {exc})")  # fmt: skip
                break
            continue
        if abs(orbit.trivial - 1.0) > trivial_tol:
            reason = (f"trivial multiplier {orbit.trivial.real:.4g} at eps1 = {orbit.eps1:.6g}: "
                      "monodromy not trustworthy")  # fmt: skip
            break
        s_total += h
        # the new tangent: null vector of the (n+1) x (n+2) Jacobian, oriented along t
        W2 = _weights_full(pb, sol) ** 2
        Jt = np.vstack([J, t * W2])
        rhs = np.zeros(n + 2)
        rhs[-1] = 1.0
        tn = pb._bcast(np.linalg.solve(Jt, rhs))
        tn /= _wnorm(pb, tn, sol)
        if tn @ (t * W2) < 0:
            tn = -tn
        u, t = sol, tn
        points.append(BranchPoint(orbit, s_total))
        if callback is not None:
            callback(orbit)
        why = stop(orbit) if stop is not None else None
        if why:
            reason = why
            break
        if not eps_stop[0] <= orbit.eps1 <= eps_stop[1]:
            reason = f"eps1 = {orbit.eps1:.6g} left {eps_stop}"
            break
        h = min(h * (1.4 if it <= 3 else 1.0 if it <= 5 else 0.6), ds_max)
    return Branch(points, reason)


def _bordered(pb: ShootingProblem, M, f, gcol) -> np.ndarray:
    n = pb.n
    J = np.zeros((n + 1, n + 2))
    J[:n, :n] = M - np.eye(n)
    J[:n, n] = f
    J[:n, n + 1] = gcol
    J[n, :n] = pb.grad_s
    return J


def _weights_full(pb: ShootingProblem, u: np.ndarray) -> np.ndarray:
    return pb._weights(u[-2], u[-1])


def _wnorm(pb: ShootingProblem, d: np.ndarray, u: np.ndarray) -> float:
    return float(np.linalg.norm(d * _weights_full(pb, u)))


def _correct(pb: ShootingProblem, pred, t, u_prev, *, tol, maxit: int = 8):
    """Newton on (*) plus the arclength condition from the predictor ``pred``."""
    n = pb.n
    u = pred.copy()
    W2 = _weights_full(pb, u_prev) ** 2
    last = math.inf
    for it in range(1, maxit + 1):
        x, T, eps = u[:n], u[n], u[n + 1]
        if not (T > 0 and eps > 0):
            raise ShootingError("continuation left T > 0, eps1 > 0")
        xT, M, f, gcol = pb.jacobian(x, T, eps, want_eps=True)
        r = np.concatenate([xT - x, [pb.pressure(x) - pb.p_ref, (t * W2) @ (u - pred)]])
        J = _bordered(pb, M, f, gcol)
        A = np.vstack([J, t * W2])
        d = pb._bcast(np.linalg.solve(A, -r))
        u = u + d
        step = _wnorm(pb, d, u)
        if step < tol:
            x, T, eps = u[:n], u[n], u[n + 1]
            xT, M, f, gcol = pb.jacobian(x, T, eps, want_eps=True)
            J = _bordered(pb, M, f, gcol)
            orbit = pb.finish(x, T, eps, M, f, it, pb.residual(x, xT))
            return u, J, it, orbit
        if it >= 3 and step > 0.5 * last:
            break
        last = step
    raise ShootingError(f"corrector did not converge (last step {step:.2e})")


def locate_fold(*branches: Branch) -> dict | None:
    """The fold of cycles: where the branches of cycles reach their smallest ε1.

    Two kinds are told apart. A *smooth* fold is an interior minimum of ε1 along one
    branch (refined by a parabola through its three points in arclength; the leading
    real multiplier passes +1 there). A *corner* is a minimum at the end of the
    branches: the unstable cycles born at the Hopf point graze ż = 0 and meet the
    stable stick-slip cycles there (the multiplier jumps). For a corner, ε1 at
    grazing is also extrapolated linearly in ż_min → 0 from the three unstable orbits
    with the smallest ż_min > 0.

    Returns:
        A dict with ``eps1`` (for a corner: the smaller of the grazing extrapolation and
        the smallest ε1 of any orbit, ``eps1_min_orbit``), ``kind`` (``smooth``,
        ``corner``, or ``not reached`` when the branches stopped before grazing: ``eps1``
        is then only an upper bound), ``T``, ``zdot_amp``,
        the nearest stable and unstable orbits (``stable_side``, ``unstable_side``: ε1,
        leading multiplier, stick fraction, ż_min), ``eps1_grazing``; None without orbits.
    """
    all_pts = [(b, i) for b in branches for i in range(len(b.points))]
    if not all_pts:
        return None
    b, i = min(all_pts, key=lambda bi: bi[0].points[bi[1]].orbit.eps1)
    o = b.points[i].orbit
    out = {"eps1": o.eps1, "kind": "corner", "T": o.T, "zdot_amp": o.amplitude}
    if 0 < i < len(b.points) - 1:
        pts = b.points[i - 1 : i + 2]
        s = np.array([p.s for p in pts])
        e = np.array([p.orbit.eps1 for p in pts])
        c = np.polyfit(s - s[1], e, 2)
        if c[0] > 0:
            sf = -c[1] / (2 * c[0])

            def at(vals, sf=sf, s=s):
                return float(np.polyval(np.polyfit(s - s[1], vals, 2), sf))

            out.update(kind="smooth", eps1=float(np.polyval(c, sf)),
                       T=at([p.orbit.T for p in pts]),
                       zdot_amp=at([p.orbit.amplitude for p in pts]),
                       leading_multiplier=at([p.orbit.leading.real for p in pts]))  # fmt: skip
    orbits = [p.orbit for bb in branches for p in bb.points]
    for name, sel in (("stable_side", True), ("unstable_side", False)):
        side = [q for q in orbits if q.stable == sel]
        if side:
            q = min(side, key=lambda q: q.eps1)
            out[name] = {"eps1": q.eps1, "T": q.T, "leading_multiplier": q.leading.real,
                         "leading_abs": abs(q.leading), "trivial": q.trivial.real,
                         "stick_fraction": q.stats["stick_fraction"],
                         "zdot_min": q.stats["zdot_min"], "zdot_amp": q.amplitude}  # fmt: skip
    # near grazing eps1 is linear in zdot_min (measured: below ~2 % of the swing of zdot)
    uns = sorted((q for q in orbits
                  if not q.stable and 0 < q.stats["zdot_min"] < 0.02 * q.amplitude),
                 key=lambda q: q.stats["zdot_min"])[:3]  # fmt: skip
    if len(uns) == 3:
        zm = np.array([q.stats["zdot_min"] for q in uns])
        ee = np.array([q.eps1 for q in uns])
        out["eps1_grazing"] = float(np.polyval(np.polyfit(zm, ee, 1), 0.0))
    out["eps1_min_orbit"] = o.eps1
    if out["kind"] == "corner":
        if "eps1_grazing" in out:
            out["eps1"] = min(out["eps1_grazing"], o.eps1)  # the corner lies at grazing
        else:  # the branches stopped before they met: an upper bound only
            out["kind"] = "not reached"
    return out
