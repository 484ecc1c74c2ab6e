"""The lumped (0-D) model: θ uniform in x. NumPy only.

The exact energy balance of eqs. (13), (15) is d/dτ ∫ θ dx = 2q − Bi (θ(−1) + θ(1)).
With θ uniform (θ = θ̄ = p) it closes to

    θ̄' = q − Bi θ̄,   p = θ̄,   θ(−1) + θ(1) = 2 θ̄,

the lumped-capacitance model, with the right steady state p = q/Bi.

Where it is valid: the error is Bi (θ_wall − θ̄), so it is exact in p for Bi = 0 and
good when Bi ≪ 1 (the Biot criterion: the plate conducts heat across faster than the
walls remove it) *and* the flux changes slowly compared with the diffusion time
L²/a1 (τ = 1). The frog-slider's stick-slip cycles (period ≈ 4.6 at Bi = 5) violate
both: at the paper's Bi = 5 its errors are tens of per cent (``docs/models.md``). It
is kept as the cheapest model and as a qualitative check.

Walls that differ (scene key ``wall_right``): θ stays uniform, so each face exchanges
with θ̄ (θ(−1) = θ(+1) = θ̄) and the energy balance sees only the sum of the two faces'
fluxes, 2θ̄' = q_L + q_R − 2 Bi θ̄: the response to a unit flux at one face is half the
two faces' one. What the model then leaves out is the odd part of θ, θ(+1) − θ(−1),
which is large when the walls differ much (a conducting layer against a sink): each
wall then sees the wrong plate temperature. It is a cheap bound, not an answer.
"""

from __future__ import annotations

import numpy as np

from fe_frog.config.scene import Scene
from fe_frog.models.base import DiagonalThermal, theta0_samples

__all__ = ["LumpedThermal"]


class LumpedThermal(DiagonalThermal):
    """One uniform "mode" with λ = Bi (see the module docstring).

    Args:
        comm: communicator (redundant computation on every rank).
        scene: the scene (Bi, θ0).
    """

    model_name = "lumped"

    def __init__(self, comm, scene: Scene) -> None:
        super().__init__(comm, scene)
        self.lam = np.array([self.Bi])
        self.beta = np.array([1.0])
        self.s = np.array([1.0])
        self.w = np.array([2.0])
        self.R_p = self.R_w = 0.0
        self.faces = scene.values.get("wall_right") is not None
        self._setup(np.array([0.0]))

    def project(self, theta0) -> np.ndarray:  # noqa: D102
        if not isinstance(theta0, str):
            return np.array([float(theta0)])
        _x, wts, vals = theta0_samples(theta0)
        return np.array([0.5 * float(wts @ vals)])

    def evaluate_matrix(self, x: np.ndarray) -> np.ndarray:  # noqa: D102
        return np.ones((np.asarray(x).size, 1))

    def describe(self) -> dict:  # noqa: D102
        fields = "fields" in self.scene["outputs"] and self.scene["fields"]
        skipped = ["spatial variation of theta (uniform)", "elasticity: p = mean theta (eq. 9)"]
        if fields:
            skipped.append("fields: not written by reduced models (use model = 'fe')")
        validity = "Bi << 1 and slow dynamics (errors ~ Bi (theta_wall - mean theta))"
        computed = ["heat: lumped energy balance theta' = q - Bi theta"]
        if self.faces:
            skipped.append("walls that differ (wall_right): theta(+1) - theta(-1) (the odd "
                           "part of theta); each wall exchanges with the mean theta")  # fmt: skip
            computed.append("wall_right: theta' = (q_L + q_R)/2 - Bi theta, one face's unit "
                            "response half the two faces' one")  # fmt: skip
            validity += ("; with wall_right also walls that differ little (the odd part of "
                         "theta, which each wall should see, is left out)")  # fmt: skip
        return {
            "name": self.model_name,
            "pressure": "eq9",
            "modes": 1,
            "computed": computed,
            "skipped": skipped,
            "validity": validity,
        }
