"""Time schemes as data, and the adaptive step-size controller. No DOLFINx here.

Every scheme is a sequence of implicit stages of one common form,

    Y_i = Σ_j α_ij X_j + c_i f(Y_i),   c_i = cfac_i · dt,   at τ_n + tfac_i · dt,

where the X_j are known states (the step's start "n", the previous step "n-1", or an
earlier stage "s0"). The heat solve, the pressure and the body all use the same
(α, c) of a stage, so the coupled system is advanced by one consistent scheme.

* ``be``: backward Euler, order 1, L-stable.
* ``bdf2``: variable-step BDF2, order 2, started (and restarted after a friction
  event) by one backward-Euler step, so it does not ring on the Robin jump at τ = 0.
* ``sdirk2``: Alexander's two-stage L-stable, stiffly accurate SDIRK, order 2, with
  an embedded first-order solution for the error estimate of adaptive stepping. Both
  stages share c = γ dt, so one factorization serves the whole step.
* ``etd1``, ``etd2``: exponential schemes for the diagonal (modal, lumped) heat
  models: the linear heat part is integrated exactly over the step, with the wall
  flux held at its end-of-step value (``etd1``) or linear between the step's two
  ends (``etd2``); the body takes the backward-Euler (``etd1``) or BDF2 (``etd2``)
  stage, which is L-stable for the stiff regularized friction. ``etd2`` restarts with
  an ``etd1`` step, as BDF2 restarts with backward Euler. A stage with ``exp > 0``
  asks the backend for :meth:`~fe_frog.engine.coupler.Thermal.stage_exp` over
  h = tfac·dt from the step's start instead of the resolvent stage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fe_frog.cloop.layout import LEVEL_SLACK, REJECT_FAC_MAX

__all__ = ["SCHEMES", "Controller", "Scheme", "StageSpec"]


@dataclass(frozen=True)
class StageSpec:
    """One implicit stage: history combination, coefficient and time."""

    sources: tuple[tuple[str, float], ...]
    cfac: float
    tfac: float
    exp: int = 0  #: 0: resolvent heat stage; 1/2: exponential heat step of that order


class Scheme:
    """Base class of the time schemes."""

    name = "base"
    order = 1
    embedded = False
    uses_history = False
    exponential = False  #: needs a backend with stage_exp (a diagonal heat model)

    def stages(self, dt: float, dt_prev: float | None) -> list[StageSpec]:
        """The stages of a step of size dt (dt_prev: previous step, None if no history)."""
        raise NotImplementedError


class BackwardEuler(Scheme):
    """Backward Euler."""

    name = "be"
    order = 1

    def stages(self, dt, dt_prev):
        return [StageSpec((("n", 1.0),), 1.0, 1.0)]


class BDF2(Scheme):
    """Variable-step BDF2; the first step after a (re)start is backward Euler."""

    name = "bdf2"
    order = 2
    uses_history = True

    def stages(self, dt, dt_prev):
        if dt_prev is None:
            return [StageSpec((("n", 1.0),), 1.0, 1.0)]
        w = dt / dt_prev
        den = 1.0 + 2.0 * w
        return [
            StageSpec(
                (("n", (1.0 + w) ** 2 / den), ("n-1", -(w * w) / den)), (1.0 + w) / den, 1.0
            )
        ]


class SDIRK2(Scheme):
    """Alexander's L-stable SDIRK2 (γ = 1 − 1/√2) with an embedded order-1 solution.

    The embedded weights b̂ = (1/2, 1/2) give the local error estimate
    e = (γ − 1/2) dt (f_2 − f_1) = (d/γ)[(Y_2 − r_2) − (Y_1 − y_n)], d = γ − 1/2.
    """

    name = "sdirk2"
    order = 2
    embedded = True
    gamma = 1.0 - 1.0 / math.sqrt(2.0)
    d = gamma - 0.5

    def stages(self, dt, dt_prev):
        g = self.gamma
        k = (1.0 - g) / g
        return [
            StageSpec((("n", 1.0),), g, g),
            StageSpec((("n", 1.0 - k), ("s0", k)), g, 1.0),
        ]


class ETD1(Scheme):
    """Exponential Euler for the heat (flux at the step's end), backward Euler for the body."""

    name = "etd1"
    order = 1
    exponential = True

    def stages(self, dt, dt_prev):
        return [StageSpec((("n", 1.0),), 1.0, 1.0, exp=1)]


class ETD2(Scheme):
    """Exact heat for a flux linear over the step, BDF2 body; restarts with ``etd1``."""

    name = "etd2"
    order = 2
    uses_history = True
    exponential = True

    def stages(self, dt, dt_prev):
        if dt_prev is None:
            return [StageSpec((("n", 1.0),), 1.0, 1.0, exp=1)]
        (spec,) = BDF2().stages(dt, dt_prev)
        return [StageSpec(spec.sources, spec.cfac, 1.0, exp=2)]


SCHEMES: dict[str, type[Scheme]] = {
    "be": BackwardEuler,
    "bdf2": BDF2,
    "sdirk2": SDIRK2,
    "etd1": ETD1,
    "etd2": ETD2,
}


class Controller:
    """Step-size control on a ladder of levels, so operators are cached per level.

    Levels are dt_max · 2^(−k/per_octave), k = 0, 1, ... A step with error norm
    err (≤ 1 accepted) proposes dt · clip(safety · err^(−1/(p̂+1)), fac_min, fac_max),
    rounded down to a level. p̂ = 1 is the order of the embedded solution.

    Args:
        dt_max: largest step (level 0).
        dt_min: smallest step; below it the run stops with a diagnosis.
        per_octave: levels per factor 2.
    """

    def __init__(
        self,
        dt_max: float,
        dt_min: float,
        *,
        per_octave: int = 4,
        safety: float = 0.9,
        fac_min: float = 0.2,
        fac_max: float = 2.0,
        order_embedded: int = 1,
    ) -> None:
        self.dt_max = dt_max
        self.dt_min = dt_min
        self.per_octave = per_octave
        self.safety = safety
        self.fac_min = fac_min
        self.fac_max = fac_max
        self.exponent = 1.0 / (order_embedded + 1)

    def level(self, dt: float) -> float:
        """The largest ladder level ≤ dt (never above dt_max)."""
        if dt >= self.dt_max:
            return self.dt_max
        k = math.ceil(-self.per_octave * math.log2(dt / self.dt_max) - LEVEL_SLACK)
        return self.dt_max * 2.0 ** (-k / self.per_octave)

    def propose(self, dt: float, err: float) -> float:
        """Next step size after a step of size dt with error norm err."""
        if err <= 0.0 or not math.isfinite(err):
            fac = self.fac_max if err <= 0.0 else self.fac_min
        else:
            fac = min(self.fac_max, max(self.fac_min, self.safety * err**-self.exponent))
        if err > 1.0:
            fac = min(fac, REJECT_FAC_MAX)
        return self.level(dt * fac)
