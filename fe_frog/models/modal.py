"""The modal model: θ expanded in the Robin eigenfunctions cos(μ_m x), eq. (28). NumPy only.

The heat problem (13), (15) is symmetric in x (both walls receive the same flux q),
so only the even eigenfunctions φ_m = cos(μ_m x) of −φ'' = μ² φ, φ' ± Bi φ = 0 at
x = ±1 are excited; μ_m are the roots of tan μ = Bi/μ (eq. 28), μ_m ∈ ((m−1)π,
(m−1)π + π/2). Galerkin projection onto φ_m (norm N_m = 1 + sin 2μ_m/(2μ_m)) gives,
exactly for the PDE,

    a_m' = −μ_m² a_m + β_m q,    β_m = 2 cos μ_m / N_m,
    p = ½ ∫ θ dx = Σ a_m sin μ_m / μ_m,    θ(−1) + θ(1) = 2 Σ a_m cos μ_m,

whose step response is the paper's Green's function (27). Keeping M modes truncates
a series whose wall-temperature terms decay like 1/μ_m² (the flux is a Dirac at the
walls), so the plain truncation converges like 1/M in θ(±1) and like 1/M³ in p. The
*static correction* adds the modes left out in their quasi-static state, a_m = β_m
q/λ_m, m > M: R_p = 1/Bi − Σ_{m≤M} β_m sin μ_m/(μ_m λ_m) (all modes sum to the steady
1/Bi), and likewise R_w = 2/Bi − Σ_{m≤M} 2 β_m cos μ_m/λ_m. The remaining error is
the truncated modes' lag, O(q'/μ_M⁴) in θ(±1) and O(q'/μ_M⁶) in p
(``docs/models.md`` has the measured rates).

Where it is valid: everywhere the 1-D FE model is (any Bi ≥ 0, ε1, both friction
modes and drives); it is a discretization of the same PDE, converging in M. The odd
part of a non-symmetric θ0 is dropped: it decays on its own and changes neither p nor
θ(−1) + θ(1), the only quantities that enter the coupling and the series output.

**Walls that differ** (scene key ``wall_right``): the two faces then take different
fluxes q_L, q_R, and the odd part of θ matters (θ(+1) ≠ θ(−1)). The operator keeps the
scene's Bi at both faces (the engine puts the differences in the walls' extra fluxes,
:mod:`fe_frog.engine.faces`), so the odd eigenfunctions are sin(ν_k x), ν cot ν = −Bi,
ν_k ∈ ((k−½)π, kπ) (:func:`odd_roots`). The model then takes ``modes`` = M even **and**
M odd modes (2M amplitudes), the state [q, d, a_1..a_M, b_1..b_M] with the mean flux
q = (q_L + q_R)/2 and the odd flux d = (q_R − q_L)/2:

    b_k' = −ν_k² b_k + β°_k d,   β°_k = 2 sin ν_k / N°_k,   N°_k = 1 − sin 2ν_k/(2ν_k),
    θ(±1) = ½ (Σ w_m a_m + R_w q) ± (Σ b_k sin ν_k + R_d d),

the odd modes adding nothing to p (eq. 9: ∫ sin = 0) nor to the wall sum. Their static
correction R_d = 1/(1 + Bi) − Σ_{k≤M} β°_k sin ν_k/ν_k² (the steady odd solution is
θ = d x/(1 + Bi)). Without ``wall_right`` none of this is built (the model is unchanged).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from fe_frog.config.scene import Scene
from fe_frog.models.base import DiagonalThermal, theta0_samples

__all__ = ["ModalThermal", "odd_roots", "robin_roots"]


def robin_roots(Bi: float, M: int) -> np.ndarray:
    """The first M roots μ_m ≥ 0 of tan μ = Bi/μ (eq. 28), i.e. μ sin μ = Bi cos μ.

    Solved as μ = (m−1)π + arctan(Bi/μ) by vectorized bisection and Newton polishing.
    For Bi = 0 the roots are (m−1)π (μ_1 = 0: the uniform mode). Remembered per (Bi, M)
    (the error estimate's companions build the same modes several times); a copy.
    """
    return _robin_roots(float(Bi), int(M)).copy()


@functools.lru_cache(maxsize=64)
def _robin_roots(Bi: float, M: int) -> np.ndarray:
    k = np.arange(M, dtype=float) * math.pi
    if Bi == 0.0:
        return k
    lo, hi = k.copy(), k + 0.5 * math.pi
    return _bisect_polish(lambda mu: mu - k - np.arctan2(Bi, mu), lo, hi, Bi)


def _bisect_polish(h, lo: np.ndarray, hi: np.ndarray, Bi: float) -> np.ndarray:
    """The roots of h (increasing, h' = 1 + Bi/(x² + Bi²)) in [lo, hi]: 60 bisections, 3 Newton."""
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        neg = h(mid) < 0.0
        lo = np.where(neg, mid, lo)
        hi = np.where(neg, hi, mid)
    x = 0.5 * (lo + hi)
    for _ in range(3):
        x = x - h(x) / (1.0 + Bi / (x * x + Bi * Bi))
    return x


def odd_roots(Bi: float, M: int) -> np.ndarray:
    """The first M roots ν_k > 0 of ν cot ν = −Bi (odd modes sin(ν x)), ν ∈ ((k−½)π, kπ).

    Solved as ν = kπ − arctan(ν/Bi) by vectorized bisection and Newton polishing (for
    Bi = 0: ν_k = (k−½)π; for Bi → ∞: kπ).
    """
    Bi = float(Bi)
    k = np.arange(1, int(M) + 1, dtype=float) * math.pi
    lo, hi = k - 0.5 * math.pi, k.copy()
    if Bi == 0.0:
        return lo

    return _bisect_polish(lambda nu: nu - k + np.arctan2(nu, Bi), lo, hi, Bi)


class ModalThermal(DiagonalThermal):
    """M Robin eigenmodes with the static correction (see the module docstring).

    Args:
        comm: communicator (redundant computation on every rank).
        scene: the scene (``modes``, Bi, θ0).
        static_correction: add the quasi-static response of the modes left out.
        modes: override ``scene["modes"]``.
    """

    model_name = "modal"

    def __init__(
        self, comm, scene: Scene, *, static_correction: bool = True, modes: int | None = None
    ) -> None:
        super().__init__(comm, scene)
        M = int(scene["modes"] if modes is None else modes)
        Bi = self.Bi
        mu = robin_roots(Bi, M)
        self.mu = mu
        pos = mu > 0.0
        safe = np.where(pos, mu, 1.0)
        sinc = np.where(pos, np.sin(mu) / safe, 1.0)  # ½ ∫ cos(μx) dx
        self.norm = np.where(pos, 1.0 + np.sin(mu) * np.cos(mu) / safe, 2.0)  # ∫ cos²(μx) dx
        self.lam = mu * mu
        self.beta = 2.0 * np.cos(mu) / self.norm
        self.s = sinc
        self.w = 2.0 * np.cos(mu)
        self.static_correction = bool(static_correction)
        self.R_p, self.R_w = self._tail() if static_correction else (0.0, 0.0)
        self.M_even = M
        self.nu = None
        if scene.values.get("wall_right") is not None:  # walls that differ: + M odd modes
            self._add_odd(M)
            self._setup(np.linspace(-1.0, 1.0, min(4 * M + 1, 129)))
            return
        self._setup(np.linspace(0.0, 1.0, min(2 * M + 1, 65)))

    def _add_odd(self, M: int) -> None:
        """Append M odd modes sin(ν_k x) (see the module docstring); two flux slots."""
        nu = odd_roots(self.Bi, M)
        self.nu = nu
        sn = np.sin(nu)
        norm_o = 1.0 - sn * np.cos(nu) / nu  # ∫ sin²(νx) dx
        beta_o = 2.0 * sn / norm_o
        lam_o = nu * nu
        R_d = 1.0 / (1.0 + self.Bi) - float(np.sum(beta_o * sn / lam_o))
        self.R_d = max(R_d, 0.0) if self.static_correction else 0.0
        zero, zero_o = np.zeros(M), np.zeros(nu.size)
        self.wr = np.concatenate([np.cos(self.mu), sn])  # θ(+1) of each mode
        self.beta_d = np.concatenate([zero, beta_o])
        self.lam = np.concatenate([self.lam, lam_o])
        self.beta = np.concatenate([self.beta, zero_o])
        self.s = np.concatenate([self.s, zero_o])
        self.w = np.concatenate([self.w, zero_o])
        self.norm = np.concatenate([self.norm, norm_o])
        self.K = 2
        self.faces = True

    def _tail(self) -> tuple[float, float]:
        """Quasi-static pressure and wall-sum response of the modes m > M to a unit q."""
        lam, beta = self.lam, self.beta
        if self.Bi > 0.0:
            R_p = 1.0 / self.Bi - float(np.sum(beta * self.s / lam))
            R_w = 2.0 / self.Bi - float(np.sum(beta * self.w / lam))
            return max(R_p, 0.0), max(R_w, 0.0)
        # Bi = 0: μ_m = (m−1)π, sin μ_m = 0 for m > 1 (no pressure tail); the wall tail
        # Σ_{k ≥ M} 2·2/(kπ)² = (4/π²) ψ1(M)
        from scipy.special import polygamma

        return 0.0, float(4.0 / math.pi**2 * polygamma(1, lam.size))

    def project(self, theta0) -> np.ndarray:  # noqa: D102
        if not isinstance(theta0, str):
            # a constant: ∫ cos(μ x) dx = 2 sin μ / μ (and ∫ sin(ν x) dx = 0)
            return float(theta0) * 2.0 * self.s / self.norm
        x, wts, vals = theta0_samples(theta0, n=max(400, 16 * self.lam.size))
        if self.nu is None:
            return (np.cos(np.outer(self.mu, x)) @ (wts * vals)) / self.norm
        return (self.evaluate_matrix(x).T @ (wts * vals)) / self.norm

    def evaluate_matrix(self, x: np.ndarray) -> np.ndarray:  # noqa: D102
        x = np.asarray(x, float)
        if self.nu is None:
            return np.cos(np.outer(x, self.mu))
        return np.hstack([np.cos(np.outer(x, self.mu)), np.sin(np.outer(x, self.nu))])

    def describe(self) -> dict:  # noqa: D102
        fields = "fields" in self.scene["outputs"] and self.scene["fields"]
        skipped = ["elasticity: p from eq. (9), p = Σ a_m sin μ_m/μ_m"]
        if fields:
            skipped.append("fields: not written by reduced models (use model = 'fe')")
        d = {
            "name": self.model_name,
            "pressure": "eq9",
            "modes": self.M_even,
            "mu_1": float(self.mu[0]),
            "mu_M": float(self.mu[-1]),
            "static_correction": self.static_correction,
            "R_p": self.R_p,
            "R_w": self.R_w,
            "computed": [
                f"heat: {self.M_even} Robin eigenmodes cos(mu_m x), tan mu = Bi/mu (eq. 28)"
                + (" + static correction of the rest" if self.static_correction else ""),
                "pressure from eq. (9) on the modes",
            ],
            "skipped": skipped,
            "validity": "same PDE as the FE model (any Bi, eps1); converges in modes",
        }
        if self.nu is not None:
            d.update(odd_modes=int(self.nu.size), nu_1=float(self.nu[0]),
                     nu_M=float(self.nu[-1]), R_d=self.R_d)  # fmt: skip
            d["computed"].insert(1, f"walls that differ (wall_right): + {self.nu.size} odd "
                                 "eigenmodes sin(nu_k x), nu cot nu = -Bi, for theta(+1) - "
                                 "theta(-1) (they carry no pressure)")  # fmt: skip
        return d
