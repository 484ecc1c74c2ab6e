"""The planner's estimate of generalized plane strain for a free box against the measured error.

    python benchmarks/plate_gps_error.py [--scenes a b ...] [--out results/benchmarks]

For each scene (a unilateral box with every face free: the W -> ∞ section in generalized
plane strain is not exact, it misses the side zones; docs/plate3d.md §6): the planner's
estimate (:func:`fe_frog.analysis.tier_gps.estimate_gps_error`: the static difference e_g
of the box and the section for the κ-scaled layer's θ(x), and the κ-perturbation
estimates of max p, max ż, the period), then the truth: the box (plate3d) and the section
(plate2d, plane = "generalized", the same x-z grid) run on the same steps, sampled at
every step, and

    true_p = max_τ |p̄_box − p̄_section| / max_τ p̄_box      (the pressure series)

and the relative errors of the run's max p, max ż and (if both complete 2 cycles) the
period. Prints one row per scene with the est/true ratios (e_g/true_p before the safety
factor) and the estimate's cost by the box run's (wall times of this machine, same run).
Writes plate_gps_error.csv.
"""


import numpy as np
from tier_estimate_rows import estimate_columns, run_series
from tier_estimate_rows import main as run_scenes

KB = 0.4  # the free box's κ = 1 - 2 nu, nu = 0.3
G4 = 1.8683333333333334  # the default gamma (Scene.from_dict({}).groups)
#: case 4 from rest, unilateral, every face free, h = L/4 in x, y and z, BDF2 dt = 0.01
BASE = {"model": "auto", "plate_mesh": "structured", "cells": 8, "aspect": 1.0,
        "width_aspect": 20.0, "mesh_ny": 80, "mesh_nz": 4, "scheme": "bdf2", "dt": 0.01,
        "outputs": ["series"], "fields": False, "contact": "unilateral", "tau_end": 1.0,
        "output_dtau": 0.05}  # fmt: skip
SCENES = {
    "W20_H1": {},
    "W20_H2": {"aspect": 2.0, "mesh_nz": 8},
    "W8_H1": {"width_aspect": 8.0, "mesh_ny": 32},
    "W4_H1": {"width_aspect": 4.0, "mesh_ny": 16},
    "W2_H1": {"width_aspect": 2.0, "mesh_ny": 8},
    # lift-off in mid-run: the wall temperature jumps at tau = 2
    "W20_H1_hT_jump": {"h_T": "1 + 2 * (tau > 2)", "tau_end": 4.0},
    # a wall-heated θ0: lifts off at τ = 0
    "W20_H1_theta0_walls": {"theta0": "cosh(5 * x) / cosh(5)"},
    # the κ-scaled layer at case 4's groups: stick-slip, so the period is defined
    "W20_H1_stickslip": dict(
        eps1=800.0 / KB, gamma=G4 / KB, m0=0.14 * KB, tau_end=30.0, output_dtau=0.5
    ),
}


def compare(comm, over: dict) -> dict:
    """The estimate and the measured errors of the section for one box scene."""
    from fe_frog.analysis.planner import limit_cycle_quantities
    from fe_frog.analysis.tier_gps import estimate_gps_error
    from fe_frog.analysis.tiers import _make, cheapest_tier, plate_kappa
    from fe_frog.config.scene import Scene
    from fe_frog.run import lift_off_samples

    scene = Scene.from_dict(over)
    tier = cheapest_tier(scene)
    section = _make(scene, tier.gps_keys)[0]
    k = plate_kappa(scene)
    qs = ["period", "zdot_max", "p_max"]
    for _ in range(2):  # the first call compiles the static forms: time the second
        est = estimate_gps_error(comm, scene, tier.scene, section, k, qs, lift_off_samples,
                                 limit_cycle_quantities)  # fmt: skip
    box, t_box = run_series(comm, tier.scene, "dt")
    sec, _ = run_series(comm, section, "dt")
    assert np.allclose(box[:, 0], sec[:, 0], rtol=0, atol=1e-12)
    pb, ps = box[:, 2], sec[:, 2]
    true = {"p": float(np.max(np.abs(pb - ps)) / np.max(pb)),
            "p_max": abs(np.max(pb) - np.max(ps)) / np.max(pb),
            "zdot_max": abs(np.max(box[:, 1]) - np.max(sec[:, 1])) / np.max(box[:, 1])}  # fmt: skip
    a = limit_cycle_quantities(box[:, 0], box[:, 1], box[:, 2])
    b = limit_cycle_quantities(sec[:, 0], sec[:, 1], sec[:, 2])
    true["period"] = abs(a["period"] - b["period"]) / a["period"]
    row = {"steps": est["layer_steps"], "steps_in_tension": est["steps_in_tension"],
           "box_cells": est["static_cells"], "section_cells": est["section_cells"],
           "e_g": est["e_g"], "true_p": true["p"], "e_g_over_true": est["e_g"] / true["p"],
           "tau_of_true_p": float(box[np.argmax(np.abs(pb - ps)), 0])}  # fmt: skip
    row.update(estimate_columns(est, true, "p", t_box, "seconds_box_run"))
    return row


COLUMNS = ("e_g", "true_p", "e_g_over_true", "est_over_true_p", "est_p_max", "true_p_max",
            "est_zdot_max", "true_zdot_max", "est_period", "true_period", "est",
            "cost_ratio")  # fmt: skip


def main() -> None:
    run_scenes(compare, SCENES, BASE, COLUMNS, "plate_gps_error.csv", __doc__)


if __name__ == "__main__":
    main()
