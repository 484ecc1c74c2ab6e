"""The planner's lift-off estimate of the κ-scaled 1-D layer against the measured error.

    python benchmarks/plate_layer_error.py [--scenes a b ...] [--out results/benchmarks]

For each scene (unilateral walls, a free face pair: the plate lifts off at the edges, so
the 1-D layer is not exact; docs/plate3d.md §6): the planner's estimate
(:func:`fe_frog.analysis.tier_error.estimate_layer_error`: the static lift-off term
e_p for the layer's θ(x), and the κ-perturbation estimates of max p, max ż, the period),
then the truth: the full plate model and the layer (FE on the plate's x-nodes) run on the
same steps, and

    true_p = max_τ |p̄ − κ p_1D| / max_τ p̄      (the pressure series)

and the relative errors of the run's max p, max ż and (if both complete 2 cycles) the
period. Prints one row per scene with est/true ratios (e_p/true_p before the safety
factor) and the estimate's cost by the full run's (wall times of this machine, same
run). Writes plate_layer_error.csv.
"""


import numpy as np
from tier_estimate_rows import estimate_columns, run_series
from tier_estimate_rows import main as run_scenes

K2 = 0.4 / 0.7  # (1 - 2 nu)/(1 - nu), nu = 0.3
G4 = 1.8683333333333334  # the default gamma (Scene.from_dict({}).groups)
BASE = {"model": "auto", "plate_mesh": "structured", "cells": 8, "aspect": 1.0,
        "scheme": "bdf2", "dt": 0.01, "outputs": ["series"], "fields": False,
        "contact": "unilateral", "tau_end": 1.0, "output_dtau": 0.05}  # fmt: skip
SCENES = {
    "ps_A1": {"plane": "strain"},
    "ps_A2_tau4": {"plane": "strain", "aspect": 2.0, "mesh_nz": 8, "tau_end": 4.0},
    "gps_A1": {"plane": "generalized"},
    # the layer at the paper's case 4 (eps1, gamma, m0 given so that the κ-scaled layer has
    # case 4's groups): stick-slip, so the period is defined
    "ps_A1_stickslip": {"plane": "strain", "eps1": 800.0 / K2, "gamma": G4 / K2,
                        "m0": 0.14 * K2, "tau_end": 30.0, "output_dtau": 0.5},
    # lift-off in mid-run: the wall temperature jumps at tau = 2 (p is large by then)
    "ps_A1_hT_jump": {"plane": "strain", "h_T": "1 + 2 * (tau > 2)", "tau_end": 4.0},
    # a wall-concentrated initial temperature
    "ps_A1_theta0_walls": {"plane": "strain", "theta0": "cosh(5 * x) / cosh(5)"},
    "box_W1_H1_hT_jump": {"width_aspect": 1.0, "mesh_ny": 4, "mesh_nz": 4,
                          "h_T": "1 + 2 * (tau > 2)", "tau_end": 4.0},
    # Bi_gap != Bi: the planner does not estimate it (tiers.py), measured here
    "ps_A1_insulated_gap": {"plane": "strain", "Bi_gap": 0.0},
    "ps_A1_n16": {"plane": "strain", "cells": 16, "dt": 0.005},
    "box_W1_H1": {"width_aspect": 1.0, "mesh_ny": 4, "mesh_nz": 4},
    "box_W2_H1": {"width_aspect": 2.0, "mesh_ny": 8, "mesh_nz": 4},
}


def compare(comm, over: dict) -> dict:
    """The estimate and the measured errors of the 1-D layer for one plate scene."""
    from fe_frog.analysis.planner import limit_cycle_quantities
    from fe_frog.analysis.tier_error import _run_scene, estimate_layer_error
    from fe_frog.analysis.tiers import _one_d_keys, cheapest_tier, full_model, plate_kappa
    from fe_frog.config.scene import Scene
    from fe_frog.run import lift_off_samples

    scene = Scene.from_dict(over)
    tier = cheapest_tier(scene)
    k = plate_kappa(scene)
    qs = ["period", "zdot_max", "p_max"]
    for _ in range(2):  # the first call compiles the static forms: time the second
        est = estimate_layer_error(comm, scene, tier.scene, k, qs, lift_off_samples,
                                   limit_cycle_quantities)  # fmt: skip
    plate, t_plate = run_series(comm, scene.replace(model=full_model(scene)), "output_dtau")
    layer, _ = run_series(comm, _run_scene(scene, _one_d_keys(scene, k, "fe"), tier.scene),
                          "output_dtau")  # fmt: skip
    assert np.allclose(plate[:, 0], layer[:, 0], rtol=0, atol=1e-12)
    pl, la = plate[:, 2], k * layer[:, 2]
    true = {"p": float(np.max(np.abs(pl - la)) / np.max(pl)),
            "p_max": abs(np.max(pl) - np.max(la)) / np.max(pl),
            "zdot_max": abs(np.max(plate[:, 1]) - np.max(layer[:, 1])) / np.max(plate[:, 1])}
    a = limit_cycle_quantities(plate[:, 0], plate[:, 1], plate[:, 2])
    b = limit_cycle_quantities(layer[:, 0], layer[:, 1], layer[:, 2])
    true["period"] = abs(a["period"] - b["period"]) / a["period"]
    row = {"planner_estimates": tier.layer_keys is not None,
           "tier_model": tier.scene["model"], "kappa": k, "steps": est["layer_steps"],
           "static_cells": est["static_cells"], "e_p": est["e_p"], "true_p": true["p"],
           "e_p_over_true": est["e_p"] / true["p"]}  # fmt: skip
    row.update(estimate_columns(est, true, "p", t_plate, "seconds_plate_run"))
    return row


COLUMNS = ("e_p", "true_p", "e_p_over_true", "est_p_max", "true_p_max", "est_zdot_max",
            "true_zdot_max", "est_period", "true_period", "est", "cost_ratio")  # fmt: skip


def main() -> None:
    run_scenes(compare, SCENES, BASE, COLUMNS, "plate_layer_error.csv", __doc__)


if __name__ == "__main__":
    main()
