"""Sizing the plate tier on a gmsh mesh (fe_frog/analysis/plate_sizing.py, docs/plate3d.md §6).

On a gmsh mesh the layer's ``cells`` do not make the plate's mesh: the plan maps them onto
the size that resolves the thickness (``mesh_h`` = 2/cells, the bulk size of the graded
mesh), keeps a size the user set and says when it is coarser than the layer needs, and
caps the in-plane refinement by the gmsh mesh's estimated dofs. Checked: the planned run
against a finer gmsh run, the warning, the dofs estimate against a mesh gmsh makes.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_plate_layer_error import _p_series
from test_plate_sizing import PLATE, _max_p, _series

from fe_frog.analysis.planner import plan_scene
from fe_frog.analysis.plate_sizing import MAX_DOFS, gmsh_dofs
from fe_frog.config.scene import Scene
from fe_frog.run import lift_off_samples

#: the structured tests' scene (H = L, unilateral, free ends, lifts off at τ = 0) on gmsh
GMSH = {**PLATE, "plate_mesh": "gmsh", "accuracy_rtol": 0.05}


@pytest.mark.mpi
def test_the_gmsh_plate_takes_its_thickness_size_from_the_layer(comm):
    """rtol = 0.05: the layer is planned as 16 cells, bdf2, dt = 0.05, so mesh_h = 2/16 =
    0.125 (the default 0.1 and mesh_h_corner 0.02 otherwise); the in-plane levels start from
    it and level 0 fits. The run's max p against the gmsh run with every size / 2 and dt / 2:
    observed 2.02e-3 (its P series 2.02e-3), against sizes / 8 and dt / 8: 2.67e-3 (the
    finer two differ by 6.6e-4). Reproduce: the plan of ``GMSH`` and ``_p_series`` of the
    planned and halved scenes (1 rank; the plan 0.7 s, the runs 0.1 and 0.3 s)."""
    plan = plan_scene(Scene.from_dict(GMSH), comm=comm, lift_off=lift_off_samples)
    sc = plan.scene
    assert sc["model"] == "plate2d" and sc["plate_mesh"] == "gmsh"
    cells = plan.choice["cells"]
    assert plan.choice["mesh_h"] == pytest.approx(2.0 / cells) == sc["mesh_h"]
    assert sc["mesh_h_corner"] <= sc["mesh_h"]
    assert not any("gmsh plate mesh" in w or "not met" in w for w in plan.warnings), plan.warnings
    assert any(f"mesh_h = {2.0 / cells:g} (2/cells" in r for r in plan.reasoning)
    levels = plan.tier["sizing"]["levels"]
    assert levels[0]["mesh_h"] == pytest.approx(2.0 / cells)  # refinement only divides it
    assert all(lv["mesh_h"] <= 2.0 / cells for lv in levels)
    a = _p_series(comm, sc)
    half = {"mesh_h": sc["mesh_h"] / 2, "mesh_h_corner": sc["mesh_h_corner"] / 2,
            "dt": sc["dt"] / 2}  # fmt: skip
    finer = _p_series(comm, sc.replace(**half))
    assert _max_p(a, finer) <= GMSH["accuracy_rtol"]  # observed 2.0e-3
    assert _series(a, finer) <= GMSH["accuracy_rtol"]  # observed 2.0e-3


def test_a_gmsh_size_coarser_than_the_layer_needs_is_reported_and_kept():
    """mesh_h = 0.25 as given, where the layer needs 2/16 = 0.125: kept, and the plan says
    rtol is not met through the thickness with both numbers; a finer given mesh_h has no
    such warning; a given mesh_h_corner above 2/cells holds mesh_h at it (the scene keeps
    mesh_h_corner <= mesh_h), said so; a default mesh_h_corner above the mapped mesh_h is
    brought down to it."""
    plan = plan_scene(Scene.from_dict({**GMSH, "mesh_h": 0.25}))
    cells = plan.choice["cells"]
    assert plan.scene["mesh_h"] == 0.25 and "mesh_h" not in plan.choice
    assert 0.25 > 2.0 / cells
    assert any(
        w.startswith(
            "accuracy.rtol is not met through the thickness: mesh_h = 0.25 > "
            f"2/cells = {2.0 / cells:g}"
        )
        for w in plan.warnings
    ), plan.warnings
    assert "NOT met" in plan.one_line()
    plan = plan_scene(Scene.from_dict({**GMSH, "mesh_h": 0.05}))
    assert not any("through the thickness" in w for w in plan.warnings)
    # a corner size given above 2/cells: mesh_h may not go below it (the scene's rule)
    plan = plan_scene(Scene.from_dict({**GMSH, "cells": 32, "mesh_h_corner": 0.1}))
    assert plan.scene["mesh_h"] == 0.1 == plan.choice["mesh_h"] > 2.0 / 32
    assert any(
        "through the thickness: mesh_h = 0.1 > 2/cells = 0.0625" in w
        and "mesh_h_corner = 0.1 as given" in w
        for w in plan.warnings
    ), plan.warnings
    plan = plan_scene(Scene.from_dict({**GMSH, "cells": 128}))  # 2/128 < the default 0.02
    assert plan.scene["mesh_h"] == plan.scene["mesh_h_corner"] == pytest.approx(2 / 128)
    assert not any("through the thickness" in w for w in plan.warnings)
    # the gmsh box takes the same keys (fe_frog/models/plate3d/model.py, box_mesh)
    box = {**{k: v for k, v in GMSH.items() if k != "plane"}, "width_aspect": 1.0}
    plan = plan_scene(Scene.from_dict(box))
    assert plan.scene["model"] == "plate3d"
    assert plan.scene["mesh_h"] == pytest.approx(2.0 / plan.choice["cells"])
    assert not any("gmsh plate mesh" in w for w in plan.warnings)


@pytest.mark.mpi
def test_the_gmsh_dofs_estimate_and_the_in_plane_cap(comm):
    """The size field's dofs estimate against the mesh gmsh makes (2-D, mesh_h 0.025,
    mesh_h_corner 0.005: observed 12 292 against 12 652 elastic dofs, −2.8 %; asserted
    within 10 %), and the in-plane cap applies to gmsh: mesh_h = mesh_h_corner = 0.006 as
    given, refined by 2 is estimated above 2 × 10⁵ elastic dofs, so no static solve is
    made and the plan says so (estimated 533 334 at 0.003; 133 334 at 0.006). Before the
    estimate a gmsh mesh had no dofs cap, only the 3 doublings."""
    from fe_frog.models.plate2d.mesh import PlateMeshSpec, gmsh_plate

    sc = Scene.from_dict({**GMSH, "model": "plate2d"})
    msh, _ = gmsh_plate(comm, PlateMeshSpec(1.0, 0.025, 0.005))
    true = 2 * msh.topology.index_map(0).size_global
    est = gmsh_dofs(sc, 0.025, 0.005, None)
    assert abs(est - true) <= 0.1 * true, (est, true)
    assert (
        gmsh_dofs(sc, 0.003, 0.003, None) > MAX_DOFS["plate2d"] > gmsh_dofs(sc, 0.006, 0.006, None)
    )
    plan = plan_scene(Scene.from_dict({**GMSH, "mesh_h": 0.006, "mesh_h_corner": 0.006}), comm=comm,
                      lift_off=lift_off_samples)  # fmt: skip
    assert plan.scene["mesh_h"] == 0.006 and plan.scene["mesh_h_corner"] == 0.006
    assert any("passes the cap of 200,000 elastic dofs" in w for w in plan.warnings)
    assert np.isnan(plan.predicted_error["p_max"])
