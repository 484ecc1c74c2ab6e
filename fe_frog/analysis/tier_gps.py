"""The error model of the second inexact tier: generalized plane strain for a box with free sides.

A unilateral box with free sides and ends (docs/plate3d.md §6) has no exact cheaper tier.
Its x-z cross-section in generalized plane strain (plate2d, ``plane = "generalized"``,
the same ``aspect``, ``ends`` and x-z grid) is the W → ∞ limit of the box (§4): it has
the end zones' lift-off but not the side zones'. Both have the same bilateral κ, and a
θ(x) that puts neither in tension gives p̄ = κ θ̄ in both, so the section's error is the
difference of the two gap terms. This module *computes* it for the scene at hand, as
:mod:`fe_frog.analysis.tier_error` does for the 1-D layer:

1. run the κ-scaled layer (FE on the box's x-nodes, its scheme and steps) and keep θ(x)
   of every state;
2. screen every state exactly for bilateral tension of the box *or* the section (the
   bilateral P is linear in θ, one solve per x-node); where neither is in tension the
   two p̄ are equal (κ θ̄), else the :data:`~fe_frog.analysis.tier_error.SAMPLES` states
   of largest tension get a static unilateral solve on the box's own mesh and on the
   section's own mesh (the x-z grid the section run would use: no mesh error against
   those runs, as for the layer). ``e_g = max_k |p̄_box(θ_k) − p̄_section(θ_k)| / max_τ κ
   p_1D`` is the section's error in the pressure series for the layer's θ (and in max p);
3. max ż and the period: the layer once more with κ → κ (1 + e_g)
   (:func:`~fe_frog.analysis.tier_error.perturbed_quantities`);
4. ``est = FACTOR × max(e_g, those)``; the section is taken when ``est ≤ SHARE × rtol``
   (the same FACTOR and SHARE as the layer's), and its own discretization is then sized
   for the rest of rtol (:mod:`fe_frog.analysis.plate_sizing`).

Not offered (:func:`fe_frog.analysis.tiers.cheapest_tier` leaves ``gps_keys`` None):
fields asked for, ``friction_shear`` (the section lacks the side zones' couple,
docs/thermal-contact.md §6), ``Bi_gap``/``Bi_gap_law``, a pressure-dependent
``Bi_contact``; and here a box wide *and* high (:data:`~fe_frog.analysis.tier_error.
WIDE_BOX`: a dynamic departure that a static estimate cannot see). The planner considers
the section only where the cheaper 1-D layer was not taken. This module imports no
DOLFINx.
"""

from __future__ import annotations

import math
import time

import numpy as np

from fe_frog.analysis import tier_error as te
from fe_frog.config.scene import Scene

__all__ = ["GPS_NAME", "consider", "describe_gps", "estimate_gps_error"]

#: The tier's name in the plan.
GPS_NAME = "plate2d in generalized plane strain"


def estimate_gps_error(comm, scene: Scene, box: Scene, section: Scene, kappa: float,
                       quantities, hook, cycles, *, samples: int = te.SAMPLES) -> dict:  # fmt: skip
    """The estimated error of the generalized plane-strain section against the box (collective).

    Args:
        comm: the communicator.
        scene: the scene as given.
        box: the plate3d tier's scene (the box's static solves' mesh).
        section: the section tier's scene (plate2d, generalized: its static solves' mesh).
        kappa: the bilateral κ (the same for both).
        quantities: the requested accuracy quantities.
        hook: the lift-off hook (:func:`fe_frog.models.plate2d.liftoff.layer_samples`,
            with its ``compare`` argument).
        cycles: :func:`fe_frog.analysis.planner.limit_cycle_quantities`.
        samples: the static solves per plate.

    Returns:
        ``e_g``, ``quantities``, ``est`` (FACTOR × the largest), the counts, the cells of
        both static meshes and the seconds.
    """
    from fe_frog.analysis.tiers import _one_d_keys, _width

    t0 = time.perf_counter()
    base = te._run_scene(scene, _one_d_keys(scene, kappa, "fe"), box)
    s = hook(comm, box, base, samples=samples, compare=section)
    p_max = kappa * float(np.max(s["p"]))
    diff = s["sample_pbar"] - s["sample_pbar_compare"]
    # no state in tension in either: both are bilateral, p̄ = κ θ̄ in each, e_g = 0 exactly
    e_g = float(np.max(np.abs(diff), initial=0.0)) / p_max if p_max > 0.0 else math.inf
    q_est = te.perturbed_quantities(comm, scene, box, kappa, e_g, s, quantities, hook, cycles)
    worst = max([e_g, *(e for e in q_est.values() if e is not None)])
    return {"e_g": e_g, "quantities": q_est, "est": te.FACTOR * worst, "factor": te.FACTOR,
            "share": te.SHARE, "width_aspect": _width(scene), "samples": int(diff.size),
            "static_cells": s["static_cells"], "section_cells": s["compare_cells"],
            "steps_in_tension": s["steps_in_tension"], "layer_steps": int(s["tau"].size - 1),
            "sample_tau": [float(t) for t in s["sample_tau"]],
            "seconds": time.perf_counter() - t0,
            "seconds_static": s["seconds_static"]}  # fmt: skip


def describe_gps(est: dict, rtol: float) -> str:
    """The reasoning line of the section's estimate: the numbers and the decision."""
    return te.decision_line(
        est, rtol,
        f"estimated error of {GPS_NAME} (the W -> ∞ section) against the box at "
        f"W/L = {est['width_aspect']:g}",
        f"the static difference e_g = max |p̄_box − p̄_section| / max p = {est['e_g']:.2e}",
        f"{est['steps_in_tension']} of the layer's {est['layer_steps'] + 1} states put the "
        f"bilateral box or section in tension, {est['samples']} unilateral static solves on "
        f"the box's {est['static_cells']} and the section's {est['section_cells']} cells",
        "the section is taken", "the box is kept",
    )  # fmt: skip


def _wide(scene: Scene) -> str | None:
    """Why the section is not offered for this box (None: it is): the layer's guards."""
    why = te._wide_box(scene)
    if why is None:
        return None
    return f"{GPS_NAME} is not offered either (a static estimate does not see it): {why}"


def consider(comm, scene: Scene, tier, rtol: float, quantities, hook, cycles):
    """The tier the planner takes: the 1-D layer, the section, or ``tier`` (the box).

    The layer first (:func:`fe_frog.analysis.tier_error.consider_layer`); where it is not
    taken and ``tier.gps_keys`` is set, the section's estimate decides.

    Returns:
        (the tier, the layer's estimate or None, the section's estimate or None, the
        reasoning lines).
    """
    from dataclasses import replace

    got, est, lines = te.consider_layer(comm, scene, tier, rtol, quantities, hook, cycles)
    if got is not tier or tier.gps_keys is None:
        return got, est, None, lines
    wide = _wide(scene)
    if wide is not None:
        return tier, est, None, [*lines, wide]
    if hook is None:
        lines.append(f"the error of {GPS_NAME} is not estimated here (no lift-off hook "
                     "given to the planner): the box is kept")  # fmt: skip
        return tier, est, None, lines
    from fe_frog.analysis.tiers import _make, plate_kappa

    k = plate_kappa(scene)
    section, keys = _make(scene, tier.gps_keys)
    gps = estimate_gps_error(comm, scene, tier.scene, section, k, quantities, hook, cycles)
    lines.append(describe_gps(gps, rtol))
    if gps["est"] > te.SHARE * rtol:
        return tier, est, gps, lines
    why = (f"free sides at W/L = {gps['width_aspect']:g}: the W -> ∞ section is not exact "
           f"(no side zones), but its estimated error against the box {gps['est']:.2g} is "
           f"within {te.SHARE:g} × rtol")  # fmt: skip
    i = next(j for j, r in enumerate(tier.rejected) if r.startswith("plate2d, generalized"))
    rejected = (*tier.rejected[:i], *tier.rejected[i + 1:],
                f"{tier.name}: {GPS_NAME} is estimated to be within rtol")  # fmt: skip
    taken = replace(tier, scene=section, keys=keys, exact=False, name=GPS_NAME, why=why,
                    rejected=rejected, layer_keys=None, gps_keys=None)  # fmt: skip
    lines = [f"not taken: {r}" for r in rejected] + lines[len(tier.rejected) :]
    lines.append(f"the section's discretization is sized for the rest of rtol, "
                 f"{1.0 - te.SHARE:g} × {rtol:g} = {(1.0 - te.SHARE) * rtol:.3g} (the rtol of "
                 "the sizing below)")  # fmt: skip
    return taken, est, gps, lines
