"""Which tier a plate scene needs: the κ-scaled 1-D model where it is exact (docs/plate3d.md §3).

:func:`cheapest_tier` maps a ``plate2d``/``plate3d`` scene to the cheapest model that gives
the same answer:

* bilateral walls and series only (no fields): the global dynamics are *exactly* those of
  the 1-D model with P* → κ P* (ε1 → κ ε1, γ → κ γ, m0 → m0/κ, Bi unchanged), p = κ p_1D,
  with κ = p̄/θ̄ of the plate's faces: 1 (every pair held), (1 − 2ν)/(1 − ν) (one pair
  free: plate3d sides or ends, plate2d plane strain with free ends, or generalized plane
  strain with constrained ends), 1 − 2ν (plate3d both free, generalized with free ends).
  The returned scene is that 1-D model (``model = "fe"``, the plate's ``cells``), which the
  ordinary planner can coarsen further;
* otherwise (unilateral walls: lift-off changes p̄, docs/plate3d.md §6; or fields asked
  for: the local P(y, z) is the point) the plate model itself.

This module only decides; the planner (``model = "auto"``) does not call it yet.
"""

from __future__ import annotations

from dataclasses import dataclass

from fe_frog.config.scene import Scene

__all__ = ["Tier", "cheapest_tier", "plate_kappa"]

#: Keys of a plate scene that a 1-D scene does not take.
_PLATE_KEYS = ("aspect", "H", "ends", "plate_mesh", "mesh_h", "mesh_h_corner", "mesh_h_wall",
               "mesh_cell", "mesh_nz", "shape_tol", "contact_tol", "heat_solver",
               "elastic_solver", "ksp_rtol", "plane", "width_aspect", "W", "sides",
               "mesh_ny")  # fmt: skip


@dataclass(frozen=True)
class Tier:
    """The chosen model: its scene, the factor p_plate = p_factor · p_model, and why."""

    scene: Scene
    p_factor: float
    exact: bool
    why: str


def plate_kappa(scene: Scene) -> float:
    """p̄/θ̄ of the plate scene with bilateral walls (every θ), from its held faces."""
    v = scene.values
    nu = scene.params.nu1
    one, two = (1.0 - 2.0 * nu) / (1.0 - nu), 1.0 - 2.0 * nu
    if v["model"] == "plate3d":
        free = (v["sides"] or "free") == "free", v["ends"] == "free"
        return (1.0, one, two)[sum(free)]
    if v["model"] == "plate2d":
        gen = v["plane"] == "generalized"
        if v["ends"] == "free":
            return two if gen else one
        return one if gen else 1.0
    raise ValueError(f"model = {v['model']!r} is not a plate model")


def cheapest_tier(scene: Scene) -> Tier:
    """The cheapest model that gives ``scene``'s answer (see the module docstring)."""
    v = scene.values
    if v["model"] not in ("plate2d", "plate3d"):
        return Tier(scene, 1.0, True, f"model = {v['model']!r} is not a plate model")
    if v["contact"] != "bilateral":
        return Tier(scene, 1.0, True, "unilateral walls: lift-off at the edges changes p̄ "
                    "(docs/plate3d.md §6), no cheaper tier is exact")  # fmt: skip
    if "fields" in v["outputs"] and v["fields"]:
        return Tier(scene, 1.0, True, "fields are asked for: the local P and θ need the "
                    "plate model")  # fmt: skip
    k = plate_kappa(scene)
    g = scene.groups
    given = {key: val for key, val in scene.given().items() if key not in _PLATE_KEYS}
    for key in ("m", "F_star", "lambda1", "alpha_T"):  # SI forms: replaced by the groups
        given.pop(key, None)
    given.update({"model": "fe", "eps1": k * g["eps1"], "gamma": k * g["gamma"],
                  "m0": g["m0"] / k, "Bi": g["Bi"]})  # fmt: skip
    one_d = Scene(given, source=scene.source)
    why = (f"bilateral frictionless walls: p̄ = κ θ̄ for every θ with κ = {k:.6g} "
           f"(docs/plate3d.md §3), so the global dynamics are the 1-D model's with "
           f"P* -> κ P*; p_plate = κ p_1D (exact on tensor meshes, a discretization "
           f"error otherwise)")  # fmt: skip
    return Tier(one_d, k, True, why)
