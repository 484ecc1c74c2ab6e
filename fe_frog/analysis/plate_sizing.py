"""Sizing the plate tier to ``accuracy.rtol`` (docs/plate3d.md §6, "sizing the plate tier").

Where the planner keeps a plate model (plate2d, plate3d), its discretization is sized in two
parts, each with its own share of rtol (:data:`SHARE_XT`, :data:`SHARE_IN`):

1. **through the thickness and in time** (cells, scheme, dt). The plate's x-discretization
   and time stepping solve the 1-D heat problem of the κ-scaled layer (exactly so for
   bilateral walls on a tensor mesh, docs/plate3d.md §3), so the layer scene is planned by
   the 1-D planner (:func:`fe_frog.analysis.planner.plan_scene`, FE P1: the plate models
   take degree 1 and the FE schemes be, bdf2, sdirk2) for ``SHARE_XT × rtol``, and its
   cells, scheme and dt go to the plate, each only where the scene did not set it. On a
   gmsh mesh ``cells`` does not make the plate's mesh: the size that resolves the thickness
   does, ``mesh_h`` (the graded mesh's bulk size, its coarsest), which is set to 2/cells
   (the layer's P1 spacing on (-L, L): θ varies across the whole thickness), not below a
   corner or wall size the scene set; a default ``mesh_h_corner`` (``mesh_h_wall``) above
   it comes down to it. A ``mesh_h`` that stays above 2/cells (as given) is the warning
   "accuracy.rtol is not met through the thickness" (:func:`_gmsh_x_keys`).
2. **in the plane of the wall** (``mesh_nz``, plate3d also ``mesh_ny``; gmsh: ``mesh_h``,
   ``mesh_h_corner``, ``mesh_h_wall``; a structured mesh graded by ``mesh_edge_zone``:
   ``mesh_edge_h``): the lift-off band at the free edges. The lift-off
   hook (:func:`fe_frog.models.plate2d.liftoff.layer_samples`) runs the layer on the
   planned x-nodes and steps, screens its θ(x) of every step for bilateral tension, and
   solves the static unilateral contact at the (at most 16) worst steps on the plate's
   in-plane mesh and on meshes refined by 2 (the in-plane counts ×2, or the gmsh sizes /2;
   graded: ``mesh_edge_h`` /2 at the same zone and far cells, the levels of §6).
   The in-plane estimate of level j is e_j = max_{i>j} max_k |p̄_i(θ_k) − p̄_j(θ_k)| /
   max_τ κ p_1D over the finer levels i solved (computed, not fitted: the difference to the
   next level, and to the screening level when that is finer), and it bounds the error in
   max p as well. The steps are screened for tension on level 1 (the next finer mesh), or
   finer when level 1 shows none (a mesh too coarse to see the edges does not lift off).
   Refinement stops at the first level with :data:`FACTOR` × e ≤ ``SHARE_IN × rtol``, or
   at the cap (the finest static mesh the scene's refined :data:`MAX_REFINE` times, at most
   :data:`MAX_DOFS` elastic dofs; on gmsh the dofs estimated from the size field before
   meshing, :func:`gmsh_dofs`), which is then a warning that rtol is not met. The levels
   only divide the sizes, so none is coarser across the thickness than part 1 set.
   ż and the period: the layer once more with κ → κ (1 + e), as for the inexact tier.

Where the x/time part does not carry over (:func:`not_sizable`: the wall shear, an open
gap's own exchange, a pressure-dependent exchange, conducting or differing walls) the
scene's discretization is kept and the plan says why. This module imports no DOLFINx.
"""

from __future__ import annotations

import math

import numpy as np

from fe_frog.config.scene import Scene
from fe_frog.core.grading import edge_h, structured_lines
from fe_frog.core.parameters import ParameterError

__all__ = ["FACTOR", "GMSH_GRADING", "GMSH_NODES_PER_INTEGRAL", "MAX_DOFS", "MAX_REFINE",
           "SHARE_IN", "SHARE_XT", "given_in_plane", "gmsh_dofs", "not_sizable",
           "size_plate"]  # fmt: skip

#: The share of accuracy.rtol for the time + thickness discretization (the 1-D planner).
SHARE_XT = 0.5
#: The share of accuracy.rtol for the in-plane mesh (the lift-off band).
SHARE_IN = 0.5
#: Safety factor on the in-plane estimate: the same as the inexact tier's (tier_error.FACTOR)
FACTOR = 2.0
#: The finest static mesh is the scene's refined this many times by 2 (so a plan refines it at
#: most MAX_REFINE − 1 times: the estimate of a level needs the next).
MAX_REFINE = 3
#: The cap on the elastic dofs of the finest static mesh (a plan must stay cheap; a 3-D
#: direct factorization takes 1.4 GiB at 1e5 dofs, docs/plate3d.md §7).
MAX_DOFS = {"plate2d": 200_000, "plate3d": 100_000}
IN_PLANE_KEYS = ("mesh_nz", "mesh_ny", "mesh_h", "mesh_h_corner", "mesh_h_wall", "mesh_edge_h")


def not_sizable(scene: Scene) -> list[str]:
    """Why the 1-D layer's discretization does not carry over to the plate (empty: it does)."""
    v, why = scene.values, []
    if v["friction_shear"]:
        why.append("friction_shear (the wall shear loads the elastic problem, which the 1-D "
                   "layer does not have)")  # fmt: skip
    if v["contact"] == "unilateral" and (
            v["Bi_gap_law"] is not None or v["Bi_gap"] not in (None, scene.groups["Bi"])):
        why.append("Bi_gap or Bi_gap_law (the open edges exchange heat the layer does not see)")
    if isinstance(v["Bi_contact"], str | list):
        why.append(f"Bi_contact = {v['Bi_contact']!r} (an exchange of the local P)")
    if v["wall"] != "sink" or v["wall_right"] is not None:
        why.append("conducting or differing walls (wall, wall_right)")
    if v["heat_partition"] == "contact":
        why.append("heat_partition = 'contact'")
    return why


def _lifts_off(plate: Scene) -> bool:
    """Unilateral walls with a free face pair that meets them (the edges can open)."""
    from fe_frog.analysis.tiers import _faces

    if plate["contact"] != "unilateral":
        return False
    free = _faces(plate, plate["model"])
    return any(free if plate["model"] == "plate3d" else free[1:])


def _lines(plate: Scene) -> dict:
    """The node lines of a structured plate mesh (equal or graded), as the meshes make them."""
    from fe_frog.analysis.tiers import _width

    v, L = plate.values, plate.params.L
    A = v["H"] / L if v["H"] is not None else float(v["aspect"])
    three = plate["model"] == "plate3d"
    return structured_lines(v, plate["model"], A, _width(plate) if three else None)


def _counts(plate: Scene) -> dict:
    """The in-plane equal-cell counts (mesh_nz, plate3d mesh_ny) of a structured plate mesh.

    As the mesh makers default them; a direction graded by mesh_edge_zone has none.
    """
    v, lines = plate.values, _lines(plate)
    out = {"mesh_nz": lines["z"].size - 1}
    if plate["model"] == "plate3d":
        out["mesh_ny"] = lines["y"].size - 1
    if v["mesh_edge_zone"] > 0.0:  # graded toward the free faces: those take mesh_edge_h
        if v["ends"] == "free":
            out.pop("mesh_nz")
        if (v["sides"] or "free") == "free":
            out.pop("mesh_ny", None)
    return out


#: The distance (by L) over which a gmsh plate mesh grows from its corner/wall size to mesh_h
#: (``grading`` of fe_frog/models/plate2d/mesh.py and plate3d/mesh.py).
GMSH_GRADING = 0.5
#: Nodes of a gmsh mesh per ∫ h(x)^-d dV of its size field, measured on the plate meshes at
#: their finest checked sizes (2-D: 24 674 nodes for mesh_h 0.0125, mesh_h_corner 0.0025,
#: H = L: 1.20; 3-D: 18 454 for h 0.0625, h_corner 0.02, W = H = L: 0.99). Coarse meshes have
#: relatively more boundary nodes (up to 1.5× and 2.4× this), far below the dofs cap.
GMSH_NODES_PER_INTEGRAL = {"plate2d": 1.2, "plate3d": 1.0}


def _axis(a: float, hmin: float) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints and widths of a quadrature grid on (0, a), graded to both ends."""
    d = np.geomspace(min(hmin, a / 8) / 8, a / 2, 40)
    s = np.unique(np.concatenate([np.linspace(0.0, a, 81), d, a - d]))
    return 0.5 * (s[1:] + s[:-1]), np.diff(s)


def gmsh_dofs(plate: Scene, h: float, hc: float, hw: float | None) -> int:
    """The estimated elastic dofs (P1) of the gmsh plate mesh with these sizes.

    ∫ h(x)^-d dV of the mesh's size field (midpoint rule on a graded grid) times
    :data:`GMSH_NODES_PER_INTEGRAL`, times d: the dofs before meshing (the in-plane cap).
    """
    from fe_frog.analysis.tiers import _width

    v, three = plate.values, plate["model"] == "plate3d"
    A = v["H"] / plate.params.L if v["H"] is not None else float(v["aspect"])
    dim = 3 if three else 2
    hmin = min(h, hc, hw if hw is not None else h)
    # the distance to the nearer wall, 1 − |x| on (0, 1): the two halves are alike
    lengths = [1.0, A] + ([_width(plate)] if three else [])
    axes = [_axis(a, hmin) for a in lengths]
    grid = np.meshgrid(*[a[0] for a in axes], indexing="ij", sparse=True)
    vol = 2.0
    for w in np.meshgrid(*[a[1] for a in axes], indexing="ij", sparse=True):
        vol = vol * w
    # the distance to the corners (3-D: the wall edges), from the wall and the nearest end/side
    edge = np.minimum(grid[1], A - grid[1])
    if three:
        edge = np.minimum(edge, np.minimum(grid[2], lengths[2] - grid[2]))
    d_c = np.sqrt(grid[0] ** 2 + edge**2)

    def threshold(d, size):
        return size + (h - size) * np.clip(d / GMSH_GRADING, 0.0, 1.0)

    size = threshold(d_c, hc)
    if hw is not None and hw < h:
        size = np.minimum(size, threshold(grid[0], hw))
    nodes = GMSH_NODES_PER_INTEGRAL[plate["model"]] * float(np.sum(vol / size**dim))
    return math.ceil(dim * nodes)


def _gmsh_x_keys(scene: Scene, plate: Scene, cells: int) -> tuple[dict, str | None]:
    """The gmsh sizes that resolve the thickness as the layer's ``cells`` do, and a warning.

    The size field of a gmsh plate mesh (fe_frog/models/plate2d/mesh.py, plate3d/mesh.py: the
    Min of two Threshold fields) grows from ``mesh_h_corner`` at the wall corners (3-D: the
    wall edges) and ``mesh_h_wall`` on the walls to ``mesh_h`` at :data:`GMSH_GRADING` from
    them, so the bulk |x| < 1 − 0.5 has ``mesh_h``, the coarsest size (the scene keeps the
    other two at or below it). The 1-D layer's error lives across the whole thickness (θ
    varies across it), so ``mesh_h`` is set to 2/cells (the layer's uniform P1 spacing on
    (-L, L)), not below a corner or wall size the scene set, and a corner or wall size the
    scene did not set is brought down to it. Where ``mesh_h`` stays above 2/cells, the
    warning says so.
    """
    v, need, keys = plate.values, 2.0 / cells, {}
    given = {k: v[k] for k in ("mesh_h_corner", "mesh_h_wall")
             if k in scene.explicit and v[k] is not None}  # fmt: skip
    if "mesh_h" not in scene.explicit:
        keys["mesh_h"] = max([need, *given.values()])
    h = keys.get("mesh_h", v["mesh_h"])
    for k in ("mesh_h_corner", "mesh_h_wall"):
        if k not in given and v[k] is not None and v[k] > h:
            keys[k] = h
    if h <= need * (1.0 + 1e-9):
        return keys, None
    held = [f"{k} = {val:g}" for k, val in given.items() if val > need]
    why = ("mesh_h as given" if "mesh_h" in scene.explicit else
           " and ".join(held) + " as given, and mesh_h may not be below "
           + ("them" if len(held) > 1 else "it"))  # fmt: skip
    return keys, (f"accuracy.rtol is not met through the thickness: mesh_h = {h:g} > 2/cells "
                  f"= {need:g}, the layer's x-spacing for its share of rtol ({why})")  # fmt: skip


def _refined(plate: Scene, j: int) -> tuple[dict, int | None]:
    """The in-plane keys of level j (the scene's mesh refined j times by 2) and its dofs."""
    f = 2**j
    if plate["plate_mesh"] == "structured":
        keys = {k: n * f for k, n in _counts(plate).items()}
        if plate["mesh_edge_zone"] > 0.0:  # graded: the zone's cells halved, zone and far
            keys["mesh_edge_h"] = edge_h(plate.values) / f  # cells kept (the §6 levels)
        nodes = math.prod(a.size for a in _lines(plate.replace(**keys)).values())
        return keys, (3 if plate["model"] == "plate3d" else 2) * nodes
    v = plate.values
    keys = {"mesh_h": v["mesh_h"] / f, "mesh_h_corner": v["mesh_h_corner"] / f}
    if v["mesh_h_wall"] is not None:
        keys["mesh_h_wall"] = v["mesh_h_wall"] / f
    # gmsh: the dofs are known after meshing only; the cap uses the size field's estimate
    return keys, gmsh_dofs(plate, keys["mesh_h"], keys["mesh_h_corner"], keys.get("mesh_h_wall"))


def _plan_xt(scene: Scene, kappa: float, rtol: float, safety, models_path, comm, plan_scene):
    """The 1-D planner's plan of the κ-scaled layer for SHARE_XT × rtol (None: none fits)."""
    from fe_frog.analysis.tiers import _one_d_keys

    keys = {**_one_d_keys(scene, kappa, "auto"), "accuracy_rtol": SHARE_XT * rtol}
    if "degree" not in scene.explicit:
        keys["degree"] = 1  # the plate models are P1
    # costed on the Python loop: the plate runs Python/PETSc stages, not the compiled loop
    keys["engine"] = "python"
    try:
        return plan_scene(scene.replace(**keys), safety=safety, models_path=models_path,
                          allowed=("fe",), comm=comm), None  # fmt: skip
    except ParameterError as exc:
        return None, str(exc)


def size_plate(comm, scene: Scene, tier, est, head: list[str], rtol: float, quantities,
               *, safety, models_path, hook, cycles, plan_scene, gps=None) -> dict:  # fmt: skip
    """The plan of a plate tier, sized to ``rtol`` where it can be (see the module docstring).

    Returns the keyword arguments of :class:`fe_frog.analysis.planner.Plan` (the planner
    makes it: this module does not import the planner, which imports it).

    Args:
        comm: the communicator (the hook's solves are collective).
        scene: the scene as given.
        tier: the plate tier (:class:`fe_frog.analysis.tiers.Tier`, a plate model).
        est: the inexact layer's estimate (or None), kept in the report.
        head: the reasoning so far (the tier and the tiers not taken).
        rtol: the scene's accuracy.rtol.
        quantities: the scene's accuracy.quantities.
        safety: the 1-D planner's safety factor.
        models_path: the 1-D planner's error models (None: the packaged ones).
        hook: the lift-off hook, or None (then the in-plane mesh is not sized).
        cycles: :func:`fe_frog.analysis.planner.limit_cycle_quantities`.
        plan_scene: :func:`fe_frog.analysis.planner.plan_scene` (passed in, as ``cycles``).
        gps: the generalized plane-strain section's estimate (or None), kept in the report.
            Where the tier is that (inexact) section, its discretization is sized for the
            rest of rtol, (1 − tier_error.SHARE) × rtol.
    """
    from fe_frog.analysis.tier_error import SHARE
    from fe_frog.analysis.tiers import plate_kappa

    plate = tier.scene
    report = {**tier.report(), "estimate": est, "gps_estimate": gps}
    req = {"quantities": quantities, "rtol": rtol, "safety": safety}
    if not tier.exact:  # the section's model error has SHARE × rtol (analysis/tier_gps.py)
        rtol *= 1.0 - SHARE
    reasons = not_sizable(plate)
    if reasons:
        return dict(scene=plate, choice=dict(tier.keys),
                    predicted_error={q: math.nan for q in quantities}, predicted_solve_s=math.nan,
                    requested=req, reasoning=head,
                    warnings=["the plate tier is not sized with " + "; ".join(reasons)
                              + ": the discretization (cells, the mesh keys, scheme, dt) is "
                              "the scene's, and accuracy.rtol is not checked"],
                    tier=report)  # fmt: skip
    k = plate_kappa(scene)
    lines, warnings, choice = [], [], dict(tier.keys)
    lines.append(f"sizing the plate tier: {SHARE_XT:g} × rtol for time and thickness (the "
                 f"κ-scaled 1-D layer, κ = {k:.4g}, by the 1-D planner), {SHARE_IN:g} × rtol "
                 "for the in-plane mesh (static lift-off solves, refined by 2)")  # fmt: skip
    # ---------------------------------------------------------------- time and thickness
    xt, err = _plan_xt(scene, k, rtol, safety, models_path, comm, plan_scene)
    gmsh = plate["plate_mesh"] == "gmsh"
    if xt is None:
        xt_pred = {q: math.inf for q in quantities}
        warnings.append(f"accuracy.rtol is not met: time and thickness (cells, scheme, dt) "
                        f"as given, and the 1-D planner finds none for {SHARE_XT:g} × rtol: "
                        f"{err}")  # fmt: skip
    else:
        xt_pred = dict(xt.predicted_error)
        warnings += [f"time and thickness (the layer's 1-D plan): {w}" for w in xt.warnings]
        carry = {key: xt.choice[key] for key in ("cells", "scheme", "dt")
                 if key not in scene.explicit}  # fmt: skip
        kept = [key for key in ("cells", "scheme", "dt") if key in scene.explicit]
        c, x_line = xt.choice, ""
        if gmsh:  # cells does not make a gmsh mesh: its sizes resolve the thickness instead
            x_keys, x_warn = _gmsh_x_keys(scene, plate, c["cells"])
            carry.update(x_keys)
            x_line = ("; gmsh mesh across the thickness: "
                      + (", ".join(f"{key} = {val:g}" for key, val in x_keys.items()) or "none set")
                      + f" (2/cells = {2.0 / c['cells']:g})")  # fmt: skip
            if x_warn:
                warnings.append(x_warn)
        choice.update(carry)
        plate = plate.replace(**carry)
        lines.append(f"time and thickness: the layer planned as fe P1 {c['cells']} cells, "
                     f"{c['scheme']}, dt = {c['dt']:.4g}, predicted "
                     + ", ".join(f"{q} {e:.2e}" for q, e in xt_pred.items())
                     + (f" (kept as given: {', '.join(kept)})" if kept else "")
                     + x_line)  # fmt: skip
    # ---------------------------------------------------------------- in-plane
    sizing = {"shares": {"time_x": SHARE_XT, "in_plane": SHARE_IN}, "time_x": xt_pred}
    in_q = {q: 0.0 for q in quantities}
    if not _lifts_off(plate):
        lines.append("in-plane: nothing lifts off (bilateral walls, or every face pair that "
                     "meets the walls held), so p̄ = κ θ̄ on every mesh (§3): no in-plane "
                     "error in p̄")  # fmt: skip
    elif hook is None:
        in_q = {q: math.nan for q in quantities}
        warnings.append("the in-plane mesh is not sized (no lift-off hook given to the "
                        "planner): accuracy.rtol is not checked for the lift-off band")
    else:
        plate, in_q, more = _size_in_plane(comm, scene, plate, k, rtol, quantities, hook, cycles,
                                           lines, warnings, tier.keys)  # fmt: skip
        choice.update(more["keys"])
        sizing.update(more)
    pred = {q: xt_pred[q] + in_q[q] for q in quantities}
    sizing["in_plane_estimate"] = in_q
    report["sizing"] = sizing
    return dict(scene=plate, choice=choice, predicted_error=pred, predicted_solve_s=math.nan,
                requested=req, reasoning=head + lines, warnings=warnings,
                tier=report)  # fmt: skip


def given_in_plane(scene: Scene, tier_keys: dict) -> list[str]:
    """The in-plane keys of the tier's mesh that the scene set (the sizing keeps them).

    ``tier_keys``: the tier's changes to the scene (:attr:`fe_frog.analysis.tiers.Tier.keys`).
    A key the tier resets to None is not the tier's: the box's ``mesh_ny`` for a plate2d
    section. The x-y section of a box with its ends held takes the box's ``mesh_ny`` as
    its ``mesh_nz`` (the one key a tier maps onto another, ``tiers.cheapest_tier``), so
    there ``mesh_nz`` is given when ``mesh_ny`` was.
    """
    given = []
    for key in IN_PLANE_KEYS:
        if key in tier_keys and tier_keys[key] is None:
            continue
        source = "mesh_ny" if key == "mesh_nz" and "mesh_nz" in tier_keys else key
        if source in scene.explicit:
            given.append(key)
    return given


def _size_in_plane(comm, scene, plate, k, rtol, quantities, hook, cycles, lines, warnings,
                   tier_keys):  # fmt: skip
    """Refine the in-plane mesh until FACTOR × e ≤ SHARE_IN × rtol (or the cap)."""
    from fe_frog.analysis.tier_error import _rel, _run_scene
    from fe_frog.analysis.tiers import _one_d_keys

    fixed = given_in_plane(scene, tier_keys)
    budget = SHARE_IN * rtol
    cap = MAX_DOFS[plate["model"]]

    def scene_of(j):
        return plate.replace(**_refined(plate, j)[0])

    def over_cap(j):
        dofs = _refined(plate, j)[1]
        return j > MAX_REFINE or (dofs is not None and dofs > cap)

    if over_cap(1):
        warnings.append(f"accuracy.rtol is not checked in the plane: the in-plane mesh refined "
                        f"by 2 passes the cap of {cap:,} elastic dofs, so no estimate is made")
        return scene_of(0), {q: math.nan for q in quantities}, {"keys": {}, "levels": []}
    base = _run_scene(scene, {**_one_d_keys(scene, k, "fe"), "dt": plate["dt"]}, scene_of(0))
    # the steps are screened for bilateral tension on level 1, the next finer mesh (a coarse
    # in-plane mesh may not see the edges' tension at all), else on the next, up to the cap
    for screen in range(1, MAX_REFINE + 1):
        if over_cap(screen):
            break
        seq, pbar, es, capped = [screen], {}, {}, []

        def refine(solved, run, seq=seq, pbar=pbar, es=es, capped=capped):
            pbar[seq[len(solved) - 1]] = solved[-1]
            p_max = k * float(np.max(run["p"]))
            j = 0
            while j + 1 in pbar and j in pbar:
                # against every finer level solved (the screening level too): two coarse
                # levels that both miss the lift-off agree with each other
                es.setdefault(j, max(float(np.max(np.abs(pbar[i] - pbar[j])))
                                     for i in pbar if i > j) / p_max)  # fmt: skip
                if FACTOR * es[j] <= budget or fixed:
                    return None
                j += 1
            nxt = min(i for i in range(MAX_REFINE + 2) if i not in pbar)
            if over_cap(nxt):
                capped.append(nxt)
                return None
            seq.append(nxt)
            return scene_of(nxt)

        out = hook(comm, scene_of(screen), base, samples=16, refine=refine)
        if out["steps_in_tension"] > 0:
            break
    if out["steps_in_tension"] == 0:
        lines.append(f"in-plane: none of the layer's {out['tau'].size} states puts the "
                     f"bilateral plate in tension up to the in-plane mesh refined by "
                     f"{2**screen}: nothing lifts off, e = 0")  # fmt: skip
        return scene_of(0), {q: 0.0 for q in quantities}, {"keys": {}, "levels": []}
    cells_of = dict(zip(seq, out["levels_cells"], strict=True))
    # the levels solved, in order: 0, 1, ... and the screening level, which may lie beyond
    # a gap (screened on level 3, the estimate fitting on levels 0 and 1)
    solved = sorted(seq)
    es = [es[i] for i in sorted(es)]  # es[j]: level j against the finer ones (j = 0, 1, ...)
    out["levels_cells"] = [cells_of[i] for i in solved]
    # the chosen level: the first whose estimate fits, else the last with an estimate
    ok = [i for i, e in enumerate(es) if FACTOR * e <= budget]
    j = ok[0] if ok else max(len(es) - 1, 0)
    e = es[j] if es else math.inf
    chosen = scene_of(j)
    table = [{**_refined(plate, i)[0], "cells": cells_of[i],
              "e": (es[i] if i < len(es) else None)} for i in solved]  # fmt: skip
    desc = "; ".join(", ".join(f"{key} {val:g}" for key, val in _refined(plate, i)[0].items())
                     + f" ({row['cells']} cells): e = "
                     + (f"{row['e']:.2e}" if row["e"] is not None else "-")
                     for i, row in zip(solved, table, strict=True))  # fmt: skip
    # ż and the period: the layer with κ -> κ (1 + e), as for the inexact tier
    q_est = {q: e for q in quantities}
    if any(q != "p_max" for q in quantities) and math.isfinite(e):
        a = cycles(out["tau"], out["zdot"], out["p"])
        keys = {**_one_d_keys(scene, k * (1 + e), "fe"), "dt": plate["dt"]}
        pert = hook(comm, chosen, _run_scene(scene, keys, chosen), samples=0)
        b = cycles(pert["tau"], pert["zdot"], pert["p"])
        if "zdot_max" in q_est:
            q_est["zdot_max"] = _rel(float(np.max(pert["zdot"])), float(np.max(out["zdot"])))
        if "period" in q_est:
            fa, fb = math.isfinite(a["period"]), math.isfinite(b["period"])
            q_est["period"] = (_rel(b["period"], a["period"]) if fa and fb
                               else (0.0 if fa == fb else math.inf))  # fmt: skip
    est = FACTOR * max([e, *q_est.values()])
    keys = _refined(plate, j)[0]
    lines.append(f"in-plane: {out['steps_in_tension']} of the layer's {out['tau'].size} states "
                 f"put the bilateral plate in tension; {len(out['sample_pbar'])} static "
                 f"unilateral solves per mesh, e = max |Δp̄| / max p to the finer levels: {desc}; "
                 f"chosen " + ", ".join(f"{key} = {val:g}" for key, val in keys.items())
                 + f" with {FACTOR:g} × max(e, "
                 + ", ".join(f"{q} {v:.2e}" for q, v in q_est.items())
                 + f") = {est:.2e} {'<=' if est <= budget else '>'} {SHARE_IN:g} × rtol = "
                 f"{budget:.3g}" + (f" (kept as given: {', '.join(fixed)})" if fixed else ""))
    if est > budget:
        why = ("the in-plane keys are as given" if fixed else
               f"the cap ({MAX_REFINE} doublings or {cap:,} elastic dofs) is hit")
        warnings.append(f"accuracy.rtol is not met in the plane: the in-plane estimate "
                        f"{est:.2e} > {SHARE_IN:g} × rtol = {budget:.3g} ({why})")  # fmt: skip
    return chosen, {q: FACTOR * v for q, v in q_est.items()}, {
        "keys": keys if not fixed else {}, "levels": table, "estimate": est,
        "capped": bool(capped) and est > budget}
