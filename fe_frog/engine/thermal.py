"""The interface of a heat/pressure backend: steps 1-3 of every implicit stage.

A model (:mod:`fe_frog.models`) implements :class:`Thermal`: the heat equation with its
Robin walls (eq. (15)), the elasticity and the wall reaction p(θ) (or eq. (9)), each affine
in the frictional flux g, so that the coupler (:mod:`fe_frog.engine.coupler`) can close
step 4, the body, on one scalar. The coupler sees only these methods and imports no
DOLFINx.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Thermal"]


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

    #: True for a backend that resolves the two faces apart (``unit_right``, ``wall_right``):
    #: walls that differ between the faces (scene key ``wall_right``; the 1-D FE model, and
    #: the modal (odd modes) and lumped models built for them)
    faces = False

    def unit_right(self, c: float, *, keep: bool) -> tuple[Any, float, float]:
        """(Θ_R, p(Θ_R), Θ_R(+1)): the stage response to a unit flux at x = +1 alone."""
        raise NotImplementedError(f"model {self.model_name!r} does not resolve the two faces")

    def wall_right(self, theta: Any) -> float:
        """θ(+1) (θ(−1) = wall_sum − this)."""
        raise NotImplementedError(f"model {self.model_name!r} does not resolve the two faces")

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
