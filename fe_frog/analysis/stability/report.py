"""One state at one ε1, and the report of ``fe-frog stability``.

* :func:`analyse_state` -- the roots of (41) for one state and one ε1, the verdict and
  the expected period 2π/Im s1, with the roots of the truncated series (42) and ε̃ beside;
* :func:`stability_report` (:func:`stability_report_for` a parameter set,
  :func:`report_for_scene` a scene) -- every stationary state of (33), analysed;
* :func:`format_table`, :func:`write_stability` -- the printed table and
  ``stability.json``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fe_frog.analysis.stability.characteristic import RootSet, roots_of_characteristic
from fe_frog.analysis.stability.critical import (
    CriticalEps1,
    characteristic_function,
    critical_eps1_of,
)
from fe_frog.analysis.stability.jsonable import _cplx, _jsonable
from fe_frog.analysis.stability.stationary import StationaryState, stationary_solutions
from fe_frog.analysis.stability.zeros import TWO_PI
from fe_frog.core.parameters import ParameterError, Parameters, check_range
from fe_frog.physics.friction import Friction

# ---------------------------------------------------------------------------------------
# One stationary state at one ε1: roots of (41), verdict, period
# ---------------------------------------------------------------------------------------


@dataclass
class StateStability:
    """One stationary state at one ε1: roots of (41), verdict, period, critical ε̃.

    Attributes:
        state: the stationary state.
        eps1: ε1.
        verdict: ``"stable"`` (every root has Re s < 0), ``"unstable"``, or
            ``"neutral"`` (the leading root is on the imaginary axis to 1e-9), or
            ``"stick"`` for the state at rest of set-valued friction.
        s1: the leading root (largest Re; + Im of a pair).
        period: 2π/|Im s1| when s1 is complex, else None.
        roots: the guaranteed root set of (41) (None for a stick state).
        leading: the first n_leading roots.
        poly_roots: {order: roots of the truncated series (42)}.
        critical: exact and cubic ε̃.
    """

    state: StationaryState
    eps1: float
    verdict: str
    s1: complex | None
    period: float | None
    roots: RootSet | None
    leading: np.ndarray
    poly_roots: dict[int, np.ndarray]
    critical: CriticalEps1 | None

    @property
    def stable(self) -> bool:
        """Whether every root of (41) has Re s < 0 (or the body sticks at rest)."""
        return self.verdict in ("stable", "stick")

    def to_dict(self) -> dict:  # noqa: D102
        return {
            "state": self.state.to_dict(),
            "eps1": self.eps1,
            "verdict": self.verdict,
            "s1": _jsonable(self.s1),
            "period": _jsonable(self.period),
            "leading_roots": _cplx(self.leading),
            "roots": self.roots.to_dict() if self.roots is not None else None,
            "truncated_series_roots": {str(k): _cplx(v) for k, v in self.poly_roots.items()},
            "critical": self.critical.to_dict() if self.critical is not None else None,
        }


def analyse_state(
    state: StationaryState,
    eps1: float,
    *,
    Bi: float | None = None,
    n_leading: int = 4,
    poly_orders: Sequence[int] = (3, 10),
    re_min: float = -30.0,
    im_min: float = 20.0,
) -> StateStability:
    """Roots of (41), verdict and period for one state at ε1, with (42) and ε̃ beside.

    ``Bi`` is optional: the state carries its Bi; if given it must be the same.
    """
    eps1 = check_range("eps1", eps1, 0.0, None, lo_open=True)
    if Bi is not None and not math.isclose(Bi, state.Bi, rel_tol=1e-12):
        raise ParameterError(f"Bi = {Bi!r} differs from the state's Bi = {state.Bi!r}")
    if state.zone == "stick":
        return StateStability(state, eps1, "stick", None, None, None,
                              np.zeros(0, complex), {}, None)
    char = characteristic_function(state, eps1)
    rs = roots_of_characteristic(char, re_min=re_min, im_min=im_min)
    s1 = complex(rs.roots[0]) if rs.roots.size else None
    if s1 is None:
        verdict = "stable"
    else:
        tol = 1e-9 * max(1.0, abs(s1))
        verdict = "unstable" if s1.real > tol else ("stable" if s1.real < -tol else "neutral")
    period = TWO_PI / abs(s1.imag) if s1 is not None and abs(s1.imag) > 1e-9 else None
    poly = {int(k): char.truncated_roots(int(k)) for k in poly_orders}
    return StateStability(state, eps1, verdict, s1, period, rs, rs.roots[:n_leading], poly,
                          critical_eps1_of(state))


# ---------------------------------------------------------------------------------------
# The report of `fe-frog stability`
# ---------------------------------------------------------------------------------------


@dataclass
class StabilityReport:
    """Everything ``fe-frog stability`` prints and writes.

    Attributes:
        eps1, m0, Bi, gamma: the groups.
        v_star: the velocity scale [m/s].
        friction: the friction description.
        states: one :class:`StateStability` per stationary state.
        seconds: wall time.
    """

    eps1: float
    m0: float
    Bi: float
    gamma: float
    v_star: float
    friction: dict
    states: list[StateStability]
    seconds: float

    def to_dict(self) -> dict:  # noqa: D102
        return {
            "groups": {"eps1": self.eps1, "m0": self.m0, "Bi": self.Bi, "gamma": self.gamma},
            "v_star": self.v_star,
            "friction": self.friction,
            "n_states": len(self.states),
            "states": [s.to_dict() for s in self.states],
            "seconds": self.seconds,
        }


def stability_report(
    friction: Friction,
    *,
    eps1: float,
    m0: float,
    Bi: float,
    gamma: float,
    n_leading: int = 4,
    poly_orders: Sequence[int] = (3, 10),
    re_min: float = -30.0,
    im_min: float = 20.0,
) -> StabilityReport:
    """The stability report: every stationary state of (33), analysed at ε1.

    For a :class:`~fe_frog.core.parameters.Parameters` ``p``, call it with
    ``eps1=p.eps1, m0=p.m0, Bi=p.Bi, gamma=p.gamma`` and a friction built with
    ``v_star=p.v_star``.
    """
    t0 = time.perf_counter()
    eps1 = check_range("eps1", eps1, 0.0, None, lo_open=True)
    states = stationary_solutions(friction, m0=m0, Bi=Bi, gamma=gamma)
    out = [analyse_state(s, eps1, n_leading=n_leading, poly_orders=poly_orders,
                         re_min=re_min, im_min=im_min) for s in states]
    return StabilityReport(eps1, m0, Bi, gamma, friction.v_star, friction.describe(), out,
                           time.perf_counter() - t0)


def stability_report_for(params: Parameters, friction: Friction, **kw) -> StabilityReport:
    """:func:`stability_report` with the groups of a resolved parameter set.

    Raises:
        ParameterError: ``friction`` was built with another velocity scale than
            ``params.v_star``.
    """
    if not math.isclose(friction.v_star, params.v_star, rel_tol=1e-12):
        raise ParameterError(
            f"friction v_star = {friction.v_star:g} m/s differs from the parameters' "
            f"v* = {params.v_star:g} m/s"
        )
    return stability_report(friction, eps1=params.eps1, m0=params.m0, Bi=params.Bi,
                            gamma=params.gamma, **kw)


def report_for_scene(scene) -> StabilityReport:
    """:func:`stability_report_for` of a :class:`~fe_frog.config.scene.Scene`.

    Uses the scene's params and friction.
    """
    return stability_report_for(scene.params, scene.friction)


def _fmt_c(z: complex | None, prec: int = 4) -> str:
    if z is None:
        return "-"
    z = complex(z)
    if z.imag == 0:
        return f"{z.real:.{prec}g}"
    return f"{z.real:.{prec}g}{'+' if z.imag >= 0 else '-'}{abs(z.imag):.{prec}g}i"


def _fmt_f(x: float | None, prec: int = 4) -> str:
    if x is None:
        return "-"
    if math.isinf(x):
        return "inf"
    return f"{x:.{prec}g}"


def _pairs(r: np.ndarray) -> list[str]:
    """Roots as strings, a conjugate pair once as a ± bi."""
    out = []
    for z in r:
        if z.imag < 0 and any(abs(w - np.conj(z)) < 1e-12 * max(1, abs(z)) for w in r):
            continue
        if z.imag > 0:
            out.append(f"{z.real:.5g} ± {z.imag:.5g}i")
        else:
            out.append(f"{z.real:.5g}")
    return out


def format_table(report: StabilityReport) -> str:
    """A printable summary: one row per stationary state, then the roots of each."""
    head = (f"stationary states of eq. (33): eps1 = {report.eps1:g}, m0 = {report.m0:g}, "
            f"Bi = {report.Bi:g}, gamma = {report.gamma:.6g}, v* = {report.v_star:.4g} m/s")
    cols = ["#", "v_st", "v_st [m/s]", "p_st=θ_st", "ν", "β1", "β2=F′", "verdict", "s1",
            "T=2π/Im s1", "ε̃ exact", "ω̃", "ε̃ cubic", "contact"]
    rows = []
    for i, ss in enumerate(report.states, 1):
        st, cr = ss.state, ss.critical
        rows.append([
            str(i), f"{st.v_st:.6g}", f"{st.v_st_SI:.4g}", f"{st.p_st:.5g}", f"{st.nu:.4g}",
            _fmt_f(st.beta1), f"{st.beta2:.4g}", ss.verdict, _fmt_c(ss.s1), _fmt_f(ss.period),
            _fmt_f(cr.eps_tilde if cr else None, 6), _fmt_f(cr.omega if cr else None),
            _fmt_f(cr.cubic.eps_tilde if cr else None, 6),
            "yes" if st.in_contact else "no (p_st <= 0)",
        ])
    widths = [max(len(c), *(len(r[k]) for r in rows)) if rows else len(c)
              for k, c in enumerate(cols)]
    lines = [head, "  ".join(c.rjust(w) for c, w in zip(cols, widths, strict=True))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(r, widths, strict=True)) for r in rows]
    if not rows:
        lines.append("  (no stationary state)")
    for i, ss in enumerate(report.states, 1):
        if ss.roots is None:
            continue
        lines.append(f"state {i} ({ss.state.zone}): roots of (41): "
                     + ", ".join(_pairs(ss.leading)))
        lines.append(f"    region: {ss.roots.guarantee}")
        if ss.roots.far_roots.size:
            lines.append("    far roots: " + ", ".join(_pairs(ss.roots.far_roots)))
        for k, r in ss.poly_roots.items():
            lines.append(f"    series (42) to s^{k}: " + ", ".join(_pairs(r)))
        if ss.critical is not None:
            cu = ss.critical.cubic
            lines.append(f"    cubic (45): formula ε̃ = {_fmt_f(cu.eps_formula, 6)}, second root "
                         f"{_fmt_f(cu.eps_second, 6)} ({cu.second_root}); {cu.note}")
            lines.append(f"    critical: {ss.critical.note}")
    lines.append(f"({report.seconds:.2f} s)")
    return "\n".join(lines)


def write_stability(report: StabilityReport, out_dir: str | Path) -> str:
    """Write ``out_dir/stability.json`` and return the table of :func:`format_table`.

    Complex numbers are written as [re, im]; inf and nan as null. Call it on one MPI
    rank only.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "stability.json").open("w") as fh:
        json.dump(report.to_dict(), fh, indent=1, allow_nan=False)
    return format_table(report)
