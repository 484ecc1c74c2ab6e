"""One implicit stage of the coupler: heat, elasticity and pressure, then the body.

:class:`Stages` is the part of :class:`~fe_frog.engine.coupler.Coupler` that solves the
stages of a trial step: the homogeneous heat stage Θ_hom and the unit response Θ_unit of
the :class:`~fe_frog.engine.thermal.Thermal` backend, P = P_hom + g P_unit, and the body
(:mod:`fe_frog.physics.body`) with the coupling closed by Newton (``implicit``), by
sub-iterations (``fixed-point``) or lagged (``staggered``). The open contact (p = 0,
``Bi_gap`` at the walls), the wall model of :mod:`fe_frog.physics.walls` (an exchange
h(p) or h(gap), conducting walls) and the 2-D plate's wall shear are stages too. A mixin:
the state it works on (``now``, ``prev``, the stage buffers, the scene's groups) is the
coupler's.
"""

from __future__ import annotations

import numpy as np

from fe_frog.cloop import layout as loop_layout
from fe_frog.engine.state import STICK, Snapshot
from fe_frog.engine.timestepping import StageSpec
from fe_frog.physics.body import StepTooLarge

__all__ = ["Stages"]


class Stages:
    """The stage solves of :class:`~fe_frog.engine.coupler.Coupler` (a mixin)."""

    # ----------------------------------------------------------------- stages
    def _source(self, name: str, stages: list[Snapshot]) -> Snapshot:
        if name == "n":
            return self.now
        if name == "n-1":
            return self.prev
        return stages[int(name[1:])]

    def _stage_solve(
        self, i: int, spec: StageSpec, dt: float, stages: list[Snapshot], mode, keep: bool
    ) -> Snapshot:
        c = spec.cfac * dt
        t = self.tau + spec.tfac * dt
        r = self._r[i]
        Y = self._stage[i]
        th = self.th
        z_r = zd_r = dW_r = dQ_r = 0.0
        terms = []
        now = self.now
        for name, a in spec.sources:
            X = self._source(name, stages)
            terms.append((a, X.theta))
            z_r += a * X.z
            zd_r += a * X.zd
            # W, Q by their increments from the step's start (the weights sum to 1)
            if X is now:
                continue
            if name == "n-1":
                dW_r += a * ((X.W - now.W) + (X.Wc - now.Wc))
                dQ_r += a * ((X.Q - now.Q) + (X.Qc - now.Qc))
            else:
                dW_r += a * X.dW
                dQ_r += a * X.dQ
        hT = self.h_T(t)
        hF = self.h_F(t)
        if getattr(th, "friction_shear", False):  # the 2-D plate's wall shear, frozen F
            slip = self._shear_slip(mode)
            prior = stages[i - 1] if i > 0 else self.now
            F = (th.shear_F if th.shear_F != 0.0 else prior.F) if slip else 0.0
            th.set_shear(F, self.m0 * hF if slip else 0.0)
        gap = self.contact_open
        walls = self.walls
        # the wall exchange of this stage (the wall model corrects Bi itself)
        Bi_wall = self.Bi_gap if gap and walls is None else self.Bi
        # a backend with its own Bi_gap operator takes the open stage exactly (1-D FE)
        own_gap = (gap and self.Bi_gap != self.Bi and hasattr(th, "stage_hom_open")
                   and walls is None)  # fmt: skip
        # 1. heat (homogeneous part: history and wall temperature)
        if spec.exp:  # exponential heat step from the step's start (diagonal models)
            h = spec.tfac * dt
            th.stage_exp(h, self.now.theta, Bi_wall * hT, Y.theta, order=spec.exp, keep=keep)
        elif own_gap:
            th.combine(r, terms)
            th.stage_hom_open(c, r, Bi_wall * hT, Y.theta, keep=keep)
        else:
            th.combine(r, terms)
            th.stage_hom(c, r, Bi_wall * hT, Y.theta, keep=keep)
        # 2.-3. elasticity and the pressure reaction, affine in the flux g
        P_hom = th.pressure(Y.theta)
        wall_hom = th.wall_sum(Y.theta)
        if spec.exp:
            unit, P_unit, wall_unit = th.unit_exp(h, order=spec.exp, keep=keep)
        else:
            unit, P_unit, wall_unit = th.unit(c, keep=keep)
        if walls is not None and getattr(th, "layers", None) is not None:  # per wall node
            return self._layers_stage(i, spec, Y, c, t, hT, hF, z_r, zd_r, dW_r, dQ_r, P_hom,
                                      wall_hom, unit, P_unit, wall_unit, stages, mode)  # fmt: skip
        if walls is not None and walls.right is not None:  # walls that differ (wall_right)
            from fe_frog.engine.faces import faces_stage

            return faces_stage(self, i, spec, Y, c, t, hT, hF, z_r, zd_r, dW_r, dQ_r, P_hom,
                               wall_hom, unit, P_unit, wall_unit, stages, mode, keep,
                               h=h if spec.exp else None)  # fmt: skip
        if walls is not None:
            return self._walls_stage(i, spec, Y, c, t, hT, hF, z_r, zd_r, dW_r, dQ_r, P_hom,
                                     wall_hom, unit, P_unit, wall_unit, stages, mode)  # fmt: skip
        if gap:
            return self._open_stage(Y, c, t, hT, hF, z_r, zd_r, dW_r, dQ_r, P_hom, wall_hom,
                                    unit, P_unit, wall_unit, exact=own_gap)  # fmt: skip
        # 4. body
        prior = stages[i - 1] if i > 0 else self.now
        dG = 1.0
        if self.velocity_drive is not None:
            w = self.velocity_drive(t)
            F = self.body.coefficient(w)[0]
            if self.staggered:
                P = P_hom + prior.g * P_unit
            elif self.fixed_point:
                _, g_fp = self._fixed_point(
                    lambda g_in: (None, self.gamma * F * w * (P_hom + g_in * P_unit)), prior.g
                )
                P = P_hom + g_fp * P_unit
            else:
                P = self.body.coupled_pressure(w, P_hom, P_unit)
            g = self.gamma * F * w * P
        elif mode == STICK:
            w, P, g = 0.0, P_hom, 0.0
            F = self.m0 * hF / P if P > 0.0 else 0.0
        elif self.fixed_point:
            branch = 0 if mode is None else mode

            def body_at(g_in: float):
                r = self.body.solve_stage(zd_r, c, hF, P_hom, P_unit, prior.zd,
                                          branch=branch, P_fixed=P_hom + g_in * P_unit)
                return r, r.g  # fmt: skip

            res, g = self._fixed_point(body_at, prior.g)
            w, F, dG = res.w, res.F, res.dG
            P = P_hom + g * P_unit
        else:
            branch = 0 if mode is None else mode
            res = self.body.solve_stage(
                zd_r,
                c,
                hF,
                P_hom,
                P_unit,
                prior.zd,
                branch=branch,
                P_fixed=(P_hom + prior.g * P_unit) if self.staggered else None,
            )
            w, P, g, F, dG = res.w, res.P, res.g, res.F, res.dG
        g_heat = prior.g if self.staggered else g  # the flux the heat stage received
        th.axpy(Y.theta, g_heat, unit)
        Y.zd = w
        Y.z = z_r + c * w
        Y.wall = wall_hom + g_heat * wall_unit
        Y.dW = dW_r + c * 2.0 * g_heat
        Y.dQ = dQ_r + c * self.Bi * (2.0 * hT - Y.wall)
        Y.W, Y.Wc = now.W + Y.dW, 0.0  # the compensated total is formed on acceptance
        Y.Q, Y.Qc = now.Q + Y.dQ, 0.0
        Y.p, Y.g, Y.F, Y.hF, Y.dG, Y.hT = P, g, F, hF, dG, hT
        Y.reaction = P
        return Y

    def _open_stage(self, Y, c, t, hT, hF, z_r, zd_r, dW_r, dQ_r, P_hom, wall_hom, unit,
                    P_unit, wall_unit, *, exact: bool = False) -> Snapshot:  # fmt: skip
        """Steps 2-4 of a stage while the contact is open: p = 0, g = 0, Bi_gap at the walls.

        ``exact``: the backend solved the stage with its own Bi_gap operator (the 1-D FE
        model). Otherwise the heat operator keeps its Biot number Bi, and the open gap's
        exchange Bi_gap (h_T − θ) differs from it by the wall flux (Bi − Bi_gap) θ(±1).
        That flux is affine in itself (θ = Θ_hom + g_gap Θ_unit), so it is solved for
        exactly, like the frictional flux: g_gap = k wall_hom / (1 − k wall_unit),
        k = (Bi − Bi_gap)/2, with the stage's known flux Bi_gap h_T already in Θ_hom. It
        is the same flux at both walls, which is exact for the part of θ even in x: all of
        it for the reduced models, which keep only that part. No friction acts; the body
        feels the drive alone.
        """
        th = self.th
        k = 0.0 if exact else 0.5 * (self.Bi - self.Bi_gap)
        g_gap = k * wall_hom / (1.0 - k * wall_unit) if k != 0.0 else 0.0
        if g_gap != 0.0:
            th.axpy(Y.theta, g_gap, unit)
        if self.velocity_drive is not None:
            w = self.velocity_drive(t)
        else:
            w = zd_r + c * self.eps1 * self.m0 * hF  # G(w) = w − zd_r − c ε1 m0 h_F = 0
        Y.zd = w
        Y.z = z_r + c * w
        Y.wall = wall_hom + g_gap * wall_unit
        Y.dW = dW_r
        Y.dQ = dQ_r + c * self.Bi_gap * (2.0 * hT - Y.wall)
        Y.W, Y.Wc = self.now.W + Y.dW, 0.0
        Y.Q, Y.Qc = self.now.Q + Y.dQ, 0.0
        Y.p, Y.g, Y.F, Y.hF, Y.dG, Y.hT = 0.0, 0.0, 0.0, hF, 1.0, hT
        Y.reaction = P_hom + g_gap * P_unit
        return Y

    # ------------------------------------------------------- friction shear (plate2d)
    def _shear_slip(self, mode) -> bool:
        """Whether the wall shear acts in this step: slip (decided at the step's start).

        In stick the tangential traction is indeterminate (it needs a tangential contact
        problem), so the elastic problem stays normal-only there. Set-valued friction: the
        body's mode; regularized: |ż| > ε0 at the step's start (outside the creep zone of
        eq. 44; deciding per step keeps a stage from switching the shear on and off).
        """
        if self.set_valued:
            return mode is not None and mode != STICK
        return abs(self.now.zd) > self.scene["eps0"]

    def _reshear(self, Y: Snapshot, mode) -> bool:
        """True when the stage's own F left the frozen one by more than shape_tol (re-solve)."""
        th = self.th
        if not getattr(th, "friction_shear", False) or not self._shear_slip(mode):
            return False
        if abs(Y.F - th.shear_F) <= th.shape_tol * max(abs(Y.F), 1e-12):
            return False
        return th.reshear(Y.F)

    # ------------------------------------------------------- thermal contact (walls)
    def _new_ext(self) -> dict:
        wl = self.walls
        lay = wl.layer
        ext: dict = {"layer": np.full(lay.n + 1, wl.theta0) if lay is not None else None}
        if wl.right is not None:  # the right wall's own layer (wall_right)
            lr = wl.right.layer
            ext["layer_R"] = np.full(lr.n + 1, wl.right.theta0) if lr is not None else None
        for k in wl.ledger:
            ext[k] = ext["d" + k] = 0.0
        return ext

    def _walls_stage(self, i, spec, Y, c, t, hT, hF, z_r, zd_r, dW_r, dQ_r, P_hom, wall_hom,
                     unit, P_unit, wall_unit, stages, mode) -> Snapshot:  # fmt: skip
        """Steps 2-4 of a stage with the wall model of :mod:`fe_frog.physics.walls`.

        The operator keeps its Biot number Bo = Bi; the stage's Θ_hom carries Bo h_T. For a
        frozen exchange coefficient h, every wall option makes the extra flux G of the
        stage affine in the frictional flux g (:meth:`Walls.affine`): G = a0 + a1 g, with
        the conducting layer's own stage (its surface temperature affine in its contact
        flux) eliminated exactly. The body is then solved with P = (P_hom + a0 P_unit) +
        g (a1 P_unit), the same scalar Newton as always; an exchange that depends on p
        (closed) or on the gap width (open) is iterated on that scalar by the secant
        method until it repeats to 1e-14 relative (round-off). The same flux goes to both
        walls: exact for the part of θ that is even in x, which is all of p and θ(±1).
        """
        from fe_frog.physics.walls import LEDGER

        wl = self.walls
        th = self.th
        now = self.now
        gap = self.contact_open
        Bo = self.Bi
        # a backend that exchanges heat node by node itself (the plates) takes h = Bo here
        own = getattr(th, "own_exchange", False)
        A, B = 0.5 * wall_hom, 0.5 * wall_unit
        lay = wl.layer
        S = U = 0.0
        rl = lu = None
        if lay is not None:
            rl = self._rl[i]
            rl[...] = 0.0
            for name, a in spec.sources:
                rl += a * self._source(name, stages).ext["layer"]
            lay.stage_hom(c, rl, wl.theta_far(t), Y.ext["layer"])
            lu = lay.unit(c)
            S, U = float(Y.ext["layer"][0]), float(lu[0])
        led = self._ledger_sources(spec, stages, now, LEDGER)
        prior = stages[i - 1] if i > 0 else now
        if gap:
            w = self.velocity_drive(t) if self.velocity_drive is not None else (
                zd_r + c * self.eps1 * self.m0 * hF)  # fmt: skip

            def phase(x):
                h = Bo if own else wl.exchange(True, x)
                coef = wl.affine(h, Bo, hT, A, B, S, U, open_=True)
                return -(P_hom + coef[0] * P_unit), (w, 0.0, 0.0, 0.0, 1.0, coef)

            x0 = max(-prior.reaction, 0.0)
        else:

            def phase(x):
                h = Bo if own else wl.exchange(False, x)
                coef = wl.affine(h, Bo, hT, A, B, S, U, open_=False)
                Ph, Pu = P_hom + coef[0] * P_unit, coef[1] * P_unit
                return self._contact_phase(t, mode, zd_r, c, hF, Ph, Pu, prior.zd, coef)

            x0 = max(prior.p, 0.0)
        w, P, g, F, dG, coef = self._exchange_solve(phase, x0, wl.varies(gap) and not own)
        a0, a1, _t0, _t1, f0, f1 = coef
        G = a0 + a1 * g
        th.axpy(Y.theta, G, unit)
        phi = f0 + f1 * g  # the flux into each wall at its contact face
        far = 0.0
        if lay is not None:
            Y.ext["layer"] += phi * lu
            far = lay.far_flux(c, rl, Y.ext["layer"])
        share = 0.0 if gap else wl.share(g)
        Y.zd = w
        Y.z = z_r + c * w
        Y.wall = wall_hom + G * wall_unit
        Y.dW = dW_r + c * 2.0 * share
        Y.dQ = dQ_r + c * Bo * (2.0 * hT - Y.wall) + c * 2.0 * (G - share)
        Y.W, Y.Wc = now.W + Y.dW, 0.0
        Y.Q, Y.Qc = now.Q + Y.dQ, 0.0
        Y.p, Y.g, Y.F, Y.hF, Y.dG, Y.hT = P, g, F, hF, dG, hT
        Y.reaction = P if not gap else P_hom + G * P_unit
        for k, inc in (("Fric", 2.0 * g), ("Win", 2.0 * phi), ("Far", 2.0 * far)):
            Y.ext["d" + k] = led[k] + c * inc
            Y.ext[k] = now.ext[k] + Y.ext["d" + k]
        return Y

    def _ledger_sources(self, spec, stages, now, keys) -> dict:
        """The stage's known part of the wall ledger ``keys``: its sources' increments."""
        led = dict.fromkeys(keys, 0.0)
        for name, a in spec.sources:
            X = self._source(name, stages)
            if X is now:
                continue
            for k in keys:
                led[k] += a * ((X.ext[k] - now.ext[k]) if name == "n-1" else X.ext["d" + k])
        return led

    def _contact_phase(self, t, mode, zd_r, c, hF, Ph, Pu, zd_prior, coef):
        """(P, (w, P, g, F, dG, coef)) of a stage in contact whose p is Ph + g Pu.

        The body's stage under the velocity drive, in stick or in slip (the Newton of
        :meth:`Body.solve_stage`), for the wall algebra's ``coef`` of one exchange h: the
        phase function of :meth:`_exchange_solve`, shared by the symmetric walls and the
        walls that differ (:mod:`fe_frog.engine.faces`).
        """
        body = self.body
        if self.velocity_drive is not None:
            w = self.velocity_drive(t)
            F = body.coefficient(w)[0]
            P = body.coupled_pressure(w, Ph, Pu)
            return P, (w, P, self.gamma * F * w * P, F, 1.0, coef)
        if mode == STICK:
            F = self.m0 * hF / Ph if Ph > 0.0 else 0.0
            return Ph, (0.0, Ph, 0.0, F, 1.0, coef)
        branch = 0 if mode is None else mode
        res = body.solve_stage(zd_r, c, hF, Ph, Pu, zd_prior, branch=branch)
        return res.P, (res.w, res.P, res.g, res.F, res.dG, coef)

    def _exchange_solve(self, phase, x0: float, varies: bool):
        """The stage with an exchange h(x) of its own state x (p, or the gap): x = phase(x).

        ``phase(x)`` solves the stage with h frozen at h(x) and returns (x_out, payload).
        Secant iteration until |x_out − x| ≤ 1e-14 max(1, |x_out|) (one call when h is a
        constant).
        """
        x = x0
        out, pay = phase(x)
        if not varies:
            return pay
        extra = self.counters.extra
        tol = loop_layout.NEWTON_RTOL
        x_prev = r_prev = None
        for k in range(1, 61):
            r = out - x
            if abs(r) <= tol * max(1.0, abs(out)):
                extra["exchange_iterations"] = extra.get("exchange_iterations", 0) + k
                return pay
            if r_prev is not None and r != r_prev:
                x_new = x - r * (x - x_prev) / (r - r_prev)
            else:
                x_new = out
            x_prev, r_prev, x = x, r, x_new
            out, pay = phase(x)
        raise StepTooLarge(
            f"the wall exchange h(p) / h(gap) did not converge in 60 secant iterations "
            f"(|x_out - x| = {abs(out - x):.3g}); shorten the step"
        )

    def _fixed_point(self, step, g0: float):
        """Sub-iterate heat -> elasticity -> pressure -> body on the flux g (``fixed-point``).

        ``step(g)`` returns (result, g_new): the body solved with the pressure the heat
        stage gives for the flux g, and the flux that body produces. The heat and the
        pressure are affine in g (cached unit responses), so a sub-iteration costs no
        linear solve. Plain iteration g <- g_new, accelerated by Aitken's Δ² (the secant
        on the coupling residual g_new − g, as in partitioned fluid-structure coupling),
        until |g_new − g| ≤ coupling_tol · max(1, |g_new|).
        """
        g, g_prev, r_prev = g0, None, None
        extra = self.counters.extra
        for k in range(1, self.coupling_max_iter + 1):
            res, g_new = step(g)
            r = g_new - g
            if abs(r) <= self.coupling_tol * max(1.0, abs(g_new)):
                extra["coupling_iterations"] = extra.get("coupling_iterations", 0) + k
                return res, g_new
            if r_prev is not None and r != r_prev:
                g_next = g - r * (g - g_prev) / (r - r_prev)
            else:
                g_next = g_new
            g_prev, r_prev, g = g, r, g_next
        raise StepTooLarge(
            f"fixed-point coupling did not converge in {self.coupling_max_iter} sub-iterations "
            f"(|g_new - g| = {abs(r):.3g}); shorten the step or use coupling = 'implicit'"
        )

    def _trial(self, dt: float, mode, keep: bool = True, scheme=None) -> list[Snapshot]:
        scheme = self.scheme if scheme is None else scheme
        specs = scheme.stages(dt, self.dt_prev if scheme.uses_history else None)
        stages: list[Snapshot] = []
        for i, spec in enumerate(specs):
            Y = self._stage_solve(i, spec, dt, stages, mode, keep)
            # the backend's flux distribution (or its wall shear) moved: again
            while self.th.restage(Y.p) or self._reshear(Y, mode):
                Y = self._stage_solve(i, spec, dt, stages, mode, keep)
            stages.append(Y)
        if self.trial_observer is not None:  # the tangent-linear model (fe_frog.analysis.floquet)
            self.trial_observer(scheme, dt, self.dt_prev if scheme.uses_history else None,
                                specs, stages, mode)  # fmt: skip
        return stages
