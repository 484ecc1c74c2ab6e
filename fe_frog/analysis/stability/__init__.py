"""Stationary sliding states and their linear stability, section 5: eqs. (32)-(45).

Everything here is non-dimensional unless a name ends in ``_SI``:

* :func:`stationary_solutions` -- all roots v_st of eq. (33) over the whole speed range,
  including the regularization zone of (44) and the kinks of the friction law;
* :class:`CharacteristicFunction` -- Δ(s) of eq. (41) (and the other functions of the
  same shape), evaluated with scaled hyperbolic functions so that it neither overflows
  nor cancels from s ≈ 0 to |s| ~ 10⁶;
* :func:`count_zeros` / :func:`find_zeros` -- zeros in a box of the complex plane with
  a guarantee: an argument-principle count on an adaptive contour, then location by
  recursive subdivision and Newton polishing;
* :func:`analyse_state` / :func:`leading_roots` -- the roots of (41) for one state and
  one ε1, the verdict and the expected period 2π/Im s1, with the roots of the
  truncated series (42) beside them;
* :func:`critical_eps1` -- the critical ε̃: exact (Δ is linear in ε1, so Δ(iω) = 0 is a
  root find in ω) and from the cubic truncation, eq. (45);
* :func:`sweep_Bi` -- ε̃, the period at the boundary and v_st against Bi (Figs. 4, 5);
* :func:`stability_report` (:func:`stability_report_for` a parameter set,
  :func:`report_for_scene` a scene), :func:`format_table`, :func:`write_stability` --
  the ``fe-frog stability`` output;
* :func:`velocity_driven_roots` -- zeros of Δ1 − Bi ν S̄ (prescribed constant speed).

The region searched for roots of (41) is the box [−c, R] × [−R, R] where R is an
a-priori bound: no zero of Δ with Re s ≥ −c has |s| ≥ R (see
:meth:`CharacteristicFunction.zero_free_radius`). So every root with Re s ≥ −c is found,
and the stability verdict does not depend on a guessed search window. States in the
regularization zone of (44) have ε1 p_st β2 ~ 10⁶ and a real root near −ε1 p_st β2;
a second box around it is searched too.

The package holds, from the bottom up: :mod:`~fe_frog.analysis.stability.zeros` (the
generic zero finders), :mod:`~fe_frog.analysis.stability.characteristic` (S̄, C̄, Δ and its
zeros), :mod:`~fe_frog.analysis.stability.stationary` (eq. (33)),
:mod:`~fe_frog.analysis.stability.critical` (eq. (41) of a state, (45), ε̃),
:mod:`~fe_frog.analysis.stability.bi_sweep` (the sweep over Bi) and
:mod:`~fe_frog.analysis.stability.report` (one state at one ε1, the report);
:mod:`~fe_frog.analysis.stability.jsonable` holds the JSON helpers. Every name is
importable from here.

This package imports neither DOLFINx nor MPI; it writes files only when asked to.
"""

from fe_frog.analysis.stability.bi_sweep import BiSweep, sweep_Bi
from fe_frog.analysis.stability.bi_sweep import _branch_state as _branch_state
from fe_frog.analysis.stability.bi_sweep import _kink_Bi as _kink_Bi
from fe_frog.analysis.stability.bi_sweep import _sweep_row as _sweep_row
from fe_frog.analysis.stability.characteristic import _DS_COEF as _DS_COEF
from fe_frog.analysis.stability.characteristic import _INV_FACT_EVEN as _INV_FACT_EVEN
from fe_frog.analysis.stability.characteristic import _INV_FACT_ODD as _INV_FACT_ODD
from fe_frog.analysis.stability.characteristic import _N_SERIES as _N_SERIES
from fe_frog.analysis.stability.characteristic import SERIES_RADIUS as SERIES_RADIUS
from fe_frog.analysis.stability.characteristic import (
    CharacteristicFunction,
    RootSet,
    roots_of_characteristic,
    sbar_cbar,
    velocity_driven_characteristic,
    velocity_driven_roots,
)
from fe_frog.analysis.stability.characteristic import _d1 as _d1
from fe_frog.analysis.stability.characteristic import _d2 as _d2
from fe_frog.analysis.stability.characteristic import _horner as _horner
from fe_frog.analysis.stability.characteristic import _pick_left_edge as _pick_left_edge
from fe_frog.analysis.stability.critical import (
    CriticalEps1,
    CubicCriterion,
    characteristic_function,
    critical_eps1,
    critical_eps1_of,
    cubic_criterion,
    leading_roots,
    truncated_roots,
)
from fe_frog.analysis.stability.critical import _critical_note as _critical_note
from fe_frog.analysis.stability.critical import _cubic_cd as _cubic_cd
from fe_frog.analysis.stability.critical import _pq as _pq
from fe_frog.analysis.stability.jsonable import _cplx as _cplx
from fe_frog.analysis.stability.jsonable import _jsonable as _jsonable
from fe_frog.analysis.stability.report import (
    StabilityReport,
    StateStability,
    analyse_state,
    format_table,
    report_for_scene,
    stability_report,
    stability_report_for,
    write_stability,
)
from fe_frog.analysis.stability.report import _fmt_c as _fmt_c
from fe_frog.analysis.stability.report import _fmt_f as _fmt_f
from fe_frog.analysis.stability.report import _pairs as _pairs
from fe_frog.analysis.stability.stationary import StationaryState, stationary_solutions
from fe_frog.analysis.stability.stationary import _friction_floor as _friction_floor
from fe_frog.analysis.stability.stationary import _make_state as _make_state
from fe_frog.analysis.stability.zeros import _SPLITS as _SPLITS
from fe_frog.analysis.stability.zeros import TWO_PI as TWO_PI
from fe_frog.analysis.stability.zeros import (
    Box,
    ContourCount,
    ContourError,
    RootFindingError,
    count_zeros,
    find_zeros,
)
from fe_frog.analysis.stability.zeros import ScaledFunction as ScaledFunction
from fe_frog.analysis.stability.zeros import _newton as _newton
from fe_frog.analysis.stability.zeros import _roots_from_moments as _roots_from_moments
from fe_frog.analysis.stability.zeros import _scan_roots_1d as _scan_roots_1d
from fe_frog.analysis.stability.zeros import _sort_roots as _sort_roots
from fe_frog.analysis.stability.zeros import _symmetrize as _symmetrize

__all__ = [
    "BiSweep",
    "Box",
    "CharacteristicFunction",
    "ContourCount",
    "ContourError",
    "CriticalEps1",
    "CubicCriterion",
    "RootFindingError",
    "RootSet",
    "StabilityReport",
    "StateStability",
    "StationaryState",
    "analyse_state",
    "characteristic_function",
    "count_zeros",
    "critical_eps1",
    "critical_eps1_of",
    "cubic_criterion",
    "find_zeros",
    "format_table",
    "leading_roots",
    "report_for_scene",
    "roots_of_characteristic",
    "sbar_cbar",
    "stability_report",
    "stability_report_for",
    "stationary_solutions",
    "sweep_Bi",
    "truncated_roots",
    "velocity_driven_characteristic",
    "velocity_driven_roots",
    "write_stability",
]
