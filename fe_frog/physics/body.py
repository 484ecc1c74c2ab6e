"""The rigid body, eq. (14): z̈ = ε1 (m0 h_F(τ) − F(ż) p(τ)). Plain Python floats.

An implicit stage of any of the time schemes asks for the stage velocity w with

    G(w) = w − ż_r − c ε1 (m0 h_F − F(w) P(w)) = 0,

where ż_r is the scheme's history combination and c = (stage coefficient)·dt. With
the regularization (44) F'(0) = 2F0/ε0, so ∂G/∂w ≈ 1 + c ε1 p 2F0/ε0 ~ 10⁶ c: an
explicit body update would need c ≲ 10⁻⁶, the implicit one has no such limit.

The pressure P depends on w through the frictional heat flux g = γ F(w) w P, which
enters the same heat stage. Heat and pressure are affine in g (see :mod:`fe_frog.fem.heat`),
P = P_hom + g P_unit, so the coupled stage can be solved exactly as a scalar equation:

* ``coupling = "implicit"``: P(w) = P_hom / (1 − γ F(w) w P_unit). The sub-iterations
  over the coupling are Newton steps on G; the coupling residual is zero at the root.
  A root always exists in the admissible set 1 − γ F w P_unit > 0. When at the root
  the feedback factor 1/(1 − γ F w P_unit) exceeds 1/:data:`D_MIN`, the step is longer
  than the frictional heating time and :class:`StepTooLarge` is raised: the adaptive
  stepper shortens the step, a fixed-step run stops with that diagnosis.
* ``coupling = "staggered"``: P is frozen at P_hom + g_lag P_unit with the previous
  flux g_lag (one pass, first order in the coupling).

``branch`` selects the friction branch: 0 = the (regularized) law as given; +1/−1 =
the set-valued law on its forward/backward slip branch, continued smoothly through
w = 0 so that the event locator can find the instant where ż reaches zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fe_frog.cloop.layout import (
    NEWTON_MAX_ITER,
    NEWTON_RTOL,
    NEWTON_SCALE_FLOOR,
    NEWTON_SCALE_FRACTION,
)
from fe_frog.physics.friction import Friction

__all__ = ["D_MIN", "BodyStage", "RigidBody", "StepTooLarge"]

#: Smallest admissible 1 − γ F ż P_unit of a coupled stage: below it the frictional
#: heating feedback more than doubles p within one step, which the step cannot resolve.
D_MIN = 0.5


class StepTooLarge(ArithmeticError):
    """The implicit coupled stage has no admissible solution at this step size."""

    @classmethod
    def not_converged(cls, it: int, w: float) -> StepTooLarge:
        """Newton ran out of iterations (only for absurd stage data)."""
        return cls(f"body stage solve did not converge in {it} iterations (w = {w!r})")

    @classmethod
    def inadmissible(cls, w: float) -> StepTooLarge:
        """The last iterate left the admissible set 1 − γ F ż P_unit > 0."""
        return cls(f"body stage solve ended outside the admissible set (w = {w!r})")

    @classmethod
    def singular(cls, w: float, D: float) -> StepTooLarge:
        """The prescribed velocity's coupled heat stage has 1 − γ F ż P_unit ≤ 0."""
        return cls(
            f"coupled heat stage singular at zdot = {w:.6g} (1 - gamma F zdot P_unit = {D:.3g})"
        )

    @classmethod
    def heating_too_fast(cls, D: float, w: float, c: float) -> StepTooLarge:
        """The frictional feedback 1/D exceeds 1/D_MIN within one stage."""
        return cls(
            f"frictional heating amplifies p by 1/{D:.3g} within one step "
            f"(zdot = {w:.4g}, c = {c:.3g}): the step is longer than the heating time "
            f"1/(gamma F zdot); reduce dt"
        )


@dataclass
class BodyStage:
    """Result of a body stage solve."""

    w: float  #: stage velocity ż
    P: float  #: coupled pressure
    g: float  #: frictional flux γ F(ż) ż p
    F: float  #: friction coefficient F(ż)
    dG: float  #: ∂G/∂w at the root (1 − c·J_eff, used to filter error estimates)
    iterations: int


class RigidBody:
    """Rigid-body dynamics (14) and its implicit stage solver.

    Args:
        eps1: ε1 of eq. (11).
        m0: m0 of eq. (12).
        gamma: γ of eq. (12) (frictional heating).
        friction: the non-dimensional friction law.
    """

    def __init__(self, eps1: float, m0: float, gamma: float, friction: Friction) -> None:
        self.eps1 = float(eps1)
        self.m0 = float(m0)
        self.gamma = float(gamma)
        self.friction = friction
        self.F0 = friction.F0
        self.newton_iterations = 0

    def coefficient(self, w: float, branch: int = 0) -> tuple[float, float]:
        """(F(w), F'(w)) on a branch (0: as given; ±1: set-valued slip branch, continued)."""
        if branch == 0:
            return self.friction.value_and_slope(w)
        f, df = self.friction.magnitude(w)
        return branch * f, branch * df * (1.0 if w >= 0.0 else -1.0)

    def sticks(self, hF: float, P: float) -> bool:
        """Static condition of the set-valued law: |m0 h_F| ≤ F0 p."""
        return abs(self.m0 * hF) <= self.F0 * P

    def flux(self, w: float, P: float, branch: int = 0) -> float:
        """Frictional heat flux g = γ F(ż) ż p into each wall, eq. (17)."""
        return self.gamma * self.coefficient(w, branch)[0] * w * P

    def coupled_pressure(self, w: float, P_hom: float, P_unit: float, branch: int = 0) -> float:
        """P(w) = P_hom / (1 − γ F(w) w P_unit) for a given (e.g. prescribed) velocity."""
        F, _ = self.coefficient(w, branch)
        D = 1.0 - self.gamma * F * w * P_unit
        if D <= 0.0:
            raise StepTooLarge.singular(w, D)
        return P_hom / D

    def solve_stage(
        self,
        zd_r: float,
        c: float,
        hF: float,
        P_hom: float,
        P_unit: float,
        guess: float,
        *,
        branch: int = 0,
        P_fixed: float | None = None,
        tol: float = NEWTON_RTOL,
    ) -> BodyStage:
        """Solve G(w) = 0 for the stage velocity (see the module docstring).

        Args:
            zd_r: history combination of ż for this stage.
            c: stage coefficient times dt.
            hF: h_F at the stage time.
            P_hom: pressure of the stage without frictional flux.
            P_unit: pressure response to a unit flux, P = P_hom + g P_unit.
            guess: starting value (the predictor); the root nearest to it is returned.
            branch: friction branch (see module docstring).
            P_fixed: if given, the staggered coupling with this frozen pressure.
            tol: relative tolerance on w.
        """
        ce = c * self.eps1
        drive = ce * self.m0 * hF
        gam = self.gamma
        coef = self.coefficient

        def residual(w: float):
            F, dF = coef(w, branch)
            if P_fixed is None:
                D = 1.0 - gam * F * w * P_unit
                if D <= 0.0:
                    return None
                P = P_hom / D
                dP = P * gam * P_unit * (dF * w + F) / D
            else:
                D, P, dP = 1.0, P_fixed, 0.0
            G = w - zd_r - drive + ce * F * P
            dG = 1.0 + ce * (dF * P + F * dP)
            return G, dG, P, F, D

        # Safeguarded Newton. Outside the admissible set {D > 0} (an interval around 0,
        # where G -> +inf on the right and -inf on the left) the iterate counts as a
        # bracket end. A root always exists; Newton from the predictor picks the
        # nearest one when the Stribeck branch makes G non-monotone.
        scale = max(abs(zd_r), abs(drive), abs(guess), NEWTON_SCALE_FLOOR)
        lo, hi = -math.inf, math.inf
        w, w_ok, r = guess, 0.0, None
        for it in range(1, NEWTON_MAX_ITER):  # noqa: B007 - reported
            r = residual(w)
            if r is None:
                if w > 0.0:
                    hi = min(hi, w)
                else:
                    lo = max(lo, w)
                w = 0.5 * (w_ok + w)
                continue
            G, dG = r[0], r[1]
            w_ok = w
            if G == 0.0:
                break
            if G < 0.0:
                lo = max(lo, w)
            else:
                hi = min(hi, w)
            w_new = w - G / dG if dG > 0.0 else math.nan
            if abs(w_new - w) <= tol * max(abs(w), NEWTON_SCALE_FRACTION * scale):
                break
            if not lo < w_new < hi:
                if math.isfinite(lo) and math.isfinite(hi):
                    w_new = 0.5 * (lo + hi)
                    if w_new in (lo, hi):  # the bracket cannot shrink further
                        break
                elif math.isfinite(lo):
                    w_new = lo + max(1.0, 2.0 * abs(lo))
                else:
                    w_new = hi - max(1.0, 2.0 * abs(hi))
            w = w_new
        else:  # only for absurd stage data (|w| ~ 1e55 and beyond): a shorter step helps
            raise StepTooLarge.not_converged(it, w)
        if r is None:
            raise StepTooLarge.inadmissible(w)
        self.newton_iterations += it
        G, dG, P, F, D = r
        if D < D_MIN and P_hom != 0.0:  # with no pressure there is nothing to amplify
            raise StepTooLarge.heating_too_fast(D, w, c)
        return BodyStage(w=w, P=P, g=gam * F * w * P, F=F, dG=dG, iterations=it)
