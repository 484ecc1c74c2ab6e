"""The sweep over Bi (Figs. 4, 5): ε̃ (exact and cubic (45)), the period at the boundary and v_st.

:func:`sweep_Bi` follows each family of stationary states of (33) from one Bi to the next
and locates, by bisection in Bi, where ε̃ changes between finite and inf.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fe_frog.analysis.stability.critical import critical_eps1_of
from fe_frog.analysis.stability.jsonable import _jsonable
from fe_frog.analysis.stability.stationary import StationaryState, stationary_solutions
from fe_frog.analysis.stability.zeros import TWO_PI
from fe_frog.physics.friction import Friction

# ---------------------------------------------------------------------------------------
# Sweep over Bi (Figs. 4, 5)
# ---------------------------------------------------------------------------------------


@dataclass
class BiSweep:
    """ε̃, the period at the boundary and v_st against Bi (Figs. 4, 5a, 5b).

    Each stationary state found at each Bi is one row; ``branch`` numbers the
    continuous families (matched from one Bi to the next by the nearest log v_st among
    states with the same sign of c0). ε̃ is inf where the state is stable for every ε1
    and 0 where it is unstable for every ε1; a missing ω or period is nan.

    Attributes:
        m0, gamma, v_star: the fixed groups and the velocity scale [m/s].
        rows: one dict per (Bi, state) with keys Bi, branch, v_st, v_st_SI, F_prime,
            c0, zone, eps_exact, omega_exact, period_exact, eps_cubic, omega_cubic,
            period_cubic, eps_formula, eps_second, eps_cubic_hurwitz, verdict.
        Bi_kink: the Bi at which a root of (33) sits on each kink of F
            (for Stribeck: v_st = v_min/v*, and ε0 of (44)).
        v_kink: the non-dimensional kink speeds, same order.
        transitions: where, along a branch, ε̃ (``"exact"``) or the cubic's (45)
            (``"cubic"``) changes between finite and inf, located by bisection in Bi to
            1e-6 relative: dicts with keys kind, branch, Bi, below, above.
    """

    m0: float
    gamma: float
    v_star: float
    rows: list[dict]
    Bi_kink: list[float]
    v_kink: list[float]
    transitions: list[dict]

    def branch(self, k: int) -> dict[str, np.ndarray]:
        """The rows of one branch as arrays."""
        rows = [r for r in self.rows if r["branch"] == k]
        return {key: np.array([r[key] for r in rows]) for key in rows[0]} if rows else {}

    @property
    def branches(self) -> list[int]:  # noqa: D102
        return sorted({r["branch"] for r in self.rows})

    def to_dict(self) -> dict:  # noqa: D102
        return _jsonable({"m0": self.m0, "gamma": self.gamma, "v_star": self.v_star,
                          "Bi_kink": self.Bi_kink, "v_kink": self.v_kink,
                          "transitions": self.transitions,
                          "rows": self.rows})


def _sweep_row(st: StationaryState, branch: int) -> dict:
    cr = critical_eps1_of(st)
    cu = cr.cubic
    return {
        "Bi": st.Bi, "branch": branch, "v_st": st.v_st, "v_st_SI": st.v_st_SI,
        "F_prime": st.F_prime, "c0": st.c0, "zone": st.zone,
        "eps_exact": cr.eps_tilde, "omega_exact": cr.omega or math.nan,
        "period_exact": cr.period or math.nan,
        "eps_cubic": cu.eps_tilde, "omega_cubic": cu.omega or math.nan,
        "period_cubic": TWO_PI / cu.omega if cu.omega else math.nan,
        "eps_formula": math.nan if cu.eps_formula is None else cu.eps_formula,
        "eps_second": math.nan if cu.eps_second is None else cu.eps_second,
        "eps_cubic_hurwitz": cu.eps_hurwitz,
        "verdict": cr.verdict,
    }


def _branch_state(friction: Friction, *, m0: float, gamma: float, Bi: float, v_ref: float,
                  sign: float) -> StationaryState | None:
    """The state at Bi nearest to v_ref (log scale) with c0 of the given sign."""
    cands = [s for s in stationary_solutions(friction, m0=m0, Bi=Bi, gamma=gamma)
             if s.zone != "stick" and math.copysign(1.0, s.c0) == sign]
    if not cands:
        return None
    return min(cands, key=lambda s: abs(math.log(s.v_st / v_ref)))


def sweep_Bi(
    friction: Friction,
    *,
    m0: float,
    gamma: float,
    Bi_values: Sequence[float],
    locate_transitions: bool = True,
) -> BiSweep:
    """ε̃ (exact and cubic), the period 2π/ω̃ at the boundary and v_st over Bi."""
    rows: list[dict] = []
    last: dict[int, tuple[float, float]] = {}  # branch -> (log v, sign c0)
    next_branch = 0
    for Bi in Bi_values:
        states = [s for s in stationary_solutions(friction, m0=m0, Bi=float(Bi), gamma=gamma)
                  if s.zone != "stick"]
        # match states to the branches of the previous Bi: same sign of c0, nearest log v
        pairs = sorted(
            (abs(math.log(st.v_st) - lvb), i, b)
            for i, st in enumerate(states)
            for b, (lvb, sgb) in last.items()
            if sgb == math.copysign(1.0, st.c0)
        )
        assign: dict[int, int] = {}
        taken: set[int] = set()
        for dist, i, b in pairs:
            if i in assign or b in taken or dist > math.log(50.0):
                continue
            assign[i] = b
            taken.add(b)
        new_last: dict[int, tuple[float, float]] = {}
        for i, st in enumerate(states):
            if i not in assign:
                assign[i] = next_branch
                next_branch += 1
            new_last[assign[i]] = (math.log(st.v_st), math.copysign(1.0, st.c0))
            rows.append(_sweep_row(st, assign[i]))
        last = new_last
    transitions: list[dict] = []
    if locate_transitions:
        for b in sorted({r["branch"] for r in rows}):
            br = [r for r in rows if r["branch"] == b]
            for kind, key in (("exact", "eps_exact"), ("cubic", "eps_cubic")):
                for r0, r1 in itertools.pairwise(br):
                    f0, f1 = math.isfinite(r0[key]), math.isfinite(r1[key])
                    if f0 == f1 or r0[key] == 0.0 or r1[key] == 0.0:
                        continue
                    lo, hi = r0["Bi"], r1["Bi"]
                    sign = math.copysign(1.0, r0["c0"])
                    v_ref = r0["v_st"]
                    while hi - lo > 1e-6 * hi:
                        mid = 0.5 * (lo + hi)
                        st = _branch_state(friction, m0=m0, gamma=gamma, Bi=mid, v_ref=v_ref,
                                           sign=sign)
                        if st is None:
                            break
                        val = _sweep_row(st, b)[key]
                        if math.isfinite(val) == f0:
                            lo, v_ref = mid, st.v_st
                        else:
                            hi = mid
                    transitions.append({"kind": kind, "branch": b, "Bi": 0.5 * (lo + hi),
                                        "below": "finite" if f0 else "inf",
                                        "above": "finite" if f1 else "inf"})
    kb = _kink_Bi(friction, m0=m0, gamma=gamma)
    return BiSweep(m0, gamma, friction.v_star, rows, [b for b, _ in kb], [w for _, w in kb],
                   transitions)


def _kink_Bi(friction: Friction, *, m0: float, gamma: float) -> list[tuple[float, float]]:
    """(Bi, w_k) with a root of (33) on each kink w_k of F: Bi = γ m0 w_k/(m0/F(w_k) − 1)."""
    out = []
    for wk in friction.kinks():
        F = friction.value_and_slope(wk)[0]
        if 0 < F < m0:
            out.append((gamma * m0 * wk / (m0 / F - 1.0), wk))
    return sorted(out)
