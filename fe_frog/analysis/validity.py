"""Validity warnings of a run, with every threshold stated here once. NumPy only.

Each warning is one line that begins ``warning:`` and names the model or the scene key
concerned; :func:`fe_frog.run.run_scene` prints them on stderr (rank 0) and stores them
under ``warnings`` in ``summary.json``. ``docs/error-estimates.md`` explains each one.

Thresholds (non-dimensional, the paper's scales: x in units of L, τ in units of L²/a):

* :data:`LUMPED_BI_MAX`: the lumped model assumes a uniform θ across the plate, which
  holds for Bi ≪ 1 (the wall exchange slow against conduction).
* :data:`CELLS_PER_DEPTH`: a 1-D mesh must put this many cells (times the degree) into
  the thermal penetration depth √τ_dyn of the fastest phase of the dynamics (τ_dyn:
  the shortest stick or slip phase of a cycle, or half the period); a modal model this
  many modes per 2/√τ_dyn.
* :data:`DT_PHASE_FRACTION`: a step longer than this fraction of the shortest stick or
  slip phase (or of the period) resolves it poorly.
* :data:`DT_THERMAL_FRACTION`: a fixed step longer than this fraction of the slowest
  thermal relaxation time 1/μ₁² (eq. 28) is long against the thermal time; second-
  order steps then leave the maximum-principle bounds (counted as monotone fallbacks).
* :data:`GRID_LOCK_STEPS`: a period within this many steps of an integer number of fixed
  steps is locked to the step grid.
* an estimated error above the requested ``accuracy.rtol``.
* :data:`SHAPE_GAIN_GAP`: a plate (plate2d, plate3d) whose centre mode has a static gain G
  (:func:`fe_frog.analysis.tei.static_gain` about the sliding state) within this of 1:
  the lazily updated flux shape can hold that mode at up to ``shape_tol``/|1 − G| of
  P/p̄ (docs/plate3d.md §6), ten times or more what ``shape_tol`` promises.
"""

from __future__ import annotations

import math

__all__ = [
    "CELLS_PER_DEPTH",
    "DT_PHASE_FRACTION",
    "DT_THERMAL_FRACTION",
    "GRID_LOCK_STEPS",
    "LUMPED_BI_MAX",
    "SHAPE_GAIN_GAP",
    "centre_mode_gain",
    "fastest_phase",
    "grid_locked",
    "run_warnings",
    "shape_tol_warning",
]

LUMPED_BI_MAX = 0.1
CELLS_PER_DEPTH = 2.0
DT_PHASE_FRACTION = 0.05
DT_THERMAL_FRACTION = 0.5
GRID_LOCK_STEPS = 1e-5
SHAPE_GAIN_GAP = 0.1


def grid_locked(period: float | None, dt: float | None) -> bool:
    """True when the period is an integer number of (fixed) steps to GRID_LOCK_STEPS."""
    if not period or not dt:
        return False
    n = period / dt
    return abs(n - round(n)) < GRID_LOCK_STEPS and round(n) > 0


def fastest_phase(diag: dict) -> float | None:
    """The shortest phase of the cycle: stick or slip duration, else half the period."""
    durations = [d for d in (*diag.get("stick_durations", []), *diag.get("slip_durations", []))
                 if d > 0.0]  # fmt: skip
    if durations:
        return min(durations)
    if diag.get("period"):
        return 0.5 * diag["period"]
    return None


def centre_mode_gain(scene) -> tuple[float, float] | None:
    """(k, G): the plate's centre mode and its static gain nearest 1 over the sliding states.

    G = a P1 of the κ-scaled layer under a frozen unit flux shape of that mode
    (:func:`fe_frog.analysis.tei.static_gain`; G = 1 where the mode's growth rate is 0).
    A frozen shape s settles at P1 ≈ G s, so the lazy shape update holds the mode while
    |1 − G| × amplitude < ``shape_tol``. None when the plate has no sliding state.
    """
    from fe_frog.analysis import tei
    from fe_frog.analysis.tier_error import centre_mode_states

    _, _, _, k, states = centre_mode_states(scene)
    gains = [tei.static_gain(k, st.Bi, st.a, scene.params.nu1) for st in states]
    return (k, min(gains, key=lambda g: abs(1.0 - g))) if gains else None


def shape_tol_warning(scene, regime: str | None) -> str | None:
    """The ``shape_tol`` warning of a plate scene (None: its centre mode is not near G = 1).

    Not given for a stick-slip run (no steady base state: the linear analysis does not
    apply), a plate that has no sliding state, walls beyond the paper's (the analysis has
    the paper's walls) or ``shape_tol`` = 0 (every stage re-solves its shape).
    """
    from fe_frog.physics.walls import walls_active

    v = scene.values
    tol = float(v["shape_tol"])
    if tol == 0.0 or regime == "stick-slip" or walls_active(v):
        return None
    kg = centre_mode_gain(scene)
    if kg is None or abs(1.0 - kg[1]) >= SHAPE_GAIN_GAP:
        return None
    k, G = kg
    gap = abs(1.0 - G)
    bound = tol / gap if gap > 0.0 else math.inf
    return (
        f"warning: shape_tol: the plate's centre mode (k = {k:.3g}; fe_frog/analysis/tei.py) "
        f"has a static gain G = {G:.4g} about the sliding state, within {SHAPE_GAIN_GAP:g} of "
        f"1: the lazily updated flux shape can hold it at up to shape_tol/|1 - G| = "
        f"{bound:.2g} of P/p_bar (shape_tol = {tol:g}) instead of letting it decay or grow; "
        f"for its rate or a box near the stability margin use shape_tol <= {tol * gap:.1g} "
        "(docs/plate3d.md §6)"
    )


def run_warnings(scene, model: dict, diag: dict, stepping: dict,
                 error_estimate: dict | None, plan: dict | None) -> list[str]:  # fmt: skip
    """The warnings of a finished run (see the module docstring for the thresholds).

    Args:
        scene: the scene as run.
        model: the model's ``describe()``.
        diag: the run's diagnostics (:func:`fe_frog.analysis.diagnostics.diagnose`).
        stepping: the summary's ``stepping`` section (``dt_min_taken``, ``dt_max_taken``).
        error_estimate: the summary's ``error_estimate`` section (or None).
        plan: the planner's report (or None).
    """
    v = scene.values
    g = scene.groups
    name = model.get("name", v["model"])
    out: list[str] = []
    if name == "lumped" and g["Bi"] > LUMPED_BI_MAX:
        out.append(
            f"warning: model lumped: Bi = {g['Bi']:g} > {LUMPED_BI_MAX:g}, outside the lumped "
            "model's validity (uniform temperature needs Bi << 1); use model = 'modal' or 'fe'"
        )
    est = error_estimate or {}
    # the dynamics of the spatially converged companion, else the run's own
    t_dyn = est.get("companions", {}).get("space", {}).get("fastest_phase") or fastest_phase(diag)
    if t_dyn is not None:
        depth = math.sqrt(t_dyn)
        need = CELLS_PER_DEPTH * 2.0 / depth  # cells x degree over the thickness 2
        if name == "fe" and v["cells"] * v["degree"] < need:
            out.append(
                f"warning: cells: cells = {v['cells']} (degree {v['degree']}) is too few for "
                f"the dynamics: the thermal depth of its fastest phase (tau = {t_dyn:.3g}) is "
                f"{depth:.2g} L; use cells >= {math.ceil(need / v['degree'])}"
            )
        if name == "modal" and v["modes"] < need:
            out.append(
                f"warning: modes: modes = {v['modes']} is too few for the dynamics (fastest "
                f"phase tau = {t_dyn:.3g}); use modes >= {math.ceil(need)}"
            )
    dt_max = stepping.get("dt_max_taken")
    if dt_max:
        if t_dyn is not None and dt_max > DT_PHASE_FRACTION * t_dyn:
            out.append(
                f"warning: dt: steps up to {dt_max:.3g} are long against the fastest phase of "
                f"the cycle (tau = {t_dyn:.3g}; at most {DT_PHASE_FRACTION:g} of it advised)"
            )
        from fe_frog.models.modal import robin_roots

        mu1 = float(robin_roots(g["Bi"], 1)[0])
        if mu1 > 0.0 and not v["adaptive"] and dt_max > DT_THERMAL_FRACTION / mu1**2:
            out.append(
                f"warning: dt: dt = {dt_max:.3g} is long against the thermal time 1/mu_1^2 = "
                f"{1.0 / mu1**2:.3g} (at most {DT_THERMAL_FRACTION:g} of it advised)"
            )
    if stepping.get("monotone_fallbacks"):
        out.append(
            f"warning: scheme: {stepping['monotone_fallbacks']} steps of {v['scheme']} left the "
            "maximum-principle bounds and were redone with backward Euler (first order): "
            "dt is long against the thermal time"
        )
    if stepping.get("dt_shortened"):
        out.append(
            f"warning: dt: {stepping['dt_shortened']} steps were shortened below dt = "
            f"{v['dt']:g} to end on an output time (smallest {stepping['dt_min_taken']:.3g}); "
            "choose dt dividing output_dtau"
        )
    if not v["adaptive"] and grid_locked(diag.get("period"), v["dt"]):
        n = round(diag["period"] / v["dt"])
        out.append(
            f"warning: dt: the period {diag['period']:.10g} is locked to the step grid "
            f"(= {n} dt): it converges at O(dt), not at the scheme's order; refine dt"
        )
    if name in ("plate2d", "plate3d"):
        w = shape_tol_warning(scene, diag.get("regime"))
        if w:
            out.append(w)
    for w in (plan or {}).get("warnings", []):
        out.append(f"warning: model auto: {w}")
    if est.get("method", "none") == "none":
        if est.get("warn"):
            out.append(f"warning: error_estimate: none: {'; '.join(est['reasons'])}")
    else:
        for reason in est.get("reasons", []):
            out.append(f"warning: error_estimate: unreliable: {reason}")
        by_why: dict[str, list[str]] = {}
        for q, row in est.items():
            for why in row.get("why_unreliable", []) if isinstance(row, dict) else []:
                by_why.setdefault(why, []).append(q)
        for why, qs in by_why.items():
            out.append(f"warning: error_estimate: {', '.join(qs)} unreliable: {why}")
    rtol = v.get("accuracy_rtol")
    if rtol is not None:
        for q in v["accuracy_quantities"]:
            row = est.get(q)
            if isinstance(row, dict) and row.get("relative") is not None and row["relative"] > rtol:
                out.append(
                    f"warning: accuracy.rtol: the estimated error of {q} is "
                    f"{row['relative']:.2g}, above the requested {rtol:g}"
                )
    return out
