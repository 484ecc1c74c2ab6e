"""Stationary sliding states, eqs. (32)-(33): every root v_st of (33) over the whole speed range.

:func:`stationary_solutions` scans the residual of (33) piece by piece between the kinks
of the friction law (the law's own and ±ε0 of the regularization (44)), so that close
pairs and tangencies are found too; each root becomes a :class:`StationaryState` with the
groups ν, β1, β2 and c0 of eq. (39) that the characteristic equation (41) needs.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from fe_frog.analysis.stability.jsonable import _jsonable
from fe_frog.analysis.stability.zeros import _scan_roots_1d
from fe_frog.core.parameters import check_range
from fe_frog.physics.friction import Friction

# ---------------------------------------------------------------------------------------
# Stationary solutions, eqs. (32)-(33)
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StationaryState:
    """A stationary sliding state, eqs. (32)-(33).

    Attributes:
        v_st: non-dimensional speed ż = v_st (v_st_SI = v_st v* in m/s).
        v_st_SI: dimensional speed [m/s].
        p_st: pressure p_st = 1/(1 − ν).
        theta_st: temperature θ_st = p_st.
        nu: ν = γ F(v_st) v_st / Bi (paper notes §2).
        F: F(v_st).
        F_prime: F′(v_st) (right derivative at a kink).
        beta1: β1 = F(v_st)/v_st, eq. (39).
        beta2: β2 = F′(v_st), eq. (39).
        c0: Bi(β2 + ν β1) = Δ(0)/(ε1 p_st); c0 < 0 means a real positive root for every
            ε1 (the curves of (33) cross the "wrong" way), c0 = 0 at a fold.
        zone: ``"regularization"`` (|ż| < ε0), ``"falling"``, ``"rising"`` or ``"flat"``
            (sign of F′), ``"kink"`` (at a kink of the law), ``"stick"`` (set-valued
            rest: ż = 0, p = 1; F is then the friction that holds the body, m0).
        multiplicity: 2 for a tangency (double root of (33)), else 1.
        m0, Bi, gamma: the groups the state was computed for.
        v_star: the velocity scale [m/s].
        in_contact: whether the state presses on the walls (p_st > 0), i.e. exists as a
            state of unilateral contact. With the walls at h_T = 1 every root of (33) with
            m0 > 0 does (m0 = F p_st needs p_st > 0); a plate off the walls has no
            friction and accelerates under the drive, so it has no stationary state.
    """

    v_st: float
    v_st_SI: float
    p_st: float
    theta_st: float
    nu: float
    F: float
    F_prime: float
    beta1: float
    beta2: float
    c0: float
    zone: str
    multiplicity: int
    m0: float
    Bi: float
    gamma: float
    v_star: float
    in_contact: bool = True

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return {k: _jsonable(getattr(self, k)) for k in self.__dataclass_fields__}


def _friction_floor(friction: Friction) -> float:
    """A lower bound of f(v) over v ≥ 0 (used for an upper bound of v_st)."""
    v = np.concatenate([np.geomspace(1e-9, 1e4, 600), np.array(friction.law.kinks())])
    vals = [friction.law.value(float(x)) for x in v]
    for attr in ("fmin", "f"):
        if hasattr(friction.law, attr):
            vals.append(float(np.min(getattr(friction.law, attr))))
    return 0.5 * min(vals)


def stationary_solutions(
    friction: Friction,
    *,
    m0: float,
    Bi: float,
    gamma: float,
    n_per_piece: int = 500,
) -> list[StationaryState]:
    """All stationary states: every root v_st ≥ 0 of eq. (33), F(v) = m0/(1 + γ m0 v/Bi).

    The residual r(v) = F(v)(1 + γ m0 v/Bi) − m0 is scanned on [0, V] with
    V = Bi/(γ f_lo), where f_lo bounds the friction from below (every root has
    ν = γ F v/Bi < 1, so v F(v) < Bi/γ). The range is split at the kinks of F
    (the law's and ±ε0 of (44)), each piece is sampled on a combined linear and
    log-spaced grid, sign changes are refined by Brent's method and local minima of
    |r| are examined for close pairs and tangencies (see :func:`_scan_roots_1d`).
    In set-valued mode the state at rest (ż = 0, p = 1) is included when m0 ≤ F0.

    Returns:
        The states sorted by v_st.
    """
    m0 = check_range("m0", m0, 0.0, None, lo_open=True)
    Bi = check_range("Bi", Bi, 0.0, None, lo_open=True)
    gamma = check_range("gamma", gamma, 0.0, None, lo_open=True)
    k = gamma * m0 / Bi

    def r(w: float) -> float:
        return friction.value_and_slope(w)[0] * (1.0 + k * w) - m0

    def dr(w: float) -> float:
        F, dF = friction.value_and_slope(w)
        return dF * (1.0 + k * w) + k * F

    f_lo = _friction_floor(friction)
    vmax = Bi / (gamma * f_lo) if f_lo > 0 else 1e9
    kinks = [x for x in friction.kinks() if 0.0 < x < vmax]
    vmax = max(vmax, 2.0 * max(kinks, default=0.0))
    edges = [0.0, *sorted(set(kinks)), vmax]
    found: list[tuple[float, int]] = []
    for lo, hi in itertools.pairwise(edges):
        start = lo if (lo > 0.0 or friction.regularized) else 1e-12 * hi
        x = np.unique(np.concatenate([
            np.linspace(start, hi, n_per_piece // 3),
            np.geomspace(max(start, 1e-12 * hi, 1e-300), hi, n_per_piece),
            np.array([start, hi]),
        ]))
        y = np.array([r(float(t)) for t in x])
        found += _scan_roots_1d(r, x, y, atol=64 * np.finfo(float).eps * m0, dfun=dr)
    found.sort()
    roots: list[tuple[float, int]] = []
    for w, m in found:
        if roots and abs(w - roots[-1][0]) <= 1e-12 * w:
            roots[-1] = (roots[-1][0], max(m, roots[-1][1]))
            continue
        roots.append((w, m))
    states = [_make_state(friction, w, m, m0=m0, Bi=Bi, gamma=gamma) for w, m in roots if w > 0]
    if not friction.regularized and m0 <= friction.F0:
        states.insert(0, StationaryState(0.0, 0.0, 1.0, 1.0, 0.0, m0, 0.0, math.inf, 0.0,
                                         math.inf, "stick", 1, m0, Bi, gamma, friction.v_star))
    return states


def _make_state(friction: Friction, w: float, mult: int, *, m0: float, Bi: float,
                gamma: float) -> StationaryState:
    F, dF = friction.value_and_slope(w)
    nu = gamma * F * w / Bi
    p = 1.0 / (1.0 - nu)
    beta1 = F / w
    kinks = friction.kinks()
    if any(abs(w - kk) <= 1e-9 * kk for kk in kinks):
        zone = "kink"
    elif friction.regularized and w < friction.eps0:
        zone = "regularization"
    else:
        zone = "falling" if dF < 0 else ("rising" if dF > 0 else "flat")
    return StationaryState(
        v_st=w, v_st_SI=w * friction.v_star, p_st=p, theta_st=p, nu=nu, F=F, F_prime=dF,
        beta1=beta1, beta2=dF, c0=Bi * (dF + nu * beta1), zone=zone, multiplicity=mult,
        m0=m0, Bi=Bi, gamma=gamma, v_star=friction.v_star, in_contact=p > 0.0,
    )
