"""Which tier a plate scene needs: the cheapest model that is exact for it (docs/plate3d.md §6).

A *plate scene* is a ``model = "auto"`` scene that sets one of
:data:`PLATE_GEOMETRY_KEYS` (``width_aspect``/``W``/``sides``/``mesh_ny``: the 3-D box;
otherwise ``plane``/``H``: the 2-D cross-section; ``aspect`` and ``ends``, which have
defaults and which ``fe-frog scene`` writes out for every scene, then give its height
and end faces but do not make a scene a plate scene by themselves), or a
``plate2d``/``plate3d`` scene. :func:`cheapest_tier` maps it to the cheapest model that
gives the same series (ż, p̄, θ at the walls) *exactly* (in the continuous problem; on
tensor meshes discretely, to round-off):

* **the κ-scaled 1-D layer**, when the wall pressure P is uniform for every θ(x) or only
  its mean matters. The plate models exchange heat uniformly where P is (one Bi, or one
  ``Bi_contact``, at every wall node in contact; ``Bi_gap``/``Bi_gap_law`` only at open
  nodes, which bilateral walls and all-or-nothing contact make all or none; insulated
  sides and ends; a ``heat_partition`` scales the local flux), so averaging the heat
  equation over the wall gives the 1-D heat problem for the mean θ̃(x) with the mean
  flux, and the tier is exact when

  - the walls are **bilateral** (frictionless): p̄ = κ θ̄ for every θ (the reciprocity
    identity, docs/plate3d.md §3), or
  - **every face pair is held** (plate3d sides and ends constrained; plate2d ends
    constrained, plane strain or generalized): θ = θ(x) stays θ(x), P is uniform and
    the contact is all-or-nothing, so even unilateral contact is the 1-D contact law;

  and no fields are asked for (the local P and θ are the plate model's point), the
  wall shear is off (``friction_shear``) and a pressure-dependent ``Bi_contact`` meets a
  uniform P (every face pair held, κ = 1: h(P) is then uniform). The layer is the 1-D
  model of a material with E1 → κ E1 (so P* → κ P*, ε1 → κ ε1, γ → κ γ, m0 → m0/κ, Bi
  unchanged, eqs. (10)-(12)): its SI series are the plate's, its non-dimensional p is p̄/κ;
* **plate2d in plane strain** for a box with one face pair held (any contact, lift-off
  included): with the sides held θ and u do not depend on y and the box is the x-z
  cross-section; with the ends held it is the x-y cross-section (``aspect`` = W/L, the
  sides as its ends). With ``friction_shear`` only the sides-held box is (the wall shear
  along z does not depend on y, and plate2d carries the same shear, tests/
  test_plate3d_shear.py); the ends-held one is loaded along z, across its x-y section;
* otherwise **the full model**. The cheaper tiers that are not exact (the 1-D layer with
  lift-off: p̄ exceeds κ θ̄ by the gap term of §3; generalized plane strain, the W → ∞
  limit of free sides) are named in :attr:`Tier.rejected` with the reason. For the 1-D layer
  with lift-off the tier carries its keys (:attr:`Tier.layer_keys`), and the planner
  estimates its error (:mod:`fe_frog.analysis.tier_error`: static plate solves for the
  layer's θ(x)) and takes it when the estimate is within its share of ``accuracy.rtol``.
  For a box with free sides (series only, no ``friction_shear``, no ``Bi_gap``/
  ``Bi_gap_law``, no pressure-dependent ``Bi_contact``) it carries the keys of the
  generalized plane-strain section (:attr:`Tier.gps_keys`), and where the layer is not
  taken the planner estimates the section's error against the box the same way (static
  solves of both for the layer's θ(x), :mod:`fe_frog.analysis.tier_gps`) and takes the
  section when that estimate fits; neither is offered for a box wide and high
  (``tier_error.WIDE_BOX``).

The planner (:func:`fe_frog.analysis.planner.plan_scene`) calls :func:`cheapest_tier` for a plate
scene and sizes the 1-D layer to ``accuracy.rtol`` as any 1-D scene. This module imports
no DOLFINx.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError

__all__ = ["PLATE_GEOMETRY_KEYS", "Tier", "cheapest_tier", "full_model", "is_plate_scene",
           "plate_kappa"]  # fmt: skip

#: Keys that make a ``model = "auto"`` scene a plate scene when set (the first four: the 3-D
#: box); all default to None.
PLATE_GEOMETRY_KEYS = ("width_aspect", "W", "sides", "mesh_ny", "plane", "H")
_KEYS_3D = PLATE_GEOMETRY_KEYS[:4]
#: The 3-D-only keys, reset when a tier is not plate3d.
_RESET_3D = {"width_aspect": None, "W": None, "sides": None, "mesh_ny": None}
#: the graded structured mesh's keys at their defaults (the 1-D layer has no plane to grade)
_RESET_GRADED = {"mesh_edge_zone": 0.0, "mesh_edge_h": None, "mesh_edge_hmax": 1.0}
_CELL_2D = {"hexahedron": "quadrilateral", "tetrahedron": "triangle", None: None}
#: Width of a plate3d scene without W or width_aspect (plate3d/model.py: DEFAULT_WIDTH_ASPECT).
_DEFAULT_WA = 4.0


@dataclass(frozen=True)
class Tier:
    """The chosen model for a plate scene and why.

    Attributes:
        scene: the scene to run (the 1-D layer of a ``model = "auto"`` scene keeps
            ``model = "auto"``: the planner sizes it).
        keys: the changes to the plate scene that make ``scene`` (``plate.replace(**keys)``).
        p_factor: p of the plate over p of ``scene``, each by its own P* (κ for the 1-D
            layer, 1 for a plate model).
        exact: the tier gives the plate's answer exactly (always, as chosen here).
        name: the tier in words, e.g. ``"the κ-scaled 1-D layer"``.
        full_model: the model the scene describes (``plate2d`` or ``plate3d``).
        why: the reason, one sentence.
        rejected: the cheaper tiers not taken, each with its reason.
        layer_keys: where the only obstacle to the 1-D layer is lift-off (unilateral walls,
            a free face pair), the changes that make the (inexact) κ-scaled layer; the
            planner estimates its error (:mod:`fe_frog.analysis.tier_error`). Else None.
        gps_keys: for a box with free sides whose only obstacle to the generalized
            plane-strain section (the x-z section, W -> ∞) is the finite width, the changes
            that make it (plate2d, ``plane = "generalized"``); the planner estimates its
            error (:mod:`fe_frog.analysis.tier_gps`). Else None.
    """

    scene: Scene
    keys: dict
    p_factor: float
    exact: bool
    name: str
    full_model: str
    why: str
    rejected: tuple[str, ...] = field(default=())
    layer_keys: dict | None = None
    gps_keys: dict | None = None

    def report(self) -> dict:
        """The tier as the planner report's ``tier`` section (JSON)."""
        return {"tier": self.name, "full_model": self.full_model, "exact": self.exact,
                "p_factor": self.p_factor, "why": self.why,
                "not_taken": list(self.rejected)}  # fmt: skip


def is_plate_scene(scene: Scene) -> bool:
    """``model = "auto"`` with one of :data:`PLATE_GEOMETRY_KEYS` set."""
    return scene["model"] == "auto" and any(scene[k] is not None for k in PLATE_GEOMETRY_KEYS)


def full_model(scene: Scene) -> str:
    """The plate model a scene describes: its own, or for ``auto`` plate3d/plate2d by its keys.

    Raises:
        ParameterError: 3-D keys (width, sides) together with ``plane``, or not a plate.
    """
    m = scene["model"]
    if m in ("plate2d", "plate3d"):
        return m
    if not is_plate_scene(scene):
        raise ParameterError(f"model = {m!r} with no plate geometry keys is not a plate scene")
    three = [k for k in _KEYS_3D if scene[k] is not None]
    if three and scene["plane"] is not None:
        raise ParameterError(
            f"plane = {scene['plane']!r} (the 2-D cross-section) and {', '.join(three)} (the "
            "3-D box) describe different plates; drop one of them"
        )
    return "plate3d" if three else "plate2d"


def _faces(scene: Scene, model: str) -> tuple[bool, bool]:
    """Which face pairs are free: (sides or the width, ends)."""
    v = scene.values
    ends_free = v["ends"] == "free"
    if model == "plate3d":
        return (v["sides"] or "free") == "free", ends_free
    return v["plane"] == "generalized", ends_free  # plane strain holds the width


def plate_kappa(scene: Scene) -> float:
    """p̄/θ̄ of the plate scene with bilateral walls (every θ), from its held faces."""
    nu = scene.params.nu1
    free = _faces(scene, full_model(scene))
    return (1.0, (1.0 - 2.0 * nu) / (1.0 - nu), 1.0 - 2.0 * nu)[sum(free)]


def _width(scene: Scene) -> float:
    v = scene.values
    if v["W"] is not None:
        return v["W"] / scene.params.L
    return float(v["width_aspect"]) if v["width_aspect"] is not None else _DEFAULT_WA


def _one_d_keys(scene: Scene, k: float, model: str) -> dict:
    """The changes that make the κ-scaled 1-D layer: E1 → κ E1 and the groups given as such."""
    v, g, p = scene.values, scene.groups, scene.params
    keys = {"model": model, **_RESET_3D, "plane": None, "H": None, **_RESET_GRADED}
    if k == 1.0:
        return keys
    keys.update({"E1": k * p.E1, "runaway_p": v["runaway_p"] / k})
    # a group given as such (or by default) is kept by Parameters.resolve: scale it; an SI
    # form (m, lambda1, F_star) scales with E1 by itself; Bi = L alpha_T / lambda1 does not
    if v["m"] is None:
        keys["eps1"] = k * g["eps1"]
    if v["lambda1"] is None:
        keys["gamma"] = k * g["gamma"]
    if v["F_star"] is None:
        keys["m0"] = g["m0"] / k
    return keys


def _make(scene: Scene, keys: dict) -> tuple[Scene, dict]:
    """The tier's scene and its effective changes (keys already at their value dropped)."""
    keys = {k: val for k, val in keys.items() if k == "model" or scene[k] != val}
    return scene.replace(**keys), keys


def cheapest_tier(scene: Scene) -> Tier:
    """The cheapest model that gives ``scene``'s answer exactly (see the module docstring).

    Args:
        scene: a plate scene (:func:`is_plate_scene`) or a ``plate2d``/``plate3d`` scene.
            For the latter the 1-D layer is ``model = "fe"`` on the plate's ``cells``.

    Raises:
        ParameterError: not a plate scene, or contradictory plate keys.
    """
    v = scene.values
    model = full_model(scene)
    auto = v["model"] == "auto"
    here = {} if not auto else {"model": model}
    k = plate_kappa(scene)
    free = _faces(scene, model)
    bilateral = v["contact"] == "bilateral"
    # no free face with edges on the walls (the generalized width is free but uniform)
    held = not any(free if model == "plate3d" else free[1:])
    fields = "fields" in v["outputs"] and v["fields"]
    not_1d = []
    if fields:
        not_1d.append("the κ-scaled 1-D layer: fields are asked for (the local P and θ need the "
                      "plate model; set outputs = ['series'] to allow it)")  # fmt: skip
    if v["friction_shear"]:
        not_1d.append("the κ-scaled 1-D layer: friction_shear puts the wall shear into the "
                      "elastic problem, which the 1-D layer does not have")  # fmt: skip
    hc = v["Bi_contact"]
    if isinstance(hc, str | list) and not (held and k == 1.0):
        not_1d.append(f"the κ-scaled 1-D layer: Bi_contact = {hc!r} is an exchange of the local "
                      "P, which is uniform only with every face pair held and κ = 1 (and the "
                      "layer's p is p̄/κ)")  # fmt: skip
    if not not_1d and (bilateral or held):
        if bilateral:
            why = (f"bilateral frictionless walls: p̄ = κ θ̄ for every θ, κ = {k:.6g} "
                   "(reciprocity, docs/plate3d.md §3), and the exchange is uniform, so the "
                   "wall-averaged plate is the 1-D layer with P* -> κ P*")  # fmt: skip
        else:
            why = (f"every face pair held: θ stays θ(x) and P uniform (κ = {k:.6g}), so the "
                   "plate is the 1-D layer with P* -> κ P*, unilateral contact included")
        why += "; it runs as E1 -> κ E1: SI series are the plate's, p = p̄/κ"
        one_d = _make(scene, _one_d_keys(scene, k, "auto" if auto else "fe"))
        return Tier(*one_d, k, True,
                    "the κ-scaled 1-D layer", model, why)  # fmt: skip
    lift = None
    if not not_1d:
        not_1d.append("the κ-scaled 1-D layer: unilateral walls with a free face pair lift off "
                      "at the edges, and the gap term raises p̄ above κ θ̄ (docs/plate3d.md §3, "
                      "§6: 5-8 % of p̄ in the static study at h = L/8); not exact, its error is "
                      "estimated where the planner has the lift-off hook")  # fmt: skip
        gap = v["Bi_gap_law"] is not None or v["Bi_gap"] not in (None, scene.groups["Bi"])
        if gap:  # docs/plate3d.md §6: an insulated gap made the error 5x the estimate
            not_1d[-1] += ("; its error is not estimated with Bi_gap or Bi_gap_law (the open "
                           "edges exchange differently, which the static estimate misses)")
        else:
            lift = _one_d_keys(scene, k, "auto" if auto else "fe")
    rejected = list(not_1d)
    sides_held = not free[0]
    if model == "plate3d" and not fields and free == (True, False) and v["friction_shear"]:
        rejected.append("plate2d, the x-y cross-section: friction_shear loads the box along z, "
                        "across that section, so θ and u depend on z")  # fmt: skip
    elif model == "plate3d" and not fields and free != (True, True):
        keys = {"model": "plate2d", **_RESET_3D, "mesh_cell": _CELL_2D[v["mesh_cell"]]}
        if sides_held:  # the x-z cross-section
            why = ("sides held (frictionless rollers): θ and u do not depend on y, so the box "
                   "is its x-z cross-section in plane strain, lift-off included")
            if v["friction_shear"]:
                why += ", and the wall shear along z with it (tests/test_plate3d_shear.py)"
        else:  # ends held: the x-y cross-section, the sides as its ends
            keys.update({"H": None, "aspect": _width(scene), "ends": v["sides"] or "free",
                         "mesh_nz": v["mesh_ny"]})  # fmt: skip
            why = ("ends held (frictionless rollers): θ and u do not depend on z, so the box "
                   "is its x-y cross-section in plane strain (aspect = W/L, the sides as its "
                   "ends), lift-off included")
        return Tier(*_make(scene, keys), 1.0, True,
                    "plate2d in plane strain", model, why, tuple(rejected), lift)  # fmt: skip
    gps = None
    if model == "plate3d" and not fields:
        no_gps = _no_gps(scene)
        rejected.append("plate2d, generalized plane strain: the W -> ∞ limit of free sides, "
                        f"not exact at W/L = {_width(scene):g} (docs/plate3d.md §6)"
                        + ("; " + "; ".join(no_gps) if no_gps else "; its error is estimated "
                           "where the planner has the lift-off hook"))  # fmt: skip
        if not no_gps and free[0]:
            gps = {"model": "plate2d", **_RESET_3D, "plane": "generalized",
                   "mesh_cell": _CELL_2D[v["mesh_cell"]]}  # fmt: skip
    why = ("no cheaper tier is exact for this scene" if not fields else
           "fields are asked for: the plate model writes them")  # fmt: skip
    return Tier(*_make(scene, here), 1.0, True, model, model, why,
                tuple(rejected), lift, gps)  # fmt: skip


def _no_gps(scene: Scene) -> list[str]:
    """Why the generalized plane-strain section of a free-sided box is not estimated."""
    v, why = scene.values, []
    if v["friction_shear"]:
        why.append("with friction_shear it also misses the side zones' edge couple "
                   "(docs/thermal-contact.md §6), so it is not offered")  # fmt: skip
    if v["Bi_gap_law"] is not None or v["Bi_gap"] not in (None, scene.groups["Bi"]):
        why.append("not offered with Bi_gap or Bi_gap_law (the side zones' open edges "
                   "exchange heat that the static estimate does not see)")  # fmt: skip
    if isinstance(v["Bi_contact"], str | list):
        why.append(f"not offered with Bi_contact = {v['Bi_contact']!r} (an exchange of the "
                   "local P(y, z), which the section has only at mid-width)")  # fmt: skip
    return why
