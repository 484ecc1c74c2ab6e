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
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fe_frog.cloop import layout as loop_layout
from fe_frog.config.scene import Scene
from fe_frog.engine.timestepping import SCHEMES, Controller, StageSpec
from fe_frog.physics.body import RigidBody, StepTooLarge

_BACKWARD_EULER = SCHEMES["be"]()

__all__ = [
    "STICK", "Counters", "Coupler", "RunStopped", "Snapshot", "State", "StepInfo", "Thermal",
]  # fmt: skip

#: Body modes. Regularized friction and velocity drive have no modes (``None``).
#: (The codes the compiled loop shares: :mod:`fe_frog.cloop.layout`.)
STICK, SLIP_FWD, SLIP_BWD = (
    loop_layout.MODE_STICK, loop_layout.MODE_SLIP_FWD, loop_layout.MODE_SLIP_BWD
)


class RunStopped(RuntimeError):
    """The run stopped early with a diagnosis (runaway, step-size underflow, ...)."""

    def __init__(self, status: str, message: str) -> None:
        super().__init__(message)
        self.status = status


@dataclass(eq=False)  # identity comparison: the buffers are rotated by identity
class Snapshot:
    """The discrete state at one time level or stage."""

    theta: Any
    z: float = 0.0
    zd: float = 0.0
    W: float = 0.0  #: ∫ 2 g dτ: frictional heat put into the plate (both walls)
    Q: float = 0.0  #: ∫ Bi (2 h_T − θ(-1) − θ(1)) dτ: heat exchanged with the walls
    p: float = 0.0
    g: float = 0.0
    F: float = 0.0
    wall: float = 0.0  #: θ(-1) + θ(1)
    hF: float = 0.0
    dG: float = 1.0
    #: W and Q are compensated sums: the totals are W + Wc and Q + Qc (|Wc| ≤ ulp(W)/2),
    #: so the balance closes to round-off of the *step* increments, not of the totals,
    #: and does not drift over long runs. dW, dQ: increments since the step's start.
    Wc: float = 0.0
    Qc: float = 0.0
    dW: float = 0.0
    dQ: float = 0.0
    hT: float = 0.0  #: h_T at the stage time (the data of the maximum principle)
    #: The wall reaction of the stage (= p while in contact; while the contact is open the
    #: reaction the plate would have if held at the walls: minus the gap). Not part of the
    #: state: it is recomputed from θ where needed.
    reaction: float = 0.0
    #: the wall model's part of the state (fe_frog.physics.walls; None for the paper's walls): the
    #: conducting layer's temperatures and the wall ledger. Not a dataclass field, so the
    #: scalar tables (compiled loop, shooting) do not see it.
    ext = None

    def copy_scalars(self, other: Snapshot) -> None:
        """Copy every scalar field from ``other``."""
        for name in _SNAPSHOT_SCALARS:
            setattr(self, name, getattr(other, name))


#: The scalar fields of a Snapshot, in the order the compiled loop shares them
#: (one table: :mod:`fe_frog.cloop.layout`).
_SNAPSHOT_SCALARS = loop_layout.SNAPSHOT_SCALARS

#: located events in a row, each with a step below dt_min, that stop a run (chatter)
CHATTER_EVENTS = 8

#: Relative slack of the maximum-principle monitor (see :meth:`Coupler._mp_excess`):
#: round-off only. A false alarm costs one backward-Euler step, a missed one an overshoot.
MP_RTOL = loop_layout.MP_RTOL


def _two_sum(a: float, b: float) -> tuple[float, float]:
    """s + e = a + b exactly, s = fl(a + b) (Knuth)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@dataclass
class StepInfo:
    """What an accepted step hands to the output callbacks."""

    tau: float
    z: float
    zdot: float
    p: float
    theta_wall: float
    F: float
    friction_force: float
    applied_force: float
    stick: bool
    dt: float
    energy_residual: float
    milestone: bool = False
    event: str | None = None
    contact: bool = True  #: False while the plate is off the walls (unilateral contact)
    gap: float = 0.0  #: the gap at each wall while open, by U* (−(wall reaction))
    #: the model's own energy defect (the static correction of modal truncation, eq. (28))
    energy_defect: float = 0.0


@dataclass
class Counters:
    """Work counters reported in the summary."""

    steps: int = 0
    rejected: int = 0
    events: int = 0
    event_trials: int = 0
    stick_to_slip: int = 0
    slip_to_stick: int = 0
    contact_loss: int = 0
    contact_closure: int = 0
    extra: dict = field(default_factory=dict)


@dataclass(eq=False)
class State:
    """Everything needed to continue a run, in one object.

    θ and the scalars at τ (``now``) and at the previous time level (``prev``: BDF2's
    history), the previous and next step sizes, the body's stick/slip mode, the stored
    heat at τ = 0 (``E0``, for the energy balance), the counters, the bounds of the
    maximum-principle monitor, and whether the contact is open. :meth:`Coupler.state`
    returns a copy; :meth:`Coupler.set_state` continues from one;
    :mod:`fe_frog.engine.checkpoint` writes one to disk and reads it back.
    """

    tau: float
    now: Snapshot
    prev: Snapshot
    dt_prev: float | None
    dt_next: float
    mode: int | None
    E0: float
    counters: Counters
    bounds: tuple[float, float] = (-math.inf, math.inf)
    contact_open: bool = False
    #: the model's static heat at τ = 0 (see :meth:`Thermal.balance_integral`)
    S0: float = 0.0
    #: the walls' stored heat at τ = 0 (conducting walls, fe_frog.physics.walls)
    H0: float = 0.0

    def scalars(self) -> dict:
        """The JSON-serializable part (everything but the two θ vectors)."""
        from dataclasses import asdict

        return {
            "tau": self.tau,
            "dt_prev": self.dt_prev,
            "dt_next": self.dt_next,
            "mode": self.mode,
            "E0": self.E0,
            "S0": self.S0,
            "counters": asdict(self.counters),
            "bounds": list(self.bounds),
            "contact_open": self.contact_open,
            "now": {k: getattr(self.now, k) for k in _SNAPSHOT_SCALARS},
            "prev": {k: getattr(self.prev, k) for k in _SNAPSHOT_SCALARS},
            **({"walls": [_ext_json(self.now.ext), _ext_json(self.prev.ext)], "H0": self.H0}
               if self.now.ext is not None else {}),
        }  # fmt: skip

    @classmethod
    def from_scalars(cls, d: dict, theta_now: Any, theta_prev: Any) -> State:
        """Rebuild from :meth:`scalars` and the two θ vectors."""
        snaps = []
        for key, theta in (("now", theta_now), ("prev", theta_prev)):
            snap = Snapshot(theta)
            for k, val in d[key].items():
                setattr(snap, k, val)
            if "walls" in d:
                snap.ext = _ext_load(d["walls"][len(snaps)])
            snaps.append(snap)
        return cls(
            tau=d["tau"], now=snaps[0], prev=snaps[1], dt_prev=d["dt_prev"],
            dt_next=d["dt_next"], mode=d["mode"], E0=d["E0"],
            counters=Counters(**d["counters"]), bounds=tuple(d["bounds"]),
            contact_open=bool(d.get("contact_open", False)), S0=float(d.get("S0", 0.0)),
            H0=float(d.get("H0", 0.0)),
        )  # fmt: skip


def _ext_json(ext: dict) -> dict:
    """A snapshot's wall part as JSON (floats by repr: exact)."""
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in ext.items()}


def _ext_load(d: dict) -> dict:
    return {k: (np.array(v, dtype=float) if isinstance(v, list) else v) for k, v in d.items()}


def _ext_copy(dst: dict, src: dict) -> None:
    for k, v in src.items():
        if isinstance(v, np.ndarray):
            dst[k][...] = v
        else:
            dst[k] = v


class Thermal:
    """Interface of a heat/pressure backend (steps 1-3 of every stage).

    A backend owns the temperature representation (FE vector, modal amplitudes, ...);
    the coupler only combines, scales and passes its vectors around. Every method
    that returns a float is collective and returns the same value on every rank.
    """

    comm: Any
    model_name = "base"
    #: True for a backend that resolves unilateral contact itself (the 2-D plate's active
    #: set): the coupler then applies no contact complementarity of its own.
    own_contact = False

    def vector(self) -> Any:
        """A new temperature vector."""
        raise NotImplementedError

    def set_initial(self, out: Any) -> None:
        """out = θ0 of the scene."""
        raise NotImplementedError

    def combine(self, out: Any, terms: list[tuple[float, Any]]) -> None:
        """out = Σ a X."""
        raise NotImplementedError

    def axpy(self, out: Any, a: float, x: Any) -> None:
        """out += a x."""
        raise NotImplementedError

    def stage_hom(self, c: float, r: Any, q: float, out: Any, *, keep: bool) -> None:
        """out = Θ_hom: the stage (M + c Kt) Θ = M r + c q b with the known flux q."""
        raise NotImplementedError

    def unit(self, c: float, *, keep: bool) -> tuple[Any, float, float]:
        """(Θ_unit, p(Θ_unit), wall sum of Θ_unit) for coefficient c (cached)."""
        raise NotImplementedError

    def stage_exp(self, h: float, x: Any, q: float, out: Any, *, order: int, keep: bool) -> None:
        """out = Θ_hom of an exponential heat step of length h from x (schemes etd1/etd2).

        The heat part is integrated exactly, with the flux q (known part) at the step's
        end held over the step (order 1) or linear from x's flux (order 2).
        """
        raise NotImplementedError(f"model {self.model_name!r} has no exponential heat step")

    def unit_exp(self, h: float, *, order: int, keep: bool) -> tuple[Any, float, float]:
        """(Θ_unit, p, wall sum) of the exponential step for a unit frictional flux."""
        raise NotImplementedError(f"model {self.model_name!r} has no exponential heat step")

    def pressure(self, theta: Any) -> float:
        """Contact pressure p(θ)."""
        raise NotImplementedError

    #: True when :meth:`integral` holds heat outside the discrete balance (see below)
    static_energy = False

    def balance_integral(self, theta: Any) -> float:
        """The heat ∫θ dx that the discrete energy balance tracks (collective).

        It is :meth:`integral` for every model but the modal one with its static
        correction, whose quasi-static tail R_p q follows the flux q instantly: that part
        of ∫θ is no heat any flux brought in, and is reported as the model's energy
        defect (``StepInfo.energy_defect``) apart from the discrete residual.
        """
        return self.integral(theta)

    def restage(self, p: float) -> bool:
        """After a stage whose pressure came out as p: True if the stage must be solved again.

        A backend whose frictional flux has a state-dependent distribution (the 2-D plate:
        P(z)/p̄, and the contact set) freezes it within a stage and updates it here; the
        1-D backends have none and never ask for a re-solve.
        """
        return False

    def wall_sum(self, theta: Any) -> float:
        """θ(-1) + θ(1)."""
        raise NotImplementedError

    def integral(self, theta: Any) -> float:
        """∫ θ dx (the stored heat)."""
        raise NotImplementedError

    def error_norm(self, e: Any, c: float, now: Any, new: Any, rtol: float, atol: float,
                   *, keep: bool) -> float:  # fmt: skip
        """max |(M + c Kt)⁻¹ M e| / (atol + rtol max(|now|, |new|)) (filtered estimate)."""
        raise NotImplementedError

    def gather(self, theta: Any):
        """(coordinates, values) of θ on rank 0 (None elsewhere), for checkpoints."""
        raise NotImplementedError

    def scatter(self, x, values, out: Any) -> bool:
        """out = checkpoint values; True when the coordinates matched exactly."""
        raise NotImplementedError

    def operators_built(self) -> int:
        """How many operator factorizations were made."""
        return 0

    def describe(self) -> dict:
        """Name, pressure mode, size, and what is computed or skipped."""
        raise NotImplementedError

    def destroy(self) -> None:
        """Free resources."""


class Coupler:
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
            from fe_frog.physics.walls import LEDGER

            for k in LEDGER:
                now.ext[k] = now.ext["d" + k] = 0.0
            _ext_copy(self.prev.ext, now.ext)
            lay = self.walls.layer
            self.H0 = 2.0 * lay.heat(now.ext["layer"]) if lay is not None else 0.0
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

    def _mode_at_rest(self, snap: Snapshot, hF: float) -> int:
        if self.body.sticks(hF, snap.p):
            return STICK
        return SLIP_FWD if self.m0 * hF > 0 else SLIP_BWD

    def _stick_coefficient(self, snap: Snapshot) -> float:
        return self.m0 * snap.hF / snap.p if snap.p > 0.0 else 0.0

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
        from fe_frog.physics.walls import LEDGER

        lay = self.walls.layer
        ext: dict = {"layer": np.full(lay.n + 1, self.walls.theta0) if lay is not None else None}
        for k in LEDGER:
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
        led = dict.fromkeys(LEDGER, 0.0)
        for name, a in spec.sources:
            X = self._source(name, stages)
            if X is now:
                continue
            for k in LEDGER:
                led[k] += a * ((X.ext[k] - now.ext[k]) if name == "n-1" else X.ext["d" + k])
        prior = stages[i - 1] if i > 0 else now
        if gap:
            w = self.velocity_drive(t) if self.velocity_drive is not None else (
                zd_r + c * self.eps1 * self.m0 * hF)  # fmt: skip

            def phase(x):
                coef = wl.affine(wl.exchange(True, x), Bo, hT, A, B, S, U, open_=True)
                return -(P_hom + coef[0] * P_unit), (w, 0.0, 0.0, 0.0, 1.0, coef)

            x0 = max(-prior.reaction, 0.0)
        else:
            body = self.body

            def phase(x):
                coef = wl.affine(wl.exchange(False, x), Bo, hT, A, B, S, U, open_=False)
                Ph, Pu = P_hom + coef[0] * P_unit, coef[1] * P_unit
                if self.velocity_drive is not None:
                    w = self.velocity_drive(t)
                    F = body.coefficient(w)[0]
                    P = body.coupled_pressure(w, Ph, Pu)
                    return P, (w, P, self.gamma * F * w * P, F, 1.0, coef)
                if mode == STICK:
                    F = self.m0 * hF / Ph if Ph > 0.0 else 0.0
                    return Ph, (0.0, Ph, 0.0, F, 1.0, coef)
                branch = 0 if mode is None else mode
                res = body.solve_stage(zd_r, c, hF, Ph, Pu, prior.zd, branch=branch)
                return res.P, (res.w, res.P, res.g, res.F, res.dG, coef)

            x0 = max(prior.p, 0.0)
        w, P, g, F, dG, coef = self._exchange_solve(phase, x0, wl.varies(gap))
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

    def walls_balance(self) -> dict | None:
        """The wall ledger: heat put in by friction, into the walls, through their far sides."""
        if self.walls is None:
            return None
        now = self.now
        E = self.th.balance_integral(now.theta) - self.E0
        lay = self.walls.layer
        H = 2.0 * lay.heat(now.ext["layer"]) - self.H0 if lay is not None else 0.0
        fric, win, far = now.ext["Fric"], now.ext["Win"], now.ext["Far"]
        # conducting: plate + walls change = friction + far-side inflow; sink: the plate's
        # change plus what went into the sinks = friction
        total = (E + H) - (fric + far) if lay is not None else (E + win) - fric
        scale = max(1.0, abs(fric), abs(E), abs(H), abs(win), abs(far))
        return {
            "friction_heat": fric, "into_walls": win, "far_side_inflow": far,
            "plate_heat_change": E, "walls_heat_change": H,
            "walls_residual": ((H - (win + far)) / scale) if lay is not None else 0.0,
            "total_residual": total / scale,
            "plate_share": (E / fric) if fric != 0.0 else None,
            **self.walls.describe(),
        }  # fmt: skip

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

    # ----------------------------------------------------------------- events
    def _event_function(self, stages: list[Snapshot], mode: int) -> float:
        """> 0 once the mode must change: slip condition in stick, reversal in slip."""
        end = stages[-1]
        if mode == STICK:
            return abs(self.m0 * end.hF) - self.body.F0 * end.p
        return -mode * end.zd

    def _contact_function(self, stages: list[Snapshot]) -> float:
        """> 0 once the contact must change: p < 0 in contact, reaction > 0 while open."""
        end = stages[-1]
        return end.reaction if self.contact_open else -end.p

    def _locate_event(
        self, dt: float, mode: int, phi_dt: float, scheme=None, *, contact: bool = False
    ) -> float:
        """Locate the switching instant in (0, dt] by the Illinois method on step length.

        ``contact``: the event of :meth:`_contact_function` (loss or closure) instead of
        the body's stick/slip switch.
        """
        now = self.now
        if contact:
            fa = self.th.pressure(now.theta) if self.contact_open else -now.p
        elif mode == STICK:
            fa = abs(self.m0 * self.h_F(self.tau)) - self.body.F0 * now.p
        else:
            fa = -mode * now.zd
        fa = min(fa, -loop_layout.EVENT_PHI_FLOOR)  # φ(0) < 0: the mode was valid at the start
        a, b, fb = 0.0, dt, phi_dt
        tol = loop_layout.EVENT_RTOL * max(1.0, self.tau) + loop_layout.EVENT_ATOL
        side = 0
        for _ in range(loop_layout.EVENT_MAX_ITER):
            if b - a <= tol:
                break
            m = b - fb * (b - a) / (fb - fa)
            if not a < m < b or fb - fa == 0.0:
                m = 0.5 * (a + b)
            trial = self._trial(m, mode, keep=False, scheme=scheme)
            phi = self._contact_function(trial) if contact else self._event_function(trial, mode)
            (fm,) = self._agree(phi)
            self.counters.event_trials += 1
            if fm > 0.0:
                b, fb = m, fm
                if side == -1:
                    fa *= 0.5
                side = -1
            else:
                a, fa = m, fm
                if side == 1:
                    fb *= 0.5
                side = 1
            if fm == 0.0:
                a = b = m
                break
        # the far end: the new mode is strictly admissible there (no zero-length chatter)
        return b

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

    def _switch_contact(self, event: str) -> None:
        """After a located contact loss or closure: p = 0 at that instant, the new phase."""
        now = self.now
        self.counters.events += 1
        now.p = now.g = 0.0
        if event == "contact-loss":
            self.counters.contact_loss += 1
            self.contact_open = True
            now.F = 0.0
        else:
            self.counters.contact_closure += 1
            self.contact_open = False
            now.F = self.body.coefficient(now.zd)[0]
            if self.set_valued:
                self.mode = self._mode_at_rest(now, now.hF)
                if now.zd != 0.0:
                    self.mode = SLIP_FWD if now.zd > 0 else SLIP_BWD
                now.F = (
                    self._stick_coefficient(now)
                    if self.mode == STICK
                    else self.body.coefficient(now.zd, self.mode)[0]
                )
        self.dt_prev = None  # a kink: restart multistep history

    def _switch_mode(self, event: str) -> None:
        now = self.now
        self.counters.events += 1
        if event == "stick-to-slip":
            self.counters.stick_to_slip += 1
            self.mode = SLIP_FWD if self.m0 * now.hF > 0 else SLIP_BWD
        else:
            now.zd = 0.0
            now.g = 0.0
            self.mode = self._mode_at_rest(now, now.hF)
            if self.mode == STICK:
                self.counters.slip_to_stick += 1
                now.F = self._stick_coefficient(now)
        self.dt_prev = None  # a kink: restart multistep history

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

    def _check_chatter(self, dt: float, event: str | None) -> None:
        """Stop when located events follow each other with steps below dt_min.

        Contact loss and closure (or stick and slip) can alternate ever faster at a
        grazing contact, a Zeno point: each located step is shorter than the last, time
        stops advancing and the run would never end. After :data:`CHATTER_EVENTS` such
        events in a row the run stops with a diagnosis instead (both engines: the
        compiled loop hands its rows through the same check).
        """
        if event is not None and dt < self.controller.dt_min:
            self._chatter = getattr(self, "_chatter", 0) + 1
            if self._chatter >= CHATTER_EVENTS:
                raise RunStopped(
                    "dt-underflow",
                    f"at tau = {self.tau:.6g}: {self._chatter} {event} events in a row with "
                    f"steps below dt_min = {self.controller.dt_min:g} (the events chatter: "
                    "a grazing contact or stick); change the loads or the initial state, or "
                    "use contact = 'bilateral' / friction = 'regularized'",
                )
        else:
            self._chatter = 0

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
