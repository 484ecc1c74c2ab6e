"""The staggered coupler: heat → elasticity → pressure → body, per implicit stage.

Each implicit stage of the time scheme (:mod:`fe_frog.engine.timestepping`) is advanced as

1. **heat**: Θ_hom from the history and the wall temperature load; the response
   Θ_unit to a unit frictional flux is cached per step size;
2. **elasticity** and 3. **pressure**: P_hom = p(Θ_hom) (the wall reaction, or eq. (9));
   P = P_hom + g P_unit;
4. **body** (:mod:`fe_frog.physics.body`): the implicit stage velocity ż and the frictional flux
   g = γ F(ż) ż p, with the coupling iterated to zero residual (``coupling =
   "implicit"``: Newton on the scalar coupling residual), or by fixed-point
   sub-iterations until the residual is below ``coupling_tol`` (``"fixed-point"``), or
   lagged by one stage (``"staggered"``);

then Θ = Θ_hom + g Θ_unit. Steps 1-3 belong to a :class:`Thermal` backend: the 1-D FE
model (:mod:`fe_frog.models.fe.problem`) or a reduced model. The coupler owns the body, the
schemes, the stick/slip events, adaptivity and the output milestones, and imports no
DOLFINx. Stepping knows nothing about files: :meth:`Coupler.evolve` yields a
:class:`StepInfo` per accepted step and the writers consume them.

Set-valued friction (``friction = "set-valued"``) adds stick/slip modes whose
switching instants are located inside the step by root finding.

Unilateral contact (``contact = "unilateral"``, the default) adds a second pair of
events: the walls can only push, p = max(0, wall reaction). While the contact is open
p = 0, there is no friction and no frictional heat, the body moves under the applied
force alone, and the walls exchange heat with the Biot number ``Bi_gap``. Contact loss
(the reaction of the closed stage turns negative) and closure (the reaction the free
plate would have turns positive: its thermal expansion fills the gap) are located
inside the step with the same root finder as stick and slip.

The parts live next to this module: the data (:class:`Snapshot`, :class:`State`,
:class:`StepInfo`, ...) in :mod:`fe_frog.engine.state`, the backend interface in
:mod:`fe_frog.engine.thermal`, the stage solves in :mod:`fe_frog.engine.stages` and the
events in :mod:`fe_frog.engine.events`; their names are importable from here too. This
module holds the step (accept or reject, adaptivity, the maximum-principle guard), the
run loop, the output of a step and the state hand-over.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from fe_frog.cloop import layout as loop_layout
from fe_frog.config.scene import Scene
from fe_frog.engine.events import CHATTER_EVENTS as CHATTER_EVENTS
from fe_frog.engine.events import Events
from fe_frog.engine.stages import Stages
from fe_frog.engine.state import _SNAPSHOT_SCALARS as _SNAPSHOT_SCALARS
from fe_frog.engine.state import (
    SLIP_BWD,
    SLIP_FWD,
    STICK,
    Counters,
    RunStopped,
    Snapshot,
    State,
    StepInfo,
    _ext_copy,
)
from fe_frog.engine.state import _ext_json as _ext_json
from fe_frog.engine.state import _ext_load as _ext_load
from fe_frog.engine.thermal import Thermal
from fe_frog.engine.timestepping import SCHEMES, Controller
from fe_frog.physics.body import RigidBody, StepTooLarge

_BACKWARD_EULER = SCHEMES["be"]()

__all__ = [
    "STICK", "Counters", "Coupler", "RunStopped", "Snapshot", "State", "StepInfo", "Thermal",
]  # fmt: skip

#: Relative slack of the maximum-principle monitor (see :meth:`Coupler._mp_excess`):
#: round-off only. A false alarm costs one backward-Euler step, a missed one an overshoot.
MP_RTOL = loop_layout.MP_RTOL


def _two_sum(a: float, b: float) -> tuple[float, float]:
    """s + e = a + b exactly, s = fl(a + b) (Knuth)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)



class Coupler(Stages, Events):
    """Time integration of the coupled frog-slider on a :class:`Thermal` backend.

    Args:
        comm: MPI communicator (first argument of anything collective).
        scene: the validated scene.
        thermal: the heat/pressure backend.
    """

    def __init__(self, comm, scene: Scene, thermal: Thermal) -> None:
        self.comm = comm
        self.scene = scene
        self.th = thermal
        self.model_name = thermal.model_name
        v = scene.values
        grp = scene.groups
        self.Bi = grp["Bi"]
        self.gamma = grp["gamma"]
        self.eps1 = grp["eps1"]
        self.m0 = grp["m0"]
        self.body = RigidBody(self.eps1, self.m0, self.gamma, scene.friction)
        self.h_T, self.h_F = scene.h_T, scene.h_F
        self.velocity_drive = scene.zdot_drive
        self.set_valued = scene.friction.mode == "set-valued" and self.velocity_drive is None
        self.staggered = v["coupling"] == "staggered"
        self.fixed_point = v["coupling"] == "fixed-point"
        self.coupling_tol = v["coupling_tol"]
        self.coupling_max_iter = v["coupling_max_iter"]
        self.scheme = SCHEMES[v["scheme"]]()
        self.adaptive = bool(v["adaptive"])
        self.rtol, self.atol = v["rtol"], v["atol"]
        dt_max = v["dt_max"] if v["dt_max"] is not None else v["output_dtau"]
        #: the output interval honoured: a fixed step longer than output_dtau is kept, and
        #: the outputs then fall on every step boundary (never a silently shorter step)
        self.output_dtau = (
            v["dt"] if not v["adaptive"] and v["dt"] > v["output_dtau"] else v["output_dtau"]
        )
        self.controller = Controller(max(dt_max, v["dt"]), v["dt_min"])
        self.runaway_p = v["runaway_p"]
        #: p = max(0, wall reaction) with contact loss and closure as events (1-D models)
        self.unilateral = v["contact"] == "unilateral" and not thermal.own_contact
        self.Bi_gap = self.Bi if v["Bi_gap"] is None else float(v["Bi_gap"])
        self.contact_open = False
        #: thermal contact beyond the paper (h(p), h(gap), partition, conducting walls)
        from fe_frog.physics.walls import Walls, walls_active

        self.walls = Walls(scene) if walls_active(v) else None
        self.H0 = 0.0
        #: why a reduced model runs the Python loop under engine = "auto" (for the summary)
        self.engine_why: list[str] = []
        #: called as f(scheme, dt, dt_prev, specs, stages, mode) after every trial step
        #: (the last call before an accepted step is that step); see fe_frog.analysis.floquet
        self.trial_observer = None
        make = thermal.vector
        self.now = Snapshot(make())
        self.prev = Snapshot(make())
        self._stage = [Snapshot(make()), Snapshot(make())]
        self._r = [make(), make()]
        if self.walls is not None:
            for snap in (self.now, self.prev, *self._stage):
                snap.ext = self._new_ext()
            n = self.walls.layer.n + 1 if self.walls.layer is not None else 0
            self._rl = [np.zeros(n), np.zeros(n)]
            right = self.walls.right
            n = right.layer.n + 1 if right is not None and right.layer is not None else 0
            self._rlR = [np.zeros(n), np.zeros(n)]
        self._e = make()
        self.tau = 0.0
        self.dt_prev: float | None = None
        self.mode: int | None = None
        self.dt_next = v["dt"] if not self.adaptive else self.controller.level(v["dt"])
        self.counters = Counters()
        self.E0 = 0.0
        self.S0 = 0.0
        self._set_initial_state()

    def _set_initial_state(self) -> None:
        v = self.scene.values
        self.th.set_initial(self.now.theta)
        zd = self.velocity_drive(0.0) if self.velocity_drive is not None else float(v["zdot0"])
        self.reset_state(zd=zd, z=float(v["z0"]), tau=0.0)
        self._mp_lo, self._mp_hi = self._theta0_range()

    def reset_state(self, *, zd: float, z: float = 0.0, tau: float = 0.0) -> None:
        """Start afresh from the θ already in ``self.now.theta`` with velocity ``zd``.

        Everything else is derived from that state alone: p, θ(±1), F, g, the body mode,
        no multistep history, zero energy totals, new counters, and the maximum-principle
        monitor switched off (its bounds are the data *up to now*, which a state put in
        from outside does not have). Shooting and continuation set states this way, so
        the flow map depends on the state only (collective).
        """
        th = self.th
        now = self.now
        now.z, now.zd = z, zd
        now.p = now.reaction = th.pressure(now.theta)
        self.contact_open = self.unilateral and now.p < 0.0
        if self.contact_open:
            now.p = 0.0
        now.wall = th.wall_sum(now.theta)
        now.hF = self.h_F(tau)
        now.hT = self.h_T(tau)
        now.F = self.body.coefficient(now.zd)[0] if not self.contact_open else 0.0
        now.g = self.gamma * now.F * now.zd * now.p
        for k in ("W", "Q", "Wc", "Qc", "dW", "dQ"):
            setattr(now, k, 0.0)
        self.E0 = th.balance_integral(now.theta)
        self.S0 = th.integral(now.theta) - self.E0 if th.static_energy else 0.0
        self.tau, self.dt_prev, self.mode = tau, None, None
        if self.set_valued:
            h_next = self.h_F(tau + 1e-12 * max(1.0, self.scene["dt"]))
            self.mode = self._mode_at_rest(now, h_next)
            if now.zd != 0.0:
                self.mode = SLIP_FWD if now.zd > 0 else SLIP_BWD
            now.F = self._stick_coefficient(now) if self.mode == STICK else now.F
            now.F = 0.0 if self.contact_open else now.F
        self.prev.copy_scalars(now)
        th.combine(self.prev.theta, [(1.0, now.theta)])
        if self.walls is not None:
            for k in self.walls.ledger:
                now.ext[k] = now.ext["d" + k] = 0.0
            _ext_copy(self.prev.ext, now.ext)
            self.H0 = self.walls.stored_heat(now.ext)
        self.counters = Counters()
        self._mp_lo, self._mp_hi = -math.inf, math.inf
        self._check_finite(now)

    def _theta0_range(self) -> tuple[float, float]:
        """min and max of θ0 (the initial data of the maximum principle)."""
        th0 = self.scene["theta0"]
        now = self.now
        vals = [0.5 * now.wall, now.p]
        if isinstance(th0, str):
            from fe_frog.core.expressions import Expression

            f = Expression(th0, "x", "theta0").array(np.linspace(-1.0, 1.0, 20001))
            pad = 1e-6 * (f.max() - f.min())  # nodes between the samples
            vals.extend([f.min() - pad, f.max() + pad])
        else:
            vals.append(float(th0))
        return float(min(vals)), float(max(vals))

    # ------------------------------------------------------- maximum principle
    def _mp_bounds(self, stages: list[Snapshot]) -> tuple[float, float]:
        """Bounds of θ by its data up to the end of a trial step.

        The frictional flux g ≥ 0 only adds heat, and at a wall maximum the Robin
        condition (15) gives Bi θ ≤ Bi h_T + g; so min(θ0, inf h_T) ≤ θ ≤ max(θ0,
        sup (h_T + g/Bi)) over the past, which lumped P1 keeps discretely (M-matrix).
        """
        if self.walls is not None:  # the bounds assume the paper's walls (docs/thermal-contact)
            return -math.inf, math.inf
        lo, hi = self._mp_lo, self._mp_hi
        for Y in (self.now, *stages):
            lo = min(lo, Y.hT)
            hi = max(hi, Y.hT + max(Y.g, 0.0) / self.Bi) if self.Bi > 0.0 else math.inf
        return lo, hi

    def _mp_excess(self, stages: list[Snapshot]) -> float:
        """How far the step's wall temperature or p left the data bounds (0 when inside).

        θ(±1) lies between min θ and max θ, and p ≤ mean θ ≤ max θ (p = mean θ in 1-D, a
        fraction of it for a plate free to expand), so they must obey the bounds.
        Second-order schemes (negative history weights) overshoot them when dt is long
        against the thermal time; backward Euler never does.
        """
        lo, hi = self._mp_bounds(stages)
        end = stages[-1]
        wall = 0.5 * end.wall
        tol = MP_RTOL * max(1.0, abs(lo), abs(hi) if math.isfinite(hi) else 0.0)
        return max(0.0, max(wall, end.p) - hi - tol, lo - wall - tol)

    # ------------------------------------------------------- thermal contact (walls)
    def walls_balance(self) -> dict | None:
        """The wall ledger: heat put in by friction, into the walls, through their far sides."""
        if self.walls is None:
            return None
        now = self.now
        E = self.th.balance_integral(now.theta) - self.E0
        lay = self.walls.layer
        H = self.walls.stored_heat(now.ext) - self.H0
        fric, win, far = now.ext["Fric"], now.ext["Win"], now.ext["Far"]
        # conducting: plate + walls change = friction + far-side inflow; sink: the plate's
        # change plus what went into the sinks = friction
        total = (E + H) - (fric + far) if lay is not None else (E + win) - fric
        if self.walls.right is not None:  # per wall: the sinks' part of win leaves the system
            sink = self.walls.sink_inflow(now.ext)
            total = (E + H + sink) - (fric + far)
            per = {"into_right_wall": now.ext["WinR"], "far_side_inflow_right": now.ext["FarR"]}
        scale = max(1.0, abs(fric), abs(E), abs(H), abs(win), abs(far))
        return {
            "friction_heat": fric, "into_walls": win, "far_side_inflow": far,
            "plate_heat_change": E, "walls_heat_change": H,
            "walls_residual": (((H - (win + far)) / scale) if lay is not None else 0.0)
            if self.walls.right is None else (H - ((win - sink) + far)) / scale,
            **(per if self.walls.right is not None else {}),
            "total_residual": total / scale,
            "plate_share": (E / fric) if fric != 0.0 else None,
            **self.walls.describe(),
        }  # fmt: skip

    # ----------------------------------------------------------------- error
    def _error_norm(self, stages: list[Snapshot], dt: float, keep: bool) -> float:
        """Embedded SDIRK2 estimate, filtered through (M + γ dt Kt)⁻¹ M for stiffness."""
        sch = self.scheme
        k = sch.d / sch.gamma
        Y0, Y1 = stages
        e = self._e
        self.th.combine(e, [(k, Y1.theta), (-k, self._r[1]), (-k, Y0.theta), (k, self.now.theta)])
        err_theta = self.th.error_norm(
            e, sch.gamma * dt, self.now.theta, Y1.theta, self.rtol, self.atol, keep=keep
        )
        kk = (1.0 - sch.gamma) / sch.gamma  # stage-2 history weights, see SDIRK2.stages
        zd_r1 = (1.0 - kk) * self.now.zd + kk * Y0.zd
        z_r1 = (1.0 - kk) * self.now.z + kk * Y0.z
        e_zd = k * ((Y1.zd - zd_r1) - (Y0.zd - self.now.zd)) / max(abs(Y1.dG), 1.0)
        e_z = k * ((Y1.z - z_r1) - (Y0.z - self.now.z))
        err_zd = abs(e_zd) / (self.atol + self.rtol * max(abs(self.now.zd), abs(Y1.zd)))
        err_z = abs(e_z) / (self.atol + self.rtol * max(abs(self.now.z), abs(Y1.z)))
        return max(err_theta, err_zd, err_z)

    # ----------------------------------------------------------------- stepping
    def _agree(self, *vals: float) -> tuple[float, ...]:
        """Decision inputs (error norm, event function) made equal on every rank.

        They are computed from allreduced scalars and so agree already wherever MPI's
        allreduce gives every rank the same bits (recommended, not required, by the MPI
        standard). The max over ranks is exact and order-independent, so accept/reject
        and stick/slip are decided identically on every rank whatever the MPI library.
        """
        if self.comm.size == 1:
            return vals
        from mpi4py import MPI

        buf = np.array(vals, dtype=float)
        self.comm.Allreduce(MPI.IN_PLACE, buf, op=MPI.MAX)
        return tuple(float(x) for x in buf)

    def _check_finite(self, snap: Snapshot) -> None:
        vals = (snap.z, snap.zd, snap.p, snap.wall)
        if not all(math.isfinite(x) for x in vals):
            raise RunStopped(
                "non-finite",
                f"non-finite state at tau = {self.tau:.6g}: z, zdot, p, theta_wall = {vals}",
            )

    def _accept(self, stages: list[Snapshot], dt: float) -> None:
        end = stages[-1]
        now = self.now
        self._mp_lo, self._mp_hi = self._mp_bounds(stages)
        end.W, end.Wc = _two_sum(now.W, now.Wc + end.dW)
        end.Q, end.Qc = _two_sum(now.Q, now.Qc + end.dQ)
        if end.ext is not None:
            for k in ("Fric", "Win", "Far"):
                end.ext[k] = now.ext[k] + end.ext["d" + k]
        # rotate buffers: prev <- now, now <- end, stage slot <- old prev
        old_prev = self.prev
        self.prev = self.now
        self.now = end
        self._stage[self._stage.index(end)] = old_prev
        if self.scheme.uses_history:
            self.dt_prev = dt
        self.tau += dt
        self.counters.steps += 1
        self._check_finite(self.now)

    def advance(self, dt: float, *, keep: bool = True) -> tuple[bool, float, str | None]:
        """Try one step of size dt. Returns (accepted, dt_taken, event)."""
        mode = self.mode
        try:
            stages = self._trial(dt, mode, keep)
        except StepTooLarge as exc:
            if not self.adaptive:
                raise RunStopped("step-too-large", f"at tau = {self.tau:.6g}: {exc}") from None
            self.counters.rejected += 1
            self.dt_next = self.controller.level(loop_layout.REJECT_SHRINK * dt)
            return False, 0.0, None
        err = self._error_norm(stages, dt, keep) if self.adaptive else 0.0
        modes = self.set_valued and not self.contact_open  # no stick or slip off the walls
        phi = self._event_function(stages, mode) if modes else -1.0
        excess = self._mp_excess(stages)
        if self.unilateral:
            err, phi, excess, phi_c = self._agree(err, phi, excess, self._contact_function(stages))
        else:
            err, phi, excess = self._agree(err, phi, excess)
            phi_c = -1.0
        scheme = None
        if excess > 0.0 and self.adaptive:  # an overshoot is an error like any other
            lo, hi = self._mp_bounds(stages)
            err = max(err, excess / (self.atol + self.rtol * max(1.0, abs(lo), abs(hi))))
        elif excess > 0.0 and self.scheme.order > 1:
            # Fixed step longer than the thermal time: the second-order step overshot the
            # data bounds. Redo it with backward Euler, which keeps them (counted).
            scheme = _BACKWARD_EULER
            try:
                stages = self._trial(dt, mode, keep, scheme=scheme)
            except StepTooLarge as exc:
                raise RunStopped("step-too-large", f"at tau = {self.tau:.6g}: {exc}") from None
            fb = self.counters.extra
            fb["monotone_fallbacks"] = fb.get("monotone_fallbacks", 0) + 1
            if modes:
                (phi,) = self._agree(self._event_function(stages, mode))
            if self.unilateral:
                (phi_c,) = self._agree(self._contact_function(stages))
        if self.adaptive:
            if err > 1.0:
                self.counters.rejected += 1
                self.dt_next = self.controller.propose(dt, err)
                return False, 0.0, None
            proposal = self.controller.propose(dt, err)
            # a step shortened to hit an output time says little about the next one
            self.dt_next = proposal if keep else max(proposal, self.dt_next)
        event = None
        if phi_c > 0.0:  # contact loss or closure inside the step
            dt = self._locate_event(dt, mode, phi_c, scheme, contact=True)
            stages = self._trial(dt, mode, keep=False, scheme=scheme)
            event = "contact-closure" if self.contact_open else "contact-loss"
            if modes:  # a stick/slip switch before the contact event comes first
                (phi,) = self._agree(self._event_function(stages, mode))
        if modes:
            if phi > 0.0:
                dt = self._locate_event(dt, mode, phi, scheme)
                stages = self._trial(dt, mode, keep=False, scheme=scheme)
                event = "stick-to-slip" if mode == STICK else "slip-to-stop"
        self._accept(stages, dt)
        if event in ("contact-loss", "contact-closure"):
            self._switch_contact(event)
        elif event is not None:
            self._switch_mode(event)
        return True, dt, event

    # ----------------------------------------------------------------- output
    def info(self, dt: float, *, milestone: bool = False, event: str | None = None) -> StepInfo:
        """A :class:`StepInfo` of the current state (collective: one dot product)."""
        now = self.now
        th = self.th
        E = th.balance_integral(now.theta)
        scale = max(1.0, abs(now.W) + abs(now.Q), abs(E))
        defect = ((th.integral(now.theta) - E) - self.S0) / scale if th.static_energy else 0.0
        net = (now.W + now.Q) + (now.Wc + now.Qc)  # W + Q of opposite sign: exact sum
        stick = self.mode == STICK if self.set_valued and not self.contact_open else False
        return StepInfo(
            tau=self.tau,
            z=now.z,
            zdot=now.zd,
            p=now.p,
            theta_wall=0.5 * now.wall,
            F=now.F,
            friction_force=self.eps1 * now.F * now.p,
            applied_force=self.eps1 * self.m0 * now.hF,
            stick=stick,
            dt=dt,
            energy_residual=((E - self.E0) - net) / scale,
            energy_defect=defect,
            milestone=milestone,
            event=event,
            contact=not self.contact_open,
            gap=-now.reaction if self.contact_open else 0.0,
        )

    # ----------------------------------------------------------------- run
    def evolve(self, tau_end: float | None = None, output_dtau: float | None = None):
        """Advance to ``tau_end``, yielding a :class:`StepInfo` after every accepted step.

        Output milestones k·output_dtau are hit exactly (``info.milestone``).
        """
        v = self.scene.values
        tau_end = v["tau_end"] if tau_end is None else tau_end
        out_dt = self.output_dtau if output_dtau is None else output_dtau
        k_next = math.floor(self.tau / out_dt + 1e-9) + 1
        while self.tau < tau_end * (1.0 - 1e-14):
            mark = min(k_next * out_dt, tau_end)
            remaining = mark - self.tau
            dt = self.dt_next
            keep = True
            if dt >= remaining * (1.0 - 1e-9):
                dt, keep = remaining, math.isclose(remaining, self.dt_next, rel_tol=1e-9)
                if keep:
                    dt = self.dt_next
            if dt < self.controller.dt_min:
                raise self._dt_underflow(dt)
            accepted, taken, event = self.advance(dt, keep=keep)
            if not accepted:
                continue
            milestone = False
            if abs(self.tau - mark) <= 1e-9 * max(out_dt, 1.0):
                self.tau = mark
                milestone = True
                k_next += 1
            info = self.info(taken, milestone=milestone, event=event)
            yield info
            self._check_chatter(taken, event)
            if info.p > self.runaway_p or abs(info.zdot) > 1e12:
                raise self._runaway(info.p, info.zdot, info.F)

    def _dt_underflow(self, dt: float) -> RunStopped:
        return RunStopped(
            "dt-underflow",
            f"step size {dt:.3g} fell below dt_min = {self.controller.dt_min:g} "
            f"at tau = {self.tau:.6g}",
        )

    def _runaway(self, p: float, zdot: float, F: float) -> RunStopped:
        """The diagnosis of a run whose p (or ż) left every physical scale."""
        nu = self.gamma * abs(F * zdot) / self.Bi if self.Bi > 0 else math.inf
        what = (
            "frictional thermo-elastic instability"
            if nu > 1.0
            else "not the frictional instability: the loads drive it"
        )
        return RunStopped(
            "runaway",
            f"runaway at tau = {self.tau:.6g}: p = {p:.4g} > runaway_p = "
            f"{self.runaway_p:g}, |zdot| = {abs(zdot):.4g} ({what}, "
            f"nu = gamma F v / Bi = {nu:.3g})",
        )

    # ----------------------------------------------------------------- state
    def state(self) -> State:
        """A copy of the current :class:`State`."""
        snaps = []
        for src in (self.now, self.prev):
            snap = Snapshot(self.th.vector())
            self.th.combine(snap.theta, [(1.0, src.theta)])
            snap.copy_scalars(src)
            if src.ext is not None:
                snap.ext = copy.deepcopy(src.ext)
            snaps.append(snap)
        return State(
            tau=self.tau, now=snaps[0], prev=snaps[1], dt_prev=self.dt_prev,
            dt_next=self.dt_next, mode=self.mode, E0=self.E0,
            counters=copy.deepcopy(self.counters), bounds=(self._mp_lo, self._mp_hi),
            contact_open=self.contact_open, S0=self.S0, H0=self.H0,
        )  # fmt: skip

    def set_state(self, st: State) -> None:
        """Continue from ``st`` (a :meth:`state` taken earlier, or a checkpoint's)."""
        for dst, src in ((self.now, st.now), (self.prev, st.prev)):
            if dst.theta is not src.theta:
                self.th.combine(dst.theta, [(1.0, src.theta)])
            dst.copy_scalars(src)
            if dst.ext is not None and src.ext is not None and dst.ext is not src.ext:
                _ext_copy(dst.ext, src.ext)
        self.H0 = st.H0
        self.tau, self.dt_prev, self.dt_next = st.tau, st.dt_prev, st.dt_next
        self.mode, self.E0, self.S0 = st.mode, st.E0, st.S0
        self.counters = copy.deepcopy(st.counters)
        self._mp_lo, self._mp_hi = st.bounds
        self.contact_open = st.contact_open and self.unilateral
        if self.contact_open:
            self.now.reaction = self.th.pressure(self.now.theta)

    def operators_built(self) -> int:
        """Operator factorizations of the backend so far."""
        return self.th.operators_built()

    def describe(self) -> dict:
        """The model, as the summary reports it."""
        d = {**self.th.describe(), "coupling": self.scene["coupling"], "engine": "python"}
        if self.engine_why:
            d["engine_why"] = self.engine_why
        if self.walls is not None:
            d["walls"] = self.walls.describe()
        return d

    def destroy(self) -> None:
        """Free the backend's resources."""
        self.th.destroy()
