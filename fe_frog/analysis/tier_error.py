"""The error model of the inexact tier: the κ-scaled 1-D layer of a plate that lifts off.

A unilateral plate with a free face pair that meets the walls lifts off at the edges, and
its mean pressure is p̄(θ) = κ θ̄ + (the gap term of docs/plate3d.md §3) ≥ κ θ̄: the
κ-scaled 1-D layer is not exact for it. This module *computes* (does not fit) how far off
it is for a given scene, at plan time (docs/plate3d.md §6, "the inexact tier"):

1. run the layer itself (FE on the plate's x-nodes, the plate scene's scheme and dt, to
   its ``tau_end``) and take θ(x) at :data:`SAMPLES` output times;
2. solve the plate's static unilateral contact for θ(x) at the steps where it lifts off
   most, on the plate scene's own mesh (the mesh the plate run would use, so there is no
   coarse-mesh error against that run). The steps are screened exactly: the bilateral P
   is linear in θ (one bilateral solve per x-node gives it at every step by a mat-vec),
   a θ with bilateral P ≥ 0 does not lift off, and the :data:`SAMPLES` steps of largest
   bilateral tension get a unilateral solve. The lift-off term is p̄_plate(θ) − κ θ̄, and
   ``e_p = max_k |p̄_plate(θ_k) − κ θ̄_k| / max_τ κ p_1D`` is the layer's error in the
   pressure series for the layer's own θ (and bounds its error in max p);
3. max p: |max p̄ − max κ p_1D| ≤ max |p̄ − κ p_1D|, so e_p is its estimate. ż and the
   period: a perturbation of p of that size moves them too. The layer is run once more
   with κ → κ (1 + e_p) (p moves by up to e_p max p, the size of the lift-off term, but
   at every time, not only while the plate lifts off: an over-estimate, docs/plate3d.md
   §6), and the relative changes of the run's max ż and (when both runs complete
   :data:`N_CYCLES` stick-slip cycles) the period are those quantities' estimates;
4. ``est = FACTOR × max(e_p, the requested quantities' estimates)``. The layer is
   accepted when ``est ≤ SHARE × accuracy.rtol``; the planner then sizes its
   discretization for the other ``(1 − SHARE) × rtol``. :data:`FACTOR` covers what the
   static estimate does not see: the plate's θ is not the layer's θ(x) under lift-off
   (the local frictional flux follows P(y, z); ``Bi_gap`` acts at the open nodes), and
   the p error feeds back into the heating. Its value comes from the measured est/true
   ratios of docs/plate3d.md §6.

The static solves and the layer runs need DOLFINx, so they are the *hook* the planner
receives (:func:`fe_frog.models.plate2d.liftoff.layer_samples`, passed in by ``run.py``,
the CLI and the sweeps); this module imports no DOLFINx.
"""

from __future__ import annotations

import math
import time

import numpy as np

from fe_frog.config.scene import Scene

__all__ = ["FACTOR", "SAMPLES", "SHARE", "centre_mode_states", "centre_wavenumber",
           "consider_layer", "describe", "estimate_layer_error", "perturbed_quantities",
           "plate_box", "tier_line"]

#: At most this many unilateral static solves (the steps of largest bilateral tension).
SAMPLES = 16
#: The share of accuracy.rtol given to the layer's model error (the rest: its discretization).
SHARE = 0.5
#: Safety factor on the estimate (docs/plate3d.md §6: the measured true/est ratios).
FACTOR = 2.0
#: Stick-slip cycles both runs must complete for a period estimate.
N_CYCLES = 2
_FE_SCHEMES = ("be", "bdf2", "sdirk2")


def _run_scene(scene: Scene, keys: dict, plate: Scene) -> Scene:
    """The layer as run for the estimate: FE on the plate's x-nodes, the plate's steps."""
    v = plate.values
    scheme = v["scheme"] if v["scheme"] in _FE_SCHEMES else "bdf2"
    return scene.replace(**{**keys, "model": "fe", "cells": v["cells"], "scheme": scheme,
                            "outputs": ["series"], "fields": False})  # fmt: skip


def _rel(a: float, b: float) -> float:
    v = abs(a - b) / abs(b)
    return v if math.isfinite(v) else math.inf


def estimate_layer_error(comm, scene: Scene, plate: Scene, kappa: float, quantities, hook,
                         cycles, *, samples: int = SAMPLES) -> dict:  # fmt: skip
    """The estimated error of the κ-scaled 1-D layer for ``scene`` (collective).

    Args:
        comm: the communicator (every rank runs the same layer and static solves).
        scene: the scene as given (``model = "auto"`` or a plate model).
        plate: the plate tier's scene (``plate2d``/``plate3d``): the static solves' mesh.
        kappa: the bilateral κ of the plate.
        quantities: the requested accuracy quantities.
        hook: :func:`fe_frog.models.plate2d.liftoff.layer_samples` (or the same signature).
        cycles: :func:`fe_frog.analysis.planner.limit_cycle_quantities` (passed in: the
            planner imports this module).
        samples: the static solves (output times).

    Returns:
        ``e_p`` (the static lift-off estimate), ``quantities`` (each requested quantity's
        estimate, or None where undefined), ``est`` (FACTOR × the largest), the counts
        and the seconds spent.
    """
    from fe_frog.analysis.tiers import _one_d_keys

    t0 = time.perf_counter()
    base = _run_scene(scene, _one_d_keys(scene, kappa, "fe"), plate)
    s = hook(comm, plate, base, samples=samples)
    p_max = kappa * float(np.max(s["p"]))
    lift = s["sample_pbar"] - kappa * s["sample_theta_bar"]
    # no step in bilateral tension: no lift-off at all, e_p = 0 exactly
    e_p = float(np.max(np.abs(lift), initial=0.0)) / p_max if p_max > 0.0 else math.inf
    q_est = perturbed_quantities(comm, scene, plate, kappa, e_p, s, quantities, hook, cycles)
    worst = max([e_p, *(e for e in q_est.values() if e is not None)])
    return {"e_p": e_p, "quantities": q_est, "est": FACTOR * worst, "factor": FACTOR,
            "share": SHARE, "samples": int(lift.size), "static_cells": s["static_cells"],
            "steps_in_tension": s["steps_in_tension"],
            "layer_steps": int(s["tau"].size - 1),
            "seconds": time.perf_counter() - t0,
            "seconds_static": s["seconds_static"]}  # fmt: skip


def perturbed_quantities(comm, scene: Scene, plate: Scene, kappa: float, e_p: float, s: dict,
                         quantities, hook, cycles) -> dict:  # fmt: skip
    """Each requested quantity's estimate for a p error of relative size ``e_p``.

    max p: e_p itself (|max a − max b| <= max |a − b|); max ż and the period: the layer run
    ``s`` once more with κ → κ (1 + e_p), their relative changes (the period None where
    neither run completes :data:`N_CYCLES` cycles, inf where one does only).
    """
    from fe_frog.analysis.tiers import _one_d_keys

    k2 = kappa * (1.0 + e_p)
    pert = hook(comm, plate, _run_scene(scene, _one_d_keys(scene, k2, "fe"), plate), samples=0)
    per = {"zdot_max": _rel(float(np.max(pert["zdot"])), float(np.max(s["zdot"])))}
    a = cycles(s["tau"], s["zdot"], s["p"], n_cycles=N_CYCLES)
    b = cycles(pert["tau"], pert["zdot"], pert["p"], n_cycles=N_CYCLES)
    fa, fb = math.isfinite(a["period"]), math.isfinite(b["period"])
    per["period"] = _rel(b["period"], a["period"]) if fa and fb else (None if fa == fb else
                                                                      math.inf)  # fmt: skip
    return {q: (e_p if q == "p_max" else per.get(q)) for q in quantities}


def describe(est: dict, rtol: float) -> str:
    """The reasoning line of the estimate: the numbers and the decision."""
    return decision_line(
        est, rtol, "estimated lift-off error of the κ-scaled 1-D layer",
        f"the static lift-off term e_p = {est['e_p']:.2e}",
        f"{est['steps_in_tension']} of the layer's {est['layer_steps'] + 1} states (θ0 and "
        f"every step) put the bilateral plate in tension, {est['samples']} unilateral static "
        f"solves on the plate's {est['static_cells']} cells",
        "the layer is taken", "the plate model is kept",
    )  # fmt: skip


def decision_line(est: dict, rtol: float, head: str, term: str, work: str, taken: str,
                  kept: str) -> str:  # fmt: skip
    """An inexact tier's reasoning line, its estimate against its share of rtol.

    ``head: est (= factor × max of term, the other quantities; work, seconds) <= or >
    share × rtol: taken or kept``, then the quantities the layer's run could not define.
    """
    undefined = [q for q, e in est["quantities"].items() if e is None]
    qs = ", ".join(f"{q} {e:.2e}" for q, e in est["quantities"].items() if e is not None)
    ok = est["est"] <= est["share"] * rtol
    line = (f"{head}: {est['est']:.2e} (= {est['factor']:g} × max of {term}"
            f"{', ' + qs if qs else ''}; {work}, {est['seconds']:.2g} s) "
            f"{'<=' if ok else '>'} {est['share']:g} × rtol = {est['share'] * rtol:.3g}: "
            + (taken if ok else kept))  # fmt: skip
    if undefined:
        line += f" (undefined, not counted: {', '.join(undefined)}: the layer's run completes "
        line += f"fewer than {N_CYCLES} stick-slip cycles)"
    return line


#: A box wider and higher than this (W/L and H/L both above it) does not get the inexact
#: layer. Case 4 on the unilateral free box (docs/plate3d.md §6, "the case-4 regime on
#: converged meshes"): the uniform sliding state carries a hot spot at the box's centre
#: (p̄ = κθ̄ while the wall is closed, so neither the layer nor the static estimate sees
#: it). At W = H = 8 L and at W = 20 L, H = 8 L it decays (steady sliding); at W = H = 12 L
#: it grows by about 1 % per unit τ; at W = H = 20 L it grows by 25-30 % per unit τ and the
#: wall opens at τ ≈ 26 (steady sliding is left). Squares of 9-11 L decay (σ = −0.24 to
#: −0.053), 20 × 10 is marginal (σ ≈ −0.007) and 20 × 12 grows (σ = +0.091); the 12 L sign
#: turns with the far cells, so the threshold is not converged in the plane.
WIDE_BOX = 8.0


#: The in-plane stability guard (:mod:`fe_frog.analysis.tei`): the inexact layer is not
#: offered when the linear analysis predicts that the box's centre mode grows, or decays
#: more slowly than this per unit τ. Against the four boxes measured (docs/plate3d.md §6)
#: the prediction missed on the unsafe side by at most 0.061 (W = H = 8 L: −0.412
#: predicted, −0.351 measured); the margin covers that 1.6 times.
TEI_MARGIN = 0.1


def plate_box(scene: Scene) -> tuple[str, float, float]:
    """(the plate model, W/L, H/L) of a plate scene (W/L of a 2-D section: its default)."""
    from fe_frog.analysis.tiers import _width, full_model

    v = scene.values
    H = v["H"] / scene.params.L if v["H"] is not None else float(v["aspect"])
    return full_model(scene), _width(scene), H


def centre_wavenumber(model: str, W: float, H: float) -> float:
    """k of the plate's centre mode (fe_frog/analysis/tei.py, docs/plate3d.md §6).

    The box's one bump across W and H (:func:`~fe_frog.analysis.tei.box_wavenumber`); the
    x-z section's varies along z only, with the same wavelength 1.25 H.
    """
    from fe_frog.analysis import tei

    return tei.box_wavenumber(W, H) if model == "plate3d" else 2.0 * math.pi / (1.25 * H)


def centre_mode_states(scene: Scene) -> tuple[str, float, float, float, list]:
    """(model, W, H, k, the sliding states of the κ-scaled layer) for the centre mode."""
    from fe_frog.analysis import tei
    from fe_frog.analysis.tiers import plate_kappa

    model, W, H = plate_box(scene)
    states = tei.sliding_states(scene.params, scene.friction, plate_kappa(scene))
    return model, W, H, centre_wavenumber(model, W, H), states


def _centre_mode(scene: Scene) -> str | None:
    """Why the TEI says the layer may miss an in-plane mode of this plate (None: it won't)."""
    from fe_frog.analysis import tei

    model, W, H, k, states = centre_mode_states(scene)
    if not states:
        return None  # no sliding state to perturb: a plate that always sticks
    sigma = max(tei.growth_rate(k, st.Bi, st.a, scene.params.nu1).sigma for st in states)
    if sigma <= -TEI_MARGIN:
        return None
    size = f"W/L = {W:g}, H/L = {H:g}" if model == "plate3d" else f"H/L = {H:g}"
    return (
        f"the κ-scaled 1-D layer is not offered ({size}): the linear stability analysis of "
        f"the sliding layer's in-plane modes (fe_frog/analysis/tei.py) gives the plate's "
        f"centre mode (k = {k:.3g}) a growth rate σ = {sigma:+.3g} per unit τ, above "
        f"−{TEI_MARGIN:g} (the margin of its measured misses): a non-uniform wall pressure "
        "that the layer and the static lift-off estimate cannot see may grow "
        "(docs/plate3d.md §6); the plate tier is kept"
    )


def _wide_box(scene: Scene) -> str | None:
    """Why a plate is too wide or high for the layer's estimate (None: it is not).

    Two guards: the measured one (a 3-D box with W/L and H/L both above
    :data:`WIDE_BOX`) and the predicted one (:func:`_centre_mode`, any plate).
    """
    model, W, H = plate_box(scene)
    if model == "plate3d" and min(W, H) > WIDE_BOX:
        return (
            f"the κ-scaled 1-D layer is not offered for a box this wide and high (W/L = "
            f"{W:g}, H/L = {H:g}, both > {WIDE_BOX:g}): in case 4 a hot spot at the box's "
            "centre grows at W = H = 12 L and 20 L (at 20 L steady sliding is left), a "
            "non-uniform wall pressure that the layer and the static lift-off estimate "
            "cannot see (docs/plate3d.md §6); the plate tier is kept"
        )
    return _centre_mode(scene)


def consider_layer(comm, scene: Scene, tier, rtol: float, quantities, hook, cycles):
    """The tier the planner takes: ``tier``, or the inexact 1-D layer if its estimate fits.

    Returns:
        (the tier, the estimate or None, the reasoning lines: the tiers not taken and the
        estimate).
    """
    from dataclasses import replace

    from fe_frog.analysis.tiers import plate_kappa

    lines = [f"not taken: {r}" for r in tier.rejected]
    if tier.layer_keys is None:
        return tier, None, lines
    wide = _wide_box(scene)
    if wide is not None:
        return tier, None, [*lines, wide]
    if hook is None:
        lines.append("the lift-off error of the κ-scaled 1-D layer is not estimated here (no "
                     "lift-off hook given to the planner): the plate tier is kept")  # fmt: skip
        return tier, None, lines
    k = plate_kappa(scene)
    est = estimate_layer_error(comm, scene, tier.scene, k, quantities, hook, cycles)
    lines.append(describe(est, rtol))
    if est["est"] > SHARE * rtol:
        return tier, est, lines
    why = (f"unilateral walls lift off at the free edges (not exact), but the estimated "
           f"lift-off error {est['est']:.2g} is within {SHARE:g} × rtol; it runs as "
           "E1 -> κ E1: SI series are the plate's, p = p̄/κ")  # fmt: skip
    keys = {k_: v for k_, v in tier.layer_keys.items() if k_ == "model" or scene[k_] != v}
    layer = replace(tier, scene=scene.replace(**keys), keys=keys, p_factor=k, exact=False,
                    name="the κ-scaled 1-D layer", why=why,
                    rejected=(*tier.rejected[1:], f"{tier.name}: the 1-D layer is estimated "
                              "to be within rtol"))  # fmt: skip
    lines = [f"not taken: {r}" for r in layer.rejected] + lines[len(tier.rejected):]
    lines.append(f"the layer's discretization is planned for the rest of rtol: "
                 f"{1.0 - SHARE:g} × {rtol:g}")  # fmt: skip
    return layer, est, lines


def tier_line(plan, label) -> str:
    """The one-line plan of a plate scene: the tier, why, and (1-D layer) the discretization.

    ``label``: the planner's label of a 1-D choice.
    """
    t = plan.tier
    reason = t["why"].split(":")[0]
    if t["tier"] != "the κ-scaled 1-D layer":
        how = (f"exact ({reason})" if t["exact"] else
               f"estimated error against the box {t['gps_estimate']['est']:.2g}")  # fmt: skip
        head = f"planned: {t['tier']} for the {t['full_model']} scene -- {how}; "
        if "sizing" not in t:
            return head + "discretization as given (not sized; fe-frog plan explains)"
        c = plan.scene
        keys = ("cells", "mesh_ny", "mesh_nz") if c["plate_mesh"] == "structured" else (
            "mesh_h", "mesh_h_corner", "mesh_h_wall")  # fmt: skip
        mesh = ", ".join(f"{k} = {c[k]:g}" for k in keys if c[k] is not None)
        err = max(plan.predicted_error.values())
        met = not any("rtol is not met" in w for w in plan.warnings)
        return (head + f"{mesh}, {c['scheme']}, dt = {c['dt']:.4g}, sized to rtol = "
                f"{plan.requested['rtol']:g} (predicted {err:.2g}"
                + ("" if met else "; NOT met, see the warnings") + "; fe-frog plan explains)")
    err = max(plan.predicted_error.values())
    how = (f"exact ({reason})" if t["exact"] else
           f"estimated lift-off error {t['estimate']['est']:.2g}")  # fmt: skip
    return (f"planned: {t['tier']} (κ = {t['p_factor']:.4g}) for the {t['full_model']} scene "
            f"-- {how}; {label(plan.choice)}, predicted to reach rtol = "
            f"{plan.requested['rtol']:g} (predicted {err:.2g}; fe-frog plan explains)")

