"""Physical parameters, the similarity scales (10) and the non-dimensional groups (11)-(12).

A scene may give each coupling group either through its SI inputs or directly:

==========  ===============================  =====================================
group       SI input (eq.)                   direct key
==========  ===============================  =====================================
eps1        m, mass per contact area (11)    ``eps1 = 2 P* t*² / (m L)``
gamma       lambda1 (12)                     ``gamma = E1 α1 a1 / ((1 − 2ν1) λ1)``
Bi          alpha_T (12)                     ``Bi = L α_T / λ1``
m0          F_star, force per area (12)      ``m0 = F* / (2 P*)``
==========  ===============================  =====================================

The scales t*, v*, P* (10) depend only on the material, L and T0, so every output
can be given in SI beside its non-dimensional value. When a group is given directly,
its SI counterpart is back-computed so that the resolved parameter set is always
consistent (``gamma`` given directly implies λ1; ``Bi`` then implies α_T through
that λ1). Giving both forms of the same group is an error.

This module imports no DOLFINx.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

__all__ = ["STEEL", "ParameterError", "Parameters", "check_finite", "check_range"]

#: The paper's steel (section 5) and geometry/loading defaults.
STEEL = {
    "E1": 1.9e11,  # Pa
    "nu1": 0.3,  # -
    "alpha1": 14e-6,  # 1/K
    "lambda1": 21.0,  # W/(m K)
    "a1": 5.9e-6,  # m^2/s
}


class ParameterError(ValueError):
    """An input is outside its allowed range. The message names the parameter."""


def check_finite(name: str, value: float) -> float:
    """Return ``float(value)`` or raise naming ``name`` when it is not a finite number."""
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return v


def check_range(
    name: str,
    value: float,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """Check ``value`` against an interval and return it as float.

    The error message states the allowed interval with its open/closed ends, e.g.
    ``nu1 = 0.6 is outside its allowed range (-1, 0.5)``.
    """
    v = check_finite(name, value)
    bad = (
        (lo is not None and (v <= lo if lo_open else v < lo))
        or (hi is not None and (v >= hi if hi_open else v > hi))
    )
    if bad:
        left = "(" if lo_open or lo is None else "["
        right = ")" if hi_open or hi is None else "]"
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise ParameterError(
            f"{name} = {value!r} is outside its allowed range {left}{lo_s}, {hi_s}{right}"
        )
    return v


@dataclass(frozen=True)
class Parameters:
    """Resolved dimensional inputs (SI) of the frog-slider; the groups are properties.

    Attributes:
        E1: Young's modulus [Pa].
        nu1: Poisson's ratio [-], in (-1, 0.5).
        alpha1: thermal expansion coefficient [1/K].
        lambda1: thermal conductivity [W/(m K)].
        a1: thermal diffusivity [m²/s].
        L: half-thickness of the plate [m].
        T0: wall temperature amplitude, the temperature scale [K].
        m: mass per contact area [kg/m²].
        F_star: driving force per contact area [Pa].
        alpha_T: wall heat transfer coefficient [W/(m² K)].
    """

    E1: float
    nu1: float
    alpha1: float
    lambda1: float
    a1: float
    L: float
    T0: float
    m: float
    F_star: float
    alpha_T: float

    def __post_init__(self) -> None:
        check_range("E1", self.E1, 0.0, None, lo_open=True)
        check_range("nu1", self.nu1, -1.0, 0.5, lo_open=True, hi_open=True)
        check_range("alpha1", self.alpha1, 0.0, None, lo_open=True)
        check_range("lambda1", self.lambda1, 0.0, None, lo_open=True)
        check_range("a1", self.a1, 0.0, None, lo_open=True)
        check_range("L", self.L, 0.0, None, lo_open=True)
        check_range("T0", self.T0, 0.0, None, lo_open=True)
        check_range("m", self.m, 0.0, None, lo_open=True)
        check_range("F_star", self.F_star, 0.0, None)
        check_range("alpha_T", self.alpha_T, 0.0, None)

    # --- scales, eq. (10) -------------------------------------------------
    @property
    def t_star(self) -> float:
        """Time scale t* = L²/a1 [s]."""
        return self.L**2 / self.a1

    @property
    def v_star(self) -> float:
        """Velocity scale v* = a1/L [m/s]."""
        return self.a1 / self.L

    @property
    def P_star(self) -> float:
        """Pressure scale P* = T0 E1 α1 / (1 − 2ν1) [Pa]."""
        return self.T0 * self.E1 * self.alpha1 / (1.0 - 2.0 * self.nu1)

    # --- groups, eqs. (11)-(12) -------------------------------------------
    @property
    def eps1(self) -> float:
        """ε1 = 2 P* t*² / (m L)."""
        return 2.0 * self.P_star * self.t_star**2 / (self.m * self.L)

    @property
    def gamma(self) -> float:
        """γ = E1 α1 a1 / ((1 − 2ν1) λ1)."""
        return self.E1 * self.alpha1 * self.a1 / ((1.0 - 2.0 * self.nu1) * self.lambda1)

    @property
    def Bi(self) -> float:
        """Biot number Bi = L α_T / λ1."""
        return self.L * self.alpha_T / self.lambda1

    @property
    def m0(self) -> float:
        """m0 = F* / (2 P*)."""
        return self.F_star / (2.0 * self.P_star)

    def groups(self) -> dict[str, float]:
        """The non-dimensional groups of eqs. (11)-(12)."""
        return {"eps1": self.eps1, "gamma": self.gamma, "Bi": self.Bi, "m0": self.m0}

    def scales(self) -> dict[str, float]:
        """The similarity scales of eq. (10) with the temperature and length scales."""
        return {
            "t_star": self.t_star,
            "v_star": self.v_star,
            "P_star": self.P_star,
            "L": self.L,
            "T0": self.T0,
        }

    def as_dict(self) -> dict[str, float]:
        """All SI inputs as a plain dict."""
        return asdict(self)

    @classmethod
    def resolve(
        cls,
        *,
        E1: float = STEEL["E1"],
        nu1: float = STEEL["nu1"],
        alpha1: float = STEEL["alpha1"],
        lambda1: float | None = None,
        a1: float = STEEL["a1"],
        L: float = 0.01,
        T0: float = 5.0,
        m: float | None = None,
        F_star: float | None = None,
        alpha_T: float | None = None,
        eps1: float | None = None,
        gamma: float | None = None,
        Bi: float | None = None,
        m0: float | None = None,
    ) -> Parameters:
        """Resolve SI inputs and directly given groups into one consistent set.

        For each pair (m, eps1), (lambda1, gamma), (alpha_T, Bi), (F_star, m0) at most
        one may be given; when neither is, the paper's fourth case is used
        (eps1 = 800, steel λ1, Bi = 5, m0 = 0.14).

        Raises:
            ParameterError: a value is out of range, or both forms of a group are given.
        """
        for si, grp, a, b in (
            ("m", "eps1", m, eps1),
            ("lambda1", "gamma", lambda1, gamma),
            ("alpha_T", "Bi", alpha_T, Bi),
            ("F_star", "m0", F_star, m0),
        ):
            if a is not None and b is not None:
                raise ParameterError(
                    f"give either {si} (SI) or {grp} (non-dimensional), not both"
                )
        E1 = check_range("E1", E1, 0.0, None, lo_open=True)
        nu1 = check_range("nu1", nu1, -1.0, 0.5, lo_open=True, hi_open=True)
        alpha1 = check_range("alpha1", alpha1, 0.0, None, lo_open=True)
        a1 = check_range("a1", a1, 0.0, None, lo_open=True)
        L = check_range("L", L, 0.0, None, lo_open=True)
        T0 = check_range("T0", T0, 0.0, None, lo_open=True)
        P_star = T0 * E1 * alpha1 / (1.0 - 2.0 * nu1)
        t_star = L**2 / a1
        if gamma is not None:
            gamma = check_range("gamma", gamma, 0.0, None, lo_open=True)
            lambda1 = E1 * alpha1 * a1 / ((1.0 - 2.0 * nu1) * gamma)
        elif lambda1 is None:
            lambda1 = STEEL["lambda1"]
        lambda1 = check_range("lambda1", lambda1, 0.0, None, lo_open=True)
        if m is None:
            eps1 = 800.0 if eps1 is None else check_range("eps1", eps1, 0.0, None, lo_open=True)
            m = 2.0 * P_star * t_star**2 / (eps1 * L)
        if alpha_T is None:
            Bi = 5.0 if Bi is None else check_range("Bi", Bi, 0.0, None)
            alpha_T = Bi * lambda1 / L
        if F_star is None:
            m0 = 0.14 if m0 is None else check_range("m0", m0, 0.0, None)
            F_star = 2.0 * P_star * m0
        return cls(
            E1=E1,
            nu1=nu1,
            alpha1=alpha1,
            lambda1=lambda1,
            a1=a1,
            L=L,
            T0=T0,
            m=check_finite("m", m),
            F_star=check_finite("F_star", F_star),
            alpha_T=check_finite("alpha_T", alpha_T),
        )
