"""Periodic orbits by shooting and their Floquet multipliers.

A periodic orbit of the discretized frog-slider is a fixed point of the time-T map of
the coupler, φ_T. The state is x = (θ, ż): the backend's temperature vector (N FE
dofs, or the modal vector [q, a_1..a_M]) and the velocity; z is cyclic and left
out. The unknowns (x, T) solve

    φ_T(x) − x = 0,    s(x) = p(θ) − p_ref = 0,                       (*)

where the phase condition s fixes the point of the orbit on the section p = p_ref
(default p_st of eq. (32), which every cycle of case 4 crosses). Newton's method uses
the bordered Jacobian [[M − I, f], [∇s, 0]]. The monodromy matrix M = ∂φ_T/∂x,
f = ∂φ_T/∂T and ∂φ_T/∂ε1 are, by default (``monodromy = "exact"``), the derivatives
of the discrete map itself: the tangent-linear model of every stage, the body's
implicit solve included, stepped along one integration (:mod:`fe_frog.analysis.floquet`), with
the saltation of the located stick/slip events of set-valued friction. With
``monodromy = "fd"`` they are finite differences (N + 1 integrations of one period,
spread over the ranks of ``comm``; the last, partial step repeated δ longer for f).
The Floquet multipliers are the eigenvalues of M at the solution; one of them belongs
to the flow direction and is 1 for the exact flow (reported as ``trivial``, the
eigenvalue whose eigenvector is closest to f, and ``trivial_distance`` = |μ − 1|: the
time discretization's error, O(dt^p) on smooth orbits; docs/bifurcation.md).

The discrete map is the scene's time scheme with its fixed step dt; a multistep
scheme (BDF2) is restarted with one backward-Euler step at the start of every
integration (its history is not part of x), a change of O(dt²) in one step per period.

:mod:`fe_frog.analysis.arclength` follows these orbits in ε1 (pseudo-arclength
continuation, from the Hopf point through the fold of cycles).

The force drive and constant loads (an autonomous system) are required; friction is
regularized (44) or set-valued (then a step that meets an event ends there and the
steps after it keep dt from the event on); the models are ``fe``, ``modal`` and
``lumped``.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError

__all__ = [
    "Orbit",
    "ShootingError",
    "ShootingProblem",
]


class ShootingError(RuntimeError):
    """Newton's method for a periodic orbit did not converge."""


@dataclass
class Orbit:
    """A periodic orbit of the discrete model.

    Attributes:
        eps1: ε1.
        T: period.
        x: the state (θ vector, ż) on the section p = p_ref.
        multipliers: every eigenvalue of the monodromy matrix, by decreasing modulus.
        trivial: the multiplier of the flow direction (1 for the exact map).
        iterations: Newton iterations.
        residual: max |φ_T(x) − x| (scaled) at the solution.
        stats: ż, p and θ(±1) extremes over the orbit, stick fraction (|ż| ≤ ε0).
        monodromy: how the monodromy was computed (``exact`` or ``fd``).
    """

    eps1: float
    T: float
    x: np.ndarray
    multipliers: np.ndarray
    trivial: complex
    iterations: int
    residual: float
    stats: dict = field(default_factory=dict)
    monodromy: str = "exact"

    @property
    def trivial_distance(self) -> float:
        """|μ_trivial − 1|: the time discretization's error in the flow direction.

        With the exact monodromy it is the discrete map's own, O(dt^p) on smooth
        orbits (docs/bifurcation.md says what limits it on stick-slip orbits).
        """
        return float(abs(self.trivial - 1.0))

    @property
    def nontrivial(self) -> np.ndarray:
        """The multipliers without the trivial one."""
        k = int(np.argmin(np.abs(self.multipliers - self.trivial)))
        return np.delete(self.multipliers, k)

    @property
    def leading(self) -> complex:
        """The nontrivial multiplier of largest modulus."""
        return complex(self.nontrivial[0])

    @property
    def stable(self) -> bool:
        """Every nontrivial multiplier inside the unit circle."""
        return bool(abs(self.leading) < 1.0)

    @property
    def amplitude(self) -> float:
        """Peak-to-peak ż over the orbit."""
        return self.stats["zdot_max"] - self.stats["zdot_min"]

    def to_dict(self) -> dict:
        """JSON-ready summary (complex numbers as [re, im])."""
        return {
            "eps1": self.eps1, "T": self.T, "stable": self.stable,
            "leading_multiplier": [self.leading.real, self.leading.imag],
            "trivial_multiplier": [self.trivial.real, self.trivial.imag],
            "trivial_distance": self.trivial_distance, "monodromy": self.monodromy,
            "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers[:8]],
            "iterations": self.iterations, "residual": self.residual, **self.stats,
        }  # fmt: skip


class _Saved:
    """A copy of a coupler's dynamic state (for a rollback of the last step)."""

    def __init__(self, model) -> None:
        th = model.th
        self.now, self.prev = th.vector(), th.vector()
        self.model = model

    def save(self) -> None:
        m = self.model
        m.th.combine(self.now, [(1.0, m.now.theta)])
        m.th.combine(self.prev, [(1.0, m.prev.theta)])
        self.scal = ({k: getattr(m.now, k) for k in _SCAL}, {k: getattr(m.prev, k) for k in _SCAL})
        self.rest = (m.tau, m.dt_prev, m.dt_next, m.mode)

    def restore(self) -> None:
        m = self.model
        m.th.combine(m.now.theta, [(1.0, self.now)])
        m.th.combine(m.prev.theta, [(1.0, self.prev)])
        for snap, d in ((m.now, self.scal[0]), (m.prev, self.scal[1])):
            for k, v in d.items():
                setattr(snap, k, v)
        m.tau, m.dt_prev, m.dt_next, m.mode = self.rest


def _scalar_fields() -> tuple[str, ...]:
    from dataclasses import fields

    from fe_frog.engine.coupler import Snapshot

    return tuple(f.name for f in fields(Snapshot) if f.name != "theta")


_SCAL = _scalar_fields()


class ShootingProblem:
    """The shooting equations (*) of the module docstring for a scene.

    Args:
        comm: communicator over which the finite-difference columns are spread (each
            rank runs its own serial copy of the model; every rank returns the same).
        scene: the scene (model, discretization, scheme, dt; ε1 is an unknown of the
            continuation and a parameter of :meth:`solve`).
        p_ref: the section p = p_ref (default: p_st of the stationary state).
        fd_rel: relative finite-difference step (``monodromy = "fd"``).
        monodromy: ``"exact"`` (default): M, ∂φ/∂T and ∂φ/∂ε1 from the tangent-linear
            model of the discrete step (:mod:`fe_frog.analysis.floquet`), including the located
            stick/slip events of set-valued friction; ``"fd"``: finite differences
            (N + 1 integrations spread over ``comm``; regularized friction only).
    """

    def __init__(self, comm, scene: Scene, *, p_ref: float | None = None,
                 fd_rel: float = 1e-7, monodromy: str = "exact") -> None:  # fmt: skip
        v = scene.values
        if v["model"] not in ("fe", "modal", "lumped"):
            raise ParameterError(f"shooting: model = {v['model']!r}; use fe, modal or lumped")
        if monodromy not in ("exact", "fd"):
            raise ParameterError(f"shooting: monodromy = {monodromy!r}; use 'exact' or 'fd'")
        from fe_frog.physics.walls import walls_active

        if walls_active(v):  # the wall layers and h(p) are not in the tangent-linear model
            raise ParameterError(
                "shooting: the thermal-contact options (Bi_contact, Bi_gap_law, heat_partition, "
                "wall) are not in its state or tangent-linear model; run fe-frog run instead"
            )
        self.set_valued = v["friction"] == "set-valued"
        if self.set_valued and monodromy == "fd":
            raise ParameterError("shooting with friction = 'set-valued' needs "
                                 "monodromy = 'exact' (the saltation of its events)")  # fmt: skip
        if v["drive"] != "force":
            raise ParameterError("shooting needs drive = 'force'")
        if v["adaptive"]:
            raise ParameterError("shooting needs fixed steps: adaptive = false")
        for k in ("h_T", "h_F"):
            if v[k] not in ("step", 1, 1.0):
                raise ParameterError(f"shooting needs an autonomous system: {k} = 'step'")
        if monodromy == "exact":
            from fe_frog.analysis.floquet import check_supported

            check_supported(v)
        self.comm = comm
        self.scene = scene.replace(outputs=["series"], fields=False, plots=False,
                                   checkpoint=False, tau_end=1e6)  # fmt: skip
        self.dt = float(v["dt"])
        self.fd_rel = fd_rel
        self.monodromy = monodromy
        from fe_frog.analysis import stability
        g = scene.groups
        states = [s for s in stability.stationary_solutions(
            scene.friction, m0=g["m0"], Bi=g["Bi"], gamma=g["gamma"])
            if s.zone not in ("regularization", "stick")]  # fmt: skip
        if not states:
            raise ParameterError("shooting: no sliding stationary state (33) for this scene")
        self.state = max(states, key=lambda s: s.v_st)
        self.v_st, self.p_st = self.state.v_st, self.state.p_st
        self.p_ref = self.p_st if p_ref is None else float(p_ref)
        self._models: OrderedDict = OrderedDict()
        self._tls: dict = {}
        m = self.model(float(g["eps1"]))
        self._coords = m.th.gather(m.now.theta)[0]
        self.n = self._coords.size + 1
        self.eps0 = scene.friction.eps0
        # scales: θ entries by p_st, ż by v_st (finite differences, norms)
        self.xscale = np.full(self.n, self.p_st)
        self.xscale[-1] = max(self.v_st, 1.0)
        e = np.zeros(self.n)
        self.grad_s = np.empty(self.n)  # p is linear in θ: ∇s by unit vectors
        for j in range(self.n):
            e[:] = 0.0
            e[j] = 1.0
            self.grad_s[j] = self._pressure_of(m, e)
        self.grad_s[-1] = 0.0

    # ------------------------------------------------------------------ models and states
    def model(self, eps1: float):
        """A serial model at ε1 (cached)."""
        key = float(eps1)
        if key in self._models:
            self._models.move_to_end(key)
            return self._models[key][0]
        from mpi4py import MPI

        from fe_frog.models import make_coupler

        m = make_coupler(MPI.COMM_SELF, self.scene.replace(eps1=key))
        self._models[key] = (m, _Saved(m))
        while len(self._models) > 4:
            _k, (old, _s) = self._models.popitem(last=False)
            self._tls.pop(_k, None)
            old.destroy()
        return self._models[key][0]

    def _saver(self, eps1: float) -> _Saved:
        self.model(eps1)
        return self._models[float(eps1)][1]

    def set_state(self, m, x: np.ndarray) -> None:
        """Put x = (θ, ż) into model m at τ = 0 with no multistep history."""
        th = m.th
        th.scatter(self._coords, np.asarray(x[:-1], float), m.now.theta)
        # derived scalars, no history, monitor off: the map x -> phi_T(x) depends on x alone
        m.reset_state(zd=float(x[-1]), z=0.0, tau=0.0)
        m.dt_next = self.dt

    def get_state(self, m) -> np.ndarray:
        """x = (θ, ż) of model m."""
        return np.append(m.th.gather(m.now.theta)[1], m.now.zd)

    def _pressure_of(self, m, x: np.ndarray) -> float:
        tmp = m.th.vector()
        m.th.scatter(self._coords, np.asarray(x[:-1], float), tmp)
        p = float(m.th.pressure(tmp))
        if hasattr(tmp, "destroy"):
            tmp.destroy()
        return p

    def pressure(self, x: np.ndarray) -> float:
        """p(θ) of a state."""
        return float(self.grad_s[:-1] @ x[:-1])

    # ------------------------------------------------------------------ the map
    def tangent(self, eps1: float):
        """The :class:`~fe_frog.analysis.floquet.TangentLinear` of the model at ε1 (cached)."""
        key = float(eps1)
        m = self.model(key)
        tl = self._tls.get(key)
        if tl is None or tl.m is not m:
            from fe_frog.analysis.floquet import TangentLinear

            tl = self._tls[key] = TangentLinear(m, self._coords, self.grad_s[:-1])
        return tl

    def flow(self, x: np.ndarray, T: float, eps1: float, *, record: bool = False,
             dT: float = 0.0, tangent: bool = False):  # fmt: skip
        """φ_T(x) at ε1; with ``dT`` also φ_{T+dT}(x) (the last step lengthened).

        With ``tangent`` the tangent-linear model is stepped along; its
        :meth:`~fe_frog.analysis.floquet.TangentLinear.result` is then (M, ∂φ/∂T, ∂φ/∂ε1).
        With set-valued friction a step that meets a stick/slip event ends there
        (located), the following steps keep dt from the event on, and the last one ends
        at T.

        Returns (x_T, x_{T+dT} or None, samples or None); samples are rows
        (τ, ż, p, θ_wall) of every step when ``record``.
        """
        m = self.model(eps1)
        self.set_state(m, x)
        advance = m.advance
        if tangent:
            tl = self.tangent(eps1)
            tl.start(np.asarray(x, float))
            advance = tl.step
        rows = [] if record else None
        if record:
            rows.append((0.0, m.now.zd, m.now.p, 0.5 * m.now.wall))
        if self.set_valued:
            if dT:
                raise ParameterError("shooting: dT needs regularized friction")
            while True:
                rem = T - m.tau
                if rem <= 1e-12 * max(T, 1.0):
                    break
                last = rem <= self.dt * (1.0 + 1e-9)
                h = rem if last else self.dt
                taken = self._step(m, h, rows, abs(h - self.dt) <= 1e-12 * self.dt, advance)
                if last and taken == h:
                    break
            return self.get_state(m), None, (np.array(rows) if record else None)
        n_full = max(math.ceil(T / self.dt - 1e-9) - 1, 0)
        for _ in range(n_full):
            self._step(m, self.dt, rows, True, advance)
        last = T - n_full * self.dt
        saver = self._saver(eps1) if dT else None
        if saver is not None:
            saver.save()
        self._step(m, last, rows, abs(last - self.dt) <= 1e-12 * self.dt, advance)
        xT = self.get_state(m)
        xT2 = None
        if saver is not None:
            saver.restore()
            self._step(m, last + dT, None, False, m.advance)
            xT2 = self.get_state(m)
        return xT, xT2, (np.array(rows) if record else None)

    def _step(self, m, dt: float, rows, keep: bool, advance) -> float:
        from fe_frog.engine.coupler import RunStopped

        ok, taken, _ev = advance(dt, keep=keep)
        if not ok:
            raise RunStopped("step-rejected", f"shooting: a step of {dt:g} was rejected")
        if rows is not None:
            rows.append((m.tau, m.now.zd, m.now.p, 0.5 * m.now.wall))
        return taken

    def _h(self, x: np.ndarray) -> np.ndarray:
        return self.fd_rel * np.maximum(np.abs(x), self.xscale)

    def jacobian(self, x: np.ndarray, T: float, eps1: float, *, want_eps: bool = False):
        """(φ_T(x), M, f, g): the map, monodromy, ∂φ/∂T and ∂φ/∂ε1 (None unless asked).

        ``monodromy = "exact"``: one integration with the tangent-linear model, the same
        on every rank. ``"fd"``: collective over ``comm``, the columns are spread over
        the ranks.
        """
        if self.monodromy == "exact":
            xT, _x2, _rows = self.flow(x, T, eps1, tangent=True)
            M, f, g = self.tangent(eps1).result()
            return xT, M, f, (g if want_eps else None)
        dT = 1e-7 * max(T, 1.0)
        xT, xT2, _ = self.flow(x, T, eps1, dT=dT)
        f = (xT2 - xT) / dT
        h = self._h(x)
        deps = 1e-7 * eps1
        jobs = list(range(self.n)) + ([-1] if want_eps else [])
        rank, size = self.comm.rank, self.comm.size
        mine = {}
        for k, j in enumerate(jobs):
            if k % size != rank:
                continue
            if j >= 0:
                xp = x.copy()
                xp[j] += h[j]
                mine[j] = (self.flow(xp, T, eps1)[0] - xT) / h[j]
            else:
                mine[j] = (self.flow(x, T, eps1 + deps)[0] - xT) / deps
        allcols = {}
        for part in (self.comm.allgather(mine) if size > 1 else [mine]):
            allcols.update(part)
        M = np.column_stack([allcols[j] for j in range(self.n)])
        g = allcols[-1] if want_eps else None
        return xT, M, f, g

    # ------------------------------------------------------------------ orbits
    def floquet(self, M: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, complex]:
        """Eigenvalues of M by decreasing modulus, and the trivial one (eigenvector ∥ f)."""
        w, V = np.linalg.eig(M)
        order = np.argsort(-np.abs(w), kind="stable")
        w, V = w[order], V[:, order]
        fs = f / self.xscale
        Vs = V / self.xscale[:, None]
        cos = np.abs(np.conj(Vs).T @ fs) / (np.linalg.norm(Vs, axis=0) * np.linalg.norm(fs))
        return w, complex(w[int(np.argmax(cos))])

    def stats(self, rows: np.ndarray) -> dict:
        """ż, p, θ_wall extremes and the stick fraction of one period's samples."""
        t, zd, p, tw = rows.T
        stick = (np.abs(zd) <= self.eps0).astype(float)
        dt = np.diff(t)
        frac = float(np.sum(dt * 0.5 * (stick[1:] + stick[:-1])) / (t[-1] - t[0]))
        return {
            "zdot_max": float(zd.max()), "zdot_min": float(zd.min()),
            "p_max": float(p.max()), "p_min": float(p.min()),
            "theta_wall_max": float(tw.max()), "theta_wall_min": float(tw.min()),
            "stick_fraction": frac,
        }  # fmt: skip

    def finish(self, x, T, eps1, M, f, iterations, residual) -> Orbit:
        """The :class:`Orbit` of a converged solution (one more recorded integration)."""
        w, triv = self.floquet(M, f)
        _xT, _x2, rows = self.flow(x, T, eps1, record=True)
        return Orbit(float(eps1), float(T), x.copy(), w, triv, iterations, residual,
                     self.stats(rows), monodromy=self.monodromy)  # fmt: skip

    def residual(self, x: np.ndarray, xT: np.ndarray) -> float:
        """max |φ_T(x) − x| / scale."""
        return float(np.max(np.abs(xT - x) / self.xscale))

    def solve(self, x0: np.ndarray, T0: float, eps1: float, *, tol: float = 1e-9,
              maxit: int = 12) -> Orbit:  # fmt: skip
        """Newton's method for (x, T) at fixed ε1 from the guess (x0, T0)."""
        x, T = np.array(x0, float), float(T0)
        n = self.n
        for it in range(1, maxit + 1):
            xT, M, f, _ = self.jacobian(x, T, eps1)
            r = np.append(xT - x, self.pressure(x) - self.p_ref)
            J = np.zeros((n + 1, n + 1))
            J[:n, :n] = M - np.eye(n)
            J[:n, n] = f
            J[n, :n] = self.grad_s
            d = self._bcast(np.linalg.solve(J, -r))
            x = x + d[:n]
            T = T + d[n]
            step = max(float(np.max(np.abs(d[:n]) / self.xscale)), abs(d[n]) / T)
            if step < tol:
                xT, M, f, _ = self.jacobian(x, T, eps1)
                return self.finish(x, T, eps1, M, f, it, self.residual(x, xT))
        raise ShootingError(f"shooting at eps1 = {eps1:g}: Newton did not converge in {maxit} "
                            f"iterations (last step {step:.2e})")  # fmt: skip

    def _bcast(self, a):
        return self.comm.bcast(a, root=0) if self.comm.size > 1 else a

    def guess_from_run(self, eps1: float, *, tau: float = 60.0) -> tuple[np.ndarray, float]:
        """(x, T) on the section from time stepping (a stable cycle's basin, from rest)."""
        from mpi4py import MPI

        from fe_frog.models import make_coupler

        sc = self.scene.replace(eps1=float(eps1))
        m = make_coupler(MPI.COMM_SELF, sc)
        try:
            prev_p, prev_x = m.now.p, None
            cross = []
            for info in m.evolve(tau_end=tau):
                x = self.get_state(m)
                if prev_x is not None and prev_p < self.p_ref <= info.p:
                    a = (self.p_ref - prev_p) / (info.p - prev_p)
                    cross.append((info.tau - (1 - a) * info.dt, prev_x + a * (x - prev_x)))
                prev_p, prev_x = info.p, x
        finally:
            m.destroy()
        if len(cross) < 3:
            raise ShootingError(f"no cycle through p = {self.p_ref:g} by tau = {tau:g}")
        return cross[-1][1], cross[-1][0] - cross[-2][0]

    # ------------------------------------------------------------------ the equilibrium
    def equilibrium(self, eps1: float, *, tol: float = 1e-11) -> np.ndarray:
        """The discrete stationary state (θ, v_st), by Newton on φ_1(x) − x = 0."""
        from mpi4py import MPI

        from fe_frog.models import make_coupler

        m = make_coupler(MPI.COMM_SELF, self.scene.replace(theta0=self.p_st, zdot0=self.v_st))
        x = self.get_state(m)
        m.destroy()
        for _ in range(8):
            xT, M, _f, _ = self.jacobian(x, 1.0, eps1)
            d = self._bcast(np.linalg.solve(M - np.eye(self.n), -(xT - x)))
            x = x + d
            if np.max(np.abs(d) / self.xscale) < tol:
                return x
        raise ShootingError("the stationary state did not converge")

    def hopf_plane(self, eps1: float, T0: float, x_eq: np.ndarray):
        """Monodromy of the equilibrium over T0 and the real critical direction w (s(w) = 0).

        Returns (w, multipliers of the equilibrium, the critical multiplier).
        """
        _xT, M, _f, _ = self.jacobian(x_eq, T0, eps1)
        w, V = np.linalg.eig(M)
        k = int(np.argmin(np.abs(w - 1.0) - 1e-12 * np.sign(w.imag)))
        v = V[:, k]
        vr, vi = v.real, v.imag
        a, b = self.grad_s @ vr, self.grad_s @ vi
        d = b * vr - a * vi  # the combination with ∇s·d = 0
        if np.linalg.norm(d / self.xscale) < 1e-12:
            d = vr
        d = d / self._norm(d, 0.0, 0.0)
        if d[-1] < 0:
            d = -d
        order = np.argsort(-np.abs(w), kind="stable")
        return self._bcast(d), w[order], complex(w[k])

    # ------------------------------------------------------------------ continuation
    def _weights(self, T: float, eps: float) -> np.ndarray:
        nth = self.n - 1
        wx = 1.0 / self.xscale
        wx[:-1] /= math.sqrt(nth)
        return np.concatenate([wx, [1.0 / T, 1.0 / eps]])

    def _norm(self, dx, dT, deps, T: float = 1.0, eps: float = 1.0) -> float:
        w = self._weights(T, eps)
        return float(np.linalg.norm(np.concatenate([dx, [dT, deps]]) * w))
