"""What the coupler hands around: the discrete state, the step report, the counters.

:class:`Snapshot` is the discrete state at one time level or stage (θ, the body's z and ż,
the pressure p, the frictional flux g, the heat totals W and Q of the energy balance);
:class:`State` is everything needed to continue a run (two time levels for BDF2's
history, the step sizes, the body's stick/slip mode, the counters), which
:mod:`fe_frog.engine.checkpoint` writes to disk. :class:`StepInfo` is what an accepted
step hands to the output, :class:`Counters` the work the summary reports, and
:class:`RunStopped` the diagnosis of a run that stopped early. Data only: this module
imports neither the scene nor a model, and no DOLFINx.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fe_frog.cloop import layout as loop_layout

__all__ = [
    "SLIP_BWD", "SLIP_FWD", "STICK", "Counters", "RunStopped", "Snapshot", "State", "StepInfo",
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
    maximum-principle monitor, and whether the contact is open.
    :meth:`~fe_frog.engine.coupler.Coupler.state` returns a copy;
    :meth:`~fe_frog.engine.coupler.Coupler.set_state` continues from one;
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
    #: the model's static heat at τ = 0
    #: (see :meth:`~fe_frog.engine.thermal.Thermal.balance_integral`)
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
