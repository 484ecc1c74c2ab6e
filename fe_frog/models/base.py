"""A heat/pressure backend whose semi-discrete heat operator is diagonal. NumPy only.

Both reduced models are of the form

    a_m' = −λ_m a_m + β_m q(τ),   m = 1..M,
    p    = Σ s_m a_m + R_p q,   θ(−1) + θ(1) = Σ w_m a_m + R_w q,           (*)

with the wall flux q = Bi h_T + g of eq. (17). The modal model (:mod:`.modal`) takes
the even Robin eigenfunctions cos(μ_m x) of eq. (28); the lumped model (:mod:`.lumped`)
one uniform "mode" with λ = Bi. R_p and R_w are the quasi-static response of the
modes left out (the static correction of modal truncation); they are 0 for the
lumped model.

A temperature *vector* is a NumPy array ``[q, a_1, ..., a_M]``: the flux the state
was computed with, then the amplitudes. Storing q keeps ``pressure(θ)`` a function
of the vector alone, as the :class:`~fe_frog.engine.coupler.Thermal` interface wants, and
gives the second-order exponential step its flux history.

Two kinds of stage are provided:

* the resolvent stage of the schemes ``be``, ``bdf2``, ``sdirk2``,
  (1 + c λ) Θ = r + c q β: the scheme applied to the M-mode system (*);
* the exponential stage of the schemes ``etd1``/``etd2`` over a step h from Θ_n:
  Θ = e^{−λh} Θ_n + h φ1(−λh) β q (flux constant over the step, order 1), or
  Θ = e^{−λh} Θ_n + h [φ1 − φ2](−λh) β q_n + h φ2(−λh) β q (flux linear, order 2).
  The linear heat part is integrated exactly; only the flux is interpolated.

MPI: the models are tiny and use COMM_SELF semantics. On a communicator with several
ranks every rank computes the same thing redundantly, so every "collective" returns
the same value on every rank without communication; rank 0 holds the checkpoint data.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.engine.coupler import Thermal

__all__ = ["DiagonalThermal", "phi1", "phi2"]


def phi1(z: np.ndarray) -> np.ndarray:
    """φ1(z) = (e^z − 1)/z, with φ1(0) = 1 (accurate for small |z|)."""
    z = np.asarray(z, float)
    out = np.ones_like(z)
    nz = z != 0.0
    out[nz] = np.expm1(z[nz]) / z[nz]
    return out


def phi2(z: np.ndarray) -> np.ndarray:
    """φ2(z) = (e^z − 1 − z)/z², with φ2(0) = 1/2 (Taylor series for |z| < 1e-2)."""
    z = np.asarray(z, float)
    out = np.empty_like(z)
    small = np.abs(z) < 1e-2
    zs = z[small]
    out[small] = 0.5 + zs * (1 / 6 + zs * (1 / 24 + zs * (1 / 120 + zs / 720)))
    zb = z[~small]
    out[~small] = (np.expm1(zb) - zb) / (zb * zb)
    return out


class _Cache:
    """A bounded LRU of per-step-size coefficients, with a scratch slot for one-offs."""

    def __init__(self, build, size: int = 128) -> None:
        self._build = build
        self._size = size
        self._items: OrderedDict = OrderedDict()
        self._scratch = None
        self.builds = 0

    def __call__(self, key, keep: bool):
        item = self._items.get(key)
        if item is not None:
            return item
        if not keep:
            if self._scratch is not None and self._scratch[0] == key:
                return self._scratch[1]
            self._scratch = (key, self._build(key))
            self.builds += 1
            return self._scratch[1]
        item = self._build(key)
        self.builds += 1
        self._items[key] = item
        if len(self._items) > self._size:
            self._items.popitem(last=False)
        return item


class DiagonalThermal(Thermal):
    """The Thermal backend of a diagonal heat model (*) (see the module docstring).

    Subclasses set, before calling :meth:`_setup`: ``lam``, ``beta``, ``s`` (pressure
    weights), ``w`` (wall-sum weights), ``R_p``, ``R_w`` and implement
    :meth:`project` (θ0 → amplitudes) and :meth:`evaluate` (amplitudes → θ(x)).

    Args:
        comm: communicator (redundant computation on every rank).
        scene: the scene.
    """

    model_name = "diagonal"

    def __init__(self, comm, scene: Scene) -> None:
        self.comm = comm
        self.scene = scene
        self.Bi = float(scene.groups["Bi"])

    #: flux slots at the head of a vector: 1 ([q, a...]), 2 with the odd flux ([q, d, a...])
    K = 1
    #: True when the backend resolves the two faces apart (``unit_right``, ``wall_right``)
    faces = False

    def _setup(self, error_points: np.ndarray) -> None:
        self.M = int(self.lam.size)
        #: p = sx · Θ and θ(−1) + θ(1) = wx · Θ, with Θ = [q, a_1..a_M]
        K = self.K
        head = np.zeros(K - 1)  # the odd flux d carries no pressure and no wall sum
        self.sx = np.concatenate([[self.R_p], head, self.s])
        self.wx = np.concatenate([[self.R_w], head, self.w])
        self._zK = np.zeros(K)  # the stage's coefficients on the flux slots
        self._eK = np.concatenate([[1.0], head])
        if self.faces:
            self._setup_faces()
        self._res = _Cache(self._build_resolvent)
        self._exp = _Cache(self._build_exp)
        self._Phi = self.evaluate_matrix(error_points)  # for the error norm
        self._tmp = np.empty(self.M)

    def _setup_faces(self) -> None:
        """The two faces apart (walls that differ, scene key ``wall_right``).

        A unit flux at x = +1 alone is the mean flux q = 1/2 and the odd flux d = 1/2
        (q_R = q + d, q_L = q − d). Its modal forcing is ``beta_R`` = (β + β_d)/2 and
        θ(+1) = ``wrx`` · Θ. With K = 2 the subclass sets ``beta_d`` (the odd forcing per
        unit d), ``wr`` (θ(+1) of each mode) and ``R_d`` (θ(+1) of the odd modes left out,
        quasi-static, per unit d); with K = 1 (no odd modes: the lumped model) θ(+1) is
        half the wall sum and the right face's response half the two faces' one.
        """
        if self.K == 1:
            self.beta_R = 0.5 * self.beta
            self.wrx = 0.5 * self.wx
            self._hK = np.array([0.5])
        else:
            self.beta_R = 0.5 * (self.beta + self.beta_d)
            self.wrx = np.concatenate([[0.5 * self.R_w, self.R_d], self.wr])
            self._hK = np.array([0.5, 0.5])

    # ------------------------------------------------------------------ model
    def project(self, theta0) -> np.ndarray:
        """Amplitudes a_m of an initial temperature (number or formula in x)."""
        raise NotImplementedError

    def evaluate_matrix(self, x: np.ndarray) -> np.ndarray:
        """Φ with θ(x_j) = Σ_m Φ_jm a_m (the truncated series, without R)."""
        raise NotImplementedError

    def evaluate(self, theta: np.ndarray, x: np.ndarray) -> np.ndarray:
        """θ(x) of a state (the series; for fields and tests)."""
        return self.evaluate_matrix(np.asarray(x, float)) @ theta[self.K :]

    # ------------------------------------------------------------------ vectors
    def vector(self) -> np.ndarray:  # noqa: D102
        return np.zeros(self.M + self.K)

    def set_initial(self, out: np.ndarray) -> None:
        """θ0's amplitudes and q(0); the odd flux d(0) = 0 (the walls' G is not known yet)."""
        out[self.K :] = self.project(self.scene["theta0"])
        out[: self.K] = 0.0
        out[0] = self._initial_flux(out)

    def _initial_flux(self, theta: np.ndarray) -> float:
        """q(0) = Bi h_T(0) + γ F(ż0) ż0 p(0), with p(0) itself depending on q(0) via R_p."""
        sc = self.scene
        v = sc.values
        zd0 = sc.zdot_drive(0.0) if sc.zdot_drive is not None else float(v["zdot0"])
        F0 = sc.friction.value_and_slope(zd0)[0]
        k = sc.groups["gamma"] * F0 * zd0
        qT = self.Bi * sc.h_T(0.0)
        p_a = float(self.s @ theta[self.K :])
        # q = qT + k p,  p = p_a + R_p q  =>  q = (qT + k p_a) / (1 − k R_p)
        den = 1.0 - k * self.R_p
        q = (qT + k * p_a) / den if den > 0.0 else qT + k * p_a
        if v["contact"] == "unilateral" and p_a + self.R_p * q < 0.0:
            # off the walls from the start: no friction, the gap's exchange (see
            # Coupler._open_stage): q = Bi_gap h_T + kg (θ(−1) + θ(1)), kg = (Bi − Bi_gap)/2
            Bg = self.Bi if v["Bi_gap"] is None else float(v["Bi_gap"])
            kg = 0.5 * (self.Bi - Bg)
            q = (Bg * sc.h_T(0.0) + kg * float(self.w @ theta[self.K :])) / (1.0 - kg * self.R_w)
        return q

    def combine(self, out: np.ndarray, terms) -> None:  # noqa: D102
        a, x = terms[0]
        np.multiply(x, a, out=out)
        for a, x in terms[1:]:
            out += a * x

    def axpy(self, out: np.ndarray, a: float, x: np.ndarray) -> None:  # noqa: D102
        out += a * x

    # ------------------------------------------------------------------ stages
    # The coefficient arrays are padded with a leading entry so that a stage is whole-
    # array operations (no slicing): D_x[0] = 0 and unit[0] = 1 make out[0] = q.
    def _build_resolvent(self, c: float):
        D = 1.0 / (1.0 + c * self.lam)
        D_x = np.concatenate([self._zK, D])
        unit = np.concatenate([self._eK, c * D * self.beta])
        right = None
        if self.faces:
            uR = np.concatenate([self._hK, c * D * self.beta_R])
            right = (uR, float(self.sx @ uR), float(self.wrx @ uR))
        return D, D_x, (unit, float(self.sx @ unit), float(self.wx @ unit)), right

    def stage_hom(self, c, r, q, out, *, keep) -> None:  # noqa: D102
        _D, D_x, (unit, _p, _w), _r = self._res(c, keep)
        np.multiply(D_x, r, out=out)
        out += q * unit

    def unit(self, c, *, keep):  # noqa: D102
        return self._res(c, keep)[2]

    def _build_exp(self, key):
        h, order = key
        z = -self.lam * h
        E = np.exp(z)
        if order == 1:
            A0 = np.zeros(self.M)
            f1 = h * phi1(z)  # the response to the flux at the step's end
        else:
            p2 = phi2(z)
            f0 = h * (phi1(z) - p2)  # ... to the flux at the step's start
            A0 = f0 * self.beta
            f1 = h * p2
        A1 = f1 * self.beta
        E_x = np.concatenate([self._zK, E])
        A0_x = np.concatenate([self._zK, A0])
        unit = np.concatenate([self._eK, A1])
        right = None
        if self.faces:
            uR = np.concatenate([self._hK, f1 * self.beta_R])
            right = (uR, float(self.sx @ uR), float(self.wrx @ uR))
            if order == 2 and self.K == 2:  # the odd flux's history
                A0_x = (A0_x, np.concatenate([self._zK, f0 * self.beta_d]))
        return E_x, A0_x, (unit, float(self.sx @ unit), float(self.wx @ unit)), right

    def stage_exp(self, h, x, q, out, *, order, keep) -> None:  # noqa: D102
        E_x, A0_x, (unit, _p, _w), _r = self._exp((h, order), keep)
        np.multiply(E_x, x, out=out)
        if order == 2:
            if isinstance(A0_x, tuple):  # two flux slots: the mean and the odd flux
                out += x[0] * A0_x[0]
                out += x[1] * A0_x[1]
            else:
                out += x[0] * A0_x
        out += q * unit

    def unit_exp(self, h, *, order, keep):  # noqa: D102
        return self._exp((h, order), keep)[2]

    # ------------------------------------------------------------------ functionals
    def pressure(self, theta) -> float:  # noqa: D102
        return float(self.sx @ theta)

    def wall_sum(self, theta) -> float:  # noqa: D102
        return float(self.wx @ theta)

    def unit_right(self, c, *, keep):
        """(Θ_R, p(Θ_R), Θ_R(+1)): the resolvent stage's response to a unit flux at x = +1."""
        if not self.faces:
            raise NotImplementedError(f"model {self.model_name!r} was built for walls alike")
        return self._res(c, keep)[3]

    def unit_right_exp(self, h, *, order, keep):
        """:meth:`unit_right` of the exponential step (schemes etd1/etd2)."""
        if not self.faces:
            raise NotImplementedError(f"model {self.model_name!r} was built for walls alike")
        return self._exp((h, order), keep)[3]

    def wall_right(self, theta) -> float:
        """θ(+1) (θ(−1) = :meth:`wall_sum` − this)."""
        return float(self.wrx @ theta)

    def integral(self, theta) -> float:  # noqa: D102
        return 2.0 * float(self.sx @ theta)

    @property
    def static_energy(self) -> bool:  # noqa: D102
        return self.R_p != 0.0

    def balance_integral(self, theta) -> float:
        """2 Σ s_m a_m: the heat of the modes kept, without the quasi-static tail R_p q.

        The kept modes obey the balance exactly: μ_m sin μ_m = Bi cos μ_m (eq. 28) makes
        Σ λ_m s_m a_m = (Bi/2) Σ w_m a_m, and the static correction's R_w makes
        Σ s_m β_m = 1 − (Bi/2) R_w, so d/dτ (2 Σ s_m a_m) = 2q − Bi (θ(−1) + θ(1)) with
        θ(±1) including R_w q. The tail 2 R_p q changes with q and no flux brings that
        heat in: it is the model's energy defect, 2 R_p (q − q(0)).
        """
        return 2.0 * float(self.s @ theta[self.K :])

    def error_norm(self, e, c, now, new, rtol, atol, *, keep) -> float:  # noqa: D102
        D = self._res(c, keep)[0]
        Phi = self._Phi
        K = self.K
        ef = Phi @ (D * e[K:])
        sc = np.maximum(np.abs(Phi @ now[K:]), np.abs(Phi @ new[K:]))
        return float(np.max(np.abs(ef) / (atol + rtol * sc)))

    # ------------------------------------------------------------------ checkpoints
    def gather(self, theta):  # noqa: D102
        if self.comm.rank != 0:
            return None
        return np.arange(self.M + self.K, dtype=float), np.array(theta, dtype=float)

    def scatter(self, x, values, out) -> bool:  # noqa: D102
        values = np.asarray(values, float)
        if values.size != out.size:
            # the amplitudes are not θ at points: another count or layout (the odd modes and
            # the face difference of wall_right) cannot be mapped, and padding or cutting
            # would restart from another state without a word
            raise ParameterError(
                f"restart: the checkpoint holds {values.size} amplitudes, this {self.model_name} "
                f"model has {out.size} (its modes, and wall_right, which adds the odd modes, "
                "must be the checkpoint's)"
            )
        out[:] = values
        return True

    def operators_built(self) -> int:  # noqa: D102
        return self._res.builds + self._exp.builds

    def destroy(self) -> None:  # noqa: D102
        self._res = _Cache(self._build_resolvent)
        self._exp = _Cache(self._build_exp)


def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre points and weights on (−1, 1)."""
    return np.polynomial.legendre.leggauss(n)


def theta0_samples(theta0, n: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, weights, θ0(x)) on a composite Gauss rule of (−1, 1) (for projections)."""
    from fe_frog.core.expressions import Expression

    g, gw = _gauss(8)
    edges = np.linspace(-1.0, 1.0, n // 8 + 1)
    mid, half = 0.5 * (edges[1:] + edges[:-1]), 0.5 * np.diff(edges)
    x = (mid[:, None] + half[:, None] * g[None, :]).ravel()
    wts = (half[:, None] * gw[None, :]).ravel()
    if isinstance(theta0, str):
        vals = np.asarray(Expression(theta0, "x", "theta0").array(x), float)
        vals = np.broadcast_to(vals, x.shape).astype(float)
    else:
        vals = np.full_like(x, float(theta0))
    return x, wts, vals
