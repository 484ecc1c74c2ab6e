"""The tangent-linear model of the discrete time step: exact monodromy matrices.

The shooting map of :mod:`fe_frog.analysis.shooting` is x ↦ φ_T(x), the coupler's discrete steps
over one period from x = (θ, ż). Its derivative is the product of the derivatives of the
steps, and each step is a sequence of implicit stages (:mod:`fe_frog.engine.timestepping`,
``docs/architecture.md``, "The stage"):

    (M + c Kt) Θ = M r + c q b,   q = Bi h_T + g,   g = γ F(w) w P,
    Θ = Θ_hom + g Θ_unit,   P = P_hom + g P_unit = P_hom / D,   D = 1 − γ F(w) w P_unit,
    G(w) = w − ż_r − c ε1 (m0 h_F − F(w) P(w)) = 0                        (body, eq. 14)

with r = Σ α_j θ_j and ż_r = Σ α_j ż_j the stage's history combinations. The heat part
is linear: δΘ_hom = H_c δr with H_c = (M + c Kt)⁻¹ M, and δP_hom = ∇p · δΘ_hom (p is
linear in θ, eq. 9 or the wall reaction). The body's root w is differentiated by the
implicit function theorem,

    δw = (δż_r − G_P δP_hom − G_c δc − G_ε δε1) / G_w,
    G_w = 1 + c ε1 (F' P + F P_w),   P_w = P γ P_unit (F' w + F) / D,   G_P = c ε1 F / D,

and then δP = δP_hom / D + P_w δw, δg = γ ((F' w + F) P δw + F w δP), δΘ = δΘ_hom +
δg Θ_unit (with c varied, P_unit and Θ_unit vary too: ∂P/∂P_unit = P γ F w / D). A stick
stage (set-valued law) has w = 0, g = 0: δΘ = δΘ_hom. The same stage, differentiated in
its length h (c = cfac(h) h, the BDF2 weights α_j(h) by a complex step, ∂Θ_hom/∂c =
H_c (Θ_hom − r)/c and ∂Θ_unit/∂c = H_c Θ_unit / c), gives ∂φ_T/∂T exactly, and the
derivative in ε1 comes with
G_ε = c (F P − m0 h_F). H_c is built once per distinct c by putting unit vectors through
the backend's own stage solve, so every backend (FE, modal, lumped) is covered by the
same code and the tangent is that of the discrete map, to round-off.

**Events (set-valued friction).** A stick↔slip switch is located inside a step at the
root h_e of the event function φ(Y(h)) (stick: |m0 h_F| − F0 p; slip: −sgn ż). Its
derivative δh_e = −∇φ·δY / (∇φ·Y_h) moves the end of the located step along the step's
own rate Y_h = ∂Y/∂h, and shifts the time grid of every later step, so that the last
step of the period is δh_e shorter. Written out, the monodromy across the event is

    J⁺ (I − Y_h⁻ ∇φᵀ/(∇φ·Y_h⁻)) J⁻ + Y_h,T ∇φᵀ J⁻/(∇φ·Y_h⁻),

which is J⁺ S J⁻ with the saltation matrix S = I + (f⁺ − f⁻) ∇φᵀ / (∇φ · f⁻) once the
discrete rates Y_h⁻ (the located step, old mode) and Y_h,T = J⁺ f⁺ (the last step of the
period, new mode) are replaced by the vector fields on the two sides of the event. The
reset ż := 0 at a slip-to-stop event is the jump map (its row of ż is zero); at
stick-to-slip the vector field is continuous (F0 p = m0 h_F) and S = I. :func:`saltation`
is the matrix itself.

Supported: the resolvent schemes ``be``, ``bdf2``, ``sdirk2``; ``coupling = "implicit"``;
the force drive with constant loads; regularized or set-valued friction; contact closed
throughout. Anything else raises :class:`~fe_frog.core.parameters.ParameterError` up front,
or :class:`TangentError` for a contact event met on the way.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from fe_frog.core.parameters import ParameterError

__all__ = ["TangentError", "TangentLinear", "check_supported", "saltation"]

#: complex-step size relative to dt for the derivatives of the scheme's coefficients
_CSTEP = 1e-20
STICK = 0  # the coupler's body modes (fe_frog.engine.coupler.STICK)


class TangentError(RuntimeError):
    """The orbit met something the tangent-linear step does not differentiate."""


def saltation(f_minus: np.ndarray, f_plus: np.ndarray, grad_h: np.ndarray) -> np.ndarray:
    """The saltation matrix S = I + (f⁺ − f⁻) ∇hᵀ / (∇h · f⁻) of an event h(x) = 0.

    Args:
        f_minus: the vector field before the event.
        f_plus: the vector field after it.
        grad_h: the gradient of the event function.
    """
    f_minus, f_plus, grad_h = (np.asarray(a, float) for a in (f_minus, f_plus, grad_h))
    den = float(grad_h @ f_minus)
    if den == 0.0:
        raise ArithmeticError("saltation: the orbit grazes the event surface (∇h·f⁻ = 0)")
    return np.eye(f_minus.size) + np.outer(f_plus - f_minus, grad_h) / den


def check_supported(values: dict) -> None:
    """Raise ParameterError when the tangent-linear step cannot differentiate a scene."""
    why = []
    if values["scheme"] not in ("be", "bdf2", "sdirk2"):
        why.append(f"scheme = {values['scheme']!r} (use be, bdf2 or sdirk2)")
    if values["coupling"] != "implicit":
        why.append(f"coupling = {values['coupling']!r} (use 'implicit')")
    if values["drive"] != "force":
        why.append("drive = 'velocity' (use 'force')")
    if why:
        raise ParameterError(
            "exact monodromy (tangent-linear step) does not support "
            + ", ".join(why)
            + "; or use monodromy = 'fd'"
        )


@dataclass
class _Stage:
    """The primal values of one accepted stage (θ in shooting coordinates)."""

    theta: np.ndarray
    zd: float
    p: float
    F: float
    g: float
    hF: float


@dataclass
class _Trial:
    scheme: object
    dt: float
    dt_prev: float | None
    specs: list
    stages: list[_Stage]
    mode: int | None
    contact_open: bool


class TangentLinear:
    """Steps a coupler and its tangent-linear model together.

    Columns of the tangent: the n = N + 1 state directions (θ entries in the coordinates
    of ``coords``, then ż), then ε1, then the length h of the current step.

    Args:
        model: a serial :class:`~fe_frog.engine.coupler.Coupler` (its ``trial_observer`` is set).
        coords: the shooting coordinates of θ (``Thermal.gather``'s first output).
        grad_p: ∇p in those coordinates (p = grad_p · θ).
    """

    def __init__(self, model, coords: np.ndarray, grad_p: np.ndarray) -> None:
        check_supported(model.scene.values)
        self.m = model
        self.coords = coords
        self.s = np.asarray(grad_p, float)
        self.N = self.s.size
        self.n = self.N + 1
        self.k = self.n + 2
        self.E, self.H = self.n, self.n + 1  # the ε1 and h columns
        self._ops: OrderedDict = OrderedDict()
        self._last: _Trial | None = None
        #: apply the events' saltation (δh_e and the time-grid shift); False only to show
        #: what leaving it out costs (tests)
        self.with_events = True
        self._active = False
        model.trial_observer = self._observe

    # ------------------------------------------------------------------ recording
    def _observe(self, scheme, dt, dt_prev, specs, stages, mode) -> None:
        if not self._active:  # a plain integration of the same model: nothing to record
            return
        th = self.m.th
        rec = [_Stage(np.array(th.gather(Y.theta)[1], float), Y.zd, Y.p, Y.F, Y.g, Y.hF)
               for Y in stages]  # fmt: skip
        self._last = _Trial(scheme, dt, dt_prev, list(specs), rec, mode,
                            bool(getattr(self.m, "contact_open", False)))  # fmt: skip

    def _op(self, c: float):
        """(H_c, Θ_unit, P_unit, H_c Θ_unit) in shooting coordinates (cached per c)."""
        op = self._ops.get(c)
        if op is not None:
            self._ops.move_to_end(c)
            return op
        th = self.m.th
        unit, P_unit, _w = th.unit(c, keep=False)
        U = np.array(th.gather(unit)[1], float)
        H = np.empty((self.N, self.N))
        e = np.zeros(self.N)
        vin, vout = th.vector(), th.vector()
        for j in range(self.N):
            e[:] = 0.0
            e[j] = 1.0
            th.scatter(self.coords, e, vin)
            th.stage_hom(c, vin, 0.0, vout, keep=False)
            H[:, j] = th.gather(vout)[1]
        for v in (vin, vout):
            if hasattr(v, "destroy"):
                v.destroy()
        op = (H, U, float(P_unit), H @ U)
        self._ops[c] = op
        if len(self._ops) > 16:
            self._ops.popitem(last=False)
        return op

    # ------------------------------------------------------------------ the map
    def start(self, x: np.ndarray) -> None:
        """Begin at the state x just put into the model (identity tangent)."""
        if getattr(self.m, "contact_open", False):
            raise TangentError("tangent-linear step: the contact is open at the start")
        N, k = self.N, self.k
        self.th_now = np.array(x[:-1], float)
        self.zd_now = float(x[-1])
        self.D_now = np.zeros((N, k))
        self.D_now[:, :N] = np.eye(N)
        self.z_now = np.zeros(k)
        self.z_now[N] = 1.0
        self.th_prev, self.zd_prev = self.th_now.copy(), self.zd_now
        self.D_prev, self.z_prev = self.D_now.copy(), self.z_now.copy()
        self.shift = np.zeros(k)  #: Σ δh_e of the located events (time-grid shift)
        self.rate = (np.zeros(N), 0.0)  #: ∂(state)/∂h of the last step
        self.events = 0

    def step(self, dt: float, keep: bool = True):
        """One coupler step (``Coupler.advance``) and its tangent. Returns advance's tuple."""
        self._last = None
        self._active = True
        try:
            ok, taken, event = self.m.advance(dt, keep=keep)
        finally:
            self._active = False
        if not ok:
            return ok, taken, event
        rec = self._last
        if rec is None or rec.dt != taken:
            raise TangentError("tangent-linear step: the accepted step was not observed")
        if rec.contact_open or (event is not None and event.startswith("contact")):
            raise TangentError(f"tangent-linear step: contact event ({event}) on the orbit")
        D, z = self._propagate(rec)
        if event is not None:
            self._event(rec, event, D, z)
        self.rate = (D[:, self.H].copy(), float(z[self.H]))
        D[:, self.H] = 0.0
        z[self.H] = 0.0
        self.th_prev, self.zd_prev, self.D_prev, self.z_prev = (
            self.th_now, self.zd_now, self.D_now, self.z_now)  # fmt: skip
        self.th_now, self.zd_now = rec.stages[-1].theta, float(self.m.now.zd)
        self.D_now, self.z_now = D, z
        return ok, taken, event

    def _event(self, rec: _Trial, event: str, D, z) -> None:
        """The located switch (in place on D, z): the f⁻ factor of the saltation matrix.

        The located step ends on the event surface φ = 0, so its end moves by
        δh_e = −∇φ·δY / (∇φ·f⁻) along its own rate f⁻ = Y_h: δY ← (I − f⁻ ∇φᵀ/(∇φ·f⁻)) δY,
        which is :func:`saltation` with f⁺ = 0. The f⁺ part enters where the shifted
        time grid ends, at T (:meth:`result`). Then the jump map: ż := 0 at a stop.
        """
        grad = np.zeros(self.n)
        if rec.mode == STICK:
            grad[: self.N] = -self.m.body.F0 * self.s  # φ = |m0 h_F| − F0 p, h_F constant
        else:
            grad[-1] = -float(rec.mode)  # φ = −sgn(ż) ż
        Z = np.vstack([D, z[None, :]])
        rate = Z[:, self.H].copy()
        den = float(grad @ rate)
        if den == 0.0:
            raise TangentError("tangent-linear step: the event is tangential (∇φ·Y_h = 0)")
        if self.with_events:
            dh = -(grad @ Z) / den
            dh[self.H] = 0.0
            Z = saltation(rate, np.zeros_like(rate), grad) @ Z
            Z[:, self.H] = rate
            self.shift += dh
        if event == "slip-to-stop":  # ż := 0 (the jump map)
            Z[-1] = 0.0
        D[:] = Z[:-1]
        z[:] = Z[-1]
        self.events += 1

    def _propagate(self, rec: _Trial):
        """Tangents of the stages of an accepted step; returns (δθ, δż) of its end."""
        m = self.m
        body = m.body
        gam, eps1, m0 = body.gamma, body.eps1, body.m0
        N, k, Hc, Ec = self.N, self.k, self.H, self.E
        s = self.s
        dt = rec.dt
        eta = _CSTEP * dt
        cspecs = rec.scheme.stages(dt + 1j * eta, rec.dt_prev)
        branch = 0 if rec.mode is None else rec.mode
        out = []
        for i, (spec, cs) in enumerate(zip(rec.specs, cspecs, strict=True)):
            c = spec.cfac * dt
            dc = complex(cs.cfac * (dt + 1j * eta)).imag / eta
            r = np.zeros(N)
            R = np.zeros((N, k))
            zr = np.zeros(k)
            for (name, a), (_n, ac) in zip(spec.sources, cs.sources, strict=True):
                if name == "n":
                    th, zd, Dj, zj = self.th_now, self.zd_now, self.D_now, self.z_now
                elif name == "n-1":
                    th, zd, Dj, zj = self.th_prev, self.zd_prev, self.D_prev, self.z_prev
                else:
                    j = int(name[1:])
                    th, zd = rec.stages[j].theta, rec.stages[j].zd
                    Dj, zj = out[j][0], out[j][1]
                da = complex(ac).imag / eta
                r += a * th
                R += a * Dj
                zr += a * zj
                R[:, Hc] += da * th
                zr[Hc] += da * zd
            Y = rec.stages[i]
            Hm, U, Pu, HU = self._op(c)
            th_hom = Y.theta - Y.g * U
            dTh = Hm @ R
            dTh[:, Hc] += (Hm @ (th_hom - r)) * (dc / c)
            dPh = s @ dTh
            dPu = np.zeros(k)
            dPu[Hc] = (s @ HU) * (dc / c)
            if rec.mode == STICK:
                dw, dP, dg = np.zeros(k), dPh, np.zeros(k)
            else:
                w, P, F = Y.zd, Y.p, Y.F
                dF = body.coefficient(w, branch)[1]
                Dd = 1.0 - gam * F * w * Pu
                ce = c * eps1
                Pw = P * gam * Pu * (dF * w + F) / Dd
                PPu = P * gam * F * w / Dd  # ∂P/∂P_unit
                Gw = 1.0 + ce * (dF * P + F * Pw)
                rhs = zr - (ce * F / Dd) * dPh - (ce * F * PPu) * dPu
                rhs[Hc] -= eps1 * (F * P - m0 * Y.hF) * dc
                rhs[Ec] -= c * (F * P - m0 * Y.hF)
                dw = rhs / Gw
                dP = dPh / Dd + PPu * dPu + Pw * dw
                dg = gam * ((dF * w + F) * P * dw + F * w * dP)
            dTheta = dTh + np.outer(U, dg)
            dTheta[:, Hc] += Y.g * HU * (dc / c)
            out.append((dTheta, dw, dP))
        D, z, _dP = out[-1]
        return D.copy(), z.copy()

    def result(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, f, g) at the end of the period: ∂φ_T/∂x, ∂φ_T/∂T, ∂φ_T/∂ε1.

        The last step's length is T minus the start of that step, which the located events
        moved by Σ δh_e: the correction −f Σ δh_e is added here.
        """
        n = self.n
        J = np.vstack([self.D_now, self.z_now[None, :]])  # (n, k)
        f = np.append(self.rate[0], self.rate[1])
        J = J - np.outer(f, self.shift)
        return J[:, :n].copy(), f, J[:, self.E].copy()

    def detach(self) -> None:
        """Remove the observer from the model."""
        if self.m.trial_observer == self._observe:
            self.m.trial_observer = None
