"""The graded structured meshes as scene keys (``mesh_edge_zone``, ``mesh_edge_h``,
``mesh_edge_hmax``; docs/plate3d.md §1, §6).

With ``plate_mesh = "structured"`` and ``mesh_edge_zone`` > 0 the plate3d box (y and z
toward free faces) and the plate2d section (z toward free ends) are built on the node lines
of the converged studies of docs/plate3d.md §6 (benchmarks/plate3d_regime_converged.py
``nodes``: ``edge_nodes`` of the quarter), mirrored to the whole box, x keeping the layer's
equal cells. Checked here: the nodes are exactly the study's, the bilateral identities of
§3 hold to round-off on them (p̄ = κ θ̄ statically, and the bilateral transient is the
κ-scaled 1-D model on the tensor mesh), the in-plane sizing refines them by halving
``mesh_edge_h`` and counts their dofs, and bad values are rejected naming the key.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

from fe_frog.config.scene import Scene
from fe_frog.core.grading import face_nodes, structured_lines
from fe_frog.core.parameters import ParameterError

ROOT = Path(__file__).resolve().parents[1]
NU = 0.3
K_ONE = (1.0 - 2.0 * NU) / (1.0 - NU)  # one face pair free
K_TWO = 1.0 - 2.0 * NU  # both free
GRADED = {"model": "plate3d", "plate_mesh": "structured", "contact": "bilateral",
          "mesh_edge_zone": 0.5}  # fmt: skip


def _study_nodes(Wa, A, level, nx):
    """The §6 regime study's quarter lines (its own helper) mirrored to the whole box, as
    benchmarks/plate3d_tier_converged.py ``box_mesh(..., full=True)`` mirrors them."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from plate3d_regime_converged import nodes
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    args = argparse.Namespace(nx=nx, zone=0.5, h_max=1.0)
    xs, ys, zs = nodes(Wa, A, level, args)
    return (xs, np.concatenate([ys, (Wa - ys[::-1])[1:]]),
            np.concatenate([zs, (A - zs[::-1])[1:]]))  # fmt: skip


def _global_lines(comm, msh):
    """The distinct coordinates of the mesh's nodes along each axis, over all ranks."""
    g = msh.geometry.x[: msh.geometry.index_map().size_local]
    allg = np.concatenate(comm.allgather(g))
    return [np.unique(np.round(allg[:, i], 12)) for i in range(3)], len(allg)


def wall_heated(x):
    return np.cosh(5.0 * x[0]) / np.cosh(5.0) * (1.0 + 0.3 * np.sin(x[1] + 2.0 * x[2]))


@pytest.mark.mpi
@pytest.mark.parametrize("Wa,A,level", [(2.0, 2.0, 8), (4.0, 1.0, 16), (1.0, 4.0, 8)])
def test_scene_builds_the_s6_study_nodes(comm, Wa, A, level):
    from fe_frog.models.plate3d.model import box_mesh

    nx = 8
    scene = Scene.from_dict({**GRADED, "cells": nx, "width_aspect": Wa, "aspect": A,
                             "mesh_edge_h": 1.0 / level})  # fmt: skip
    xs, ys, zs = _study_nodes(Wa, A, level, nx)
    lines = structured_lines(scene.values, "plate3d", A, Wa)
    for got, want in ((lines["x"], xs), (lines["y"], ys), (lines["z"], zs)):
        np.testing.assert_array_equal(got, want)
    longer = np.diff(ys if Wa >= A else zs)  # graded: the zone's cells, then larger ones
    assert longer.min() == pytest.approx(1.0 / level) and longer.max() > 1.5 / level
    msh, _ = box_mesh(comm, scene)  # distributed: each rank moves its own lattice points
    axes, n_nodes = _global_lines(comm, msh)
    for got, want in zip(axes, (xs, ys, zs), strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert n_nodes == xs.size * ys.size * zs.size
    assert msh.topology.cell_type.name == "hexahedron"


@pytest.mark.mpi
def test_only_free_directions_are_graded(comm):
    """sides = 'constrained' (rollers on y): y keeps mesh_ny equal cells, z is graded."""
    scene = Scene.from_dict({**GRADED, "cells": 4, "width_aspect": 2.0, "aspect": 3.0,
                             "sides": "constrained", "mesh_ny": 3,
                             "mesh_edge_h": 0.125})  # fmt: skip
    lines = structured_lines(scene.values, "plate3d", 3.0, 2.0)
    np.testing.assert_array_equal(lines["y"], np.linspace(0.0, 2.0, 4))
    np.testing.assert_array_equal(lines["z"], face_nodes(3.0, 0.125, 0.5, 1.0))


@pytest.mark.mpi
@pytest.mark.parametrize("sides,ends,kappa", [("free", "free", K_TWO),
                                              ("constrained", "free", K_ONE),
                                              ("free", "constrained", K_ONE)])  # fmt: skip
def test_bilateral_identity_on_the_graded_box(comm, sides, ends, kappa):
    """p̄ = κ θ̄ for any θ, P = κ θ at uniform θ (docs/plate3d.md §3), on the graded box."""
    from fe_frog.models.plate3d.model import box_mesh
    from fe_frog.models.plate3d.static import StaticBox

    A, Wa = 2.0, 3.0
    scene = Scene.from_dict({**GRADED, "cells": 6, "width_aspect": Wa, "aspect": A,
                             "sides": sides, "ends": ends, "mesh_edge_h": 0.125,
                             "mesh_edge_zone": 0.25})  # fmt: skip
    msh, ft = box_mesh(comm, scene)
    sb = StaticBox(msh, ft, A, Wa, nu=NU, sides=sides, ends=ends)
    w = sb.solve(lambda x: 0.7 + 0.0 * x[0])
    np.testing.assert_allclose(w.P, kappa * 0.7, rtol=1e-11)
    w = sb.solve(wall_heated)
    assert w.pbar == pytest.approx(kappa * w.theta_bar, rel=1e-11)
    sb.destroy()


@pytest.mark.mpi
def test_plate2d_graded_section(comm):
    """plate2d takes the same z-lines (free ends); plane strain: p̄ = κ θ̄, κ = (1−2ν)/(1−ν)."""
    from fe_frog.models.plate2d.mesh import plate_mesh
    from fe_frog.models.plate2d.static import StaticPlate

    A = 3.0
    scene = Scene.from_dict({"model": "plate2d", "plate_mesh": "structured", "cells": 8,
                             "aspect": A, "mesh_edge_zone": 0.5,
                             "mesh_edge_h": 1.0 / 16})  # fmt: skip
    msh, ft = plate_mesh(comm, scene)
    axes, n_nodes = _global_lines(comm, msh)
    zs = face_nodes(A, 1.0 / 16, 0.5, 1.0)
    np.testing.assert_allclose(axes[1], zs, rtol=0, atol=1e-12)
    assert n_nodes == 9 * zs.size
    w = StaticPlate(msh, ft, A, nu=NU, ends="free").solve(wall_heated)
    assert w.pbar == pytest.approx(K_ONE * w.theta_bar, rel=1e-11)


@pytest.mark.mpi
def test_bilateral_transient_on_graded_box_is_the_scaled_layer(comm):
    """On the graded tensor mesh (x the layer's equal cells) the bilateral box with every
    face free is the 1-D model with P* → (1 − 2ν) P*, to round-off (docs/plate3d.md §3)."""
    from fe_frog.models.fe.problem import FrogSlider1D
    from fe_frog.run import make_model

    base = {"cells": 8, "outputs": ["series"], "fields": False, "contact": "bilateral"}
    g = Scene.from_dict(base).groups
    k = K_TWO
    one = Scene.from_dict({**base, "eps1": k * g["eps1"], "gamma": k * g["gamma"],
                           "m0": g["m0"] / k})  # fmt: skip
    box = Scene.from_dict({**base, **GRADED, "aspect": 1.0, "width_aspect": 1.5,
                           "mesh_edge_zone": 0.25, "mesh_edge_h": 0.125})  # fmt: skip
    assert np.unique(np.round(np.diff(structured_lines(box.values, "plate3d", 1.0, 1.5)["y"]),
                              12)).size > 1  # graded, not equal cells  # fmt: skip
    rows = []
    for m in (FrogSlider1D(comm, one), make_model(comm, box)):
        rows.append(np.array([(i.tau, i.zdot, i.p) for i in m.evolve(0.5, 0.25)]))
        m.destroy()
    a, b = rows
    assert a.shape == b.shape
    np.testing.assert_allclose(b[:, 1], a[:, 1], rtol=1e-9, atol=1e-9 * np.abs(a[:, 1]).max())
    np.testing.assert_allclose(b[:, 2], k * a[:, 2], rtol=1e-9, atol=1e-9 * np.abs(a[:, 2]).max())


def test_sizing_halves_the_zone_cells_and_counts_the_graded_dofs():
    from fe_frog.analysis.plate_sizing import _refined

    plate = Scene.from_dict({**GRADED, "contact": "unilateral", "cells": 8, "aspect": 2.0,
                             "width_aspect": 2.0})  # fmt: skip
    for j in (0, 1, 2):
        keys, dofs = _refined(plate, j)
        assert keys == {"mesh_edge_h": 0.25 / 2**j}  # default 2/cells, halved per level
        lines = structured_lines(plate.replace(**keys).values, "plate3d", 2.0, 2.0)
        assert dofs == 3 * math.prod(v.size for v in lines.values())
    side = plate.replace(sides="constrained", mesh_ny=3)
    keys, _ = _refined(side, 1)
    assert keys == {"mesh_ny": 6, "mesh_edge_h": 0.125}  # the equal direction doubles


@pytest.mark.parametrize(
    "bad,key",
    [
        ({"mesh_edge_zone": -0.1}, "mesh_edge_zone"),
        ({"mesh_edge_zone": 0.5, "mesh_edge_h": 0.0}, "mesh_edge_h"),
        ({"mesh_edge_zone": 0.5, "mesh_edge_h": 2.0}, "mesh_edge_h"),
        ({"mesh_edge_zone": 0.5, "mesh_edge_hmax": 0.0}, "mesh_edge_hmax"),
        ({"mesh_edge_h": 0.1}, "mesh_edge_h"),  # without a zone: does nothing
        ({"mesh_edge_hmax": 0.5}, "mesh_edge_hmax"),
        ({"mesh_edge_zone": 0.5, "plate_mesh": "gmsh"}, "mesh_edge_zone"),
        ({"mesh_edge_zone": 0.5, "mesh_nz": 4}, "mesh_nz"),
        ({"mesh_edge_zone": 0.5, "mesh_ny": 4}, "mesh_ny"),
        ({"mesh_edge_zone": 0.5, "mesh_cell": "tetrahedron"}, "mesh_cell"),
        ({"mesh_edge_zone": 0.5, "sides": "constrained", "ends": "constrained"}, "mesh_edge_zone"),
        ({"mesh_edge_zone": 0.5, "model": "fe"}, "mesh_edge_zone"),
    ],
)
def test_bad_values_are_rejected_naming_the_key(bad, key):
    with pytest.raises(ParameterError, match=key):
        Scene.from_dict({"model": "plate3d", "plate_mesh": "structured", "cells": 4, **bad})


@pytest.mark.serial
def test_cli_rejects_graded_keys_on_gmsh_with_exit_2_and_writes_nothing(tmp_path):
    out = tmp_path / "run"
    sets = ["model='plate3d'", "plate_mesh='gmsh'", "mesh_edge_zone=0.5"]
    r = run_cli("run", *[a for s in sets for a in ("--set", s)], "--out", str(out),
                "--no-progress")  # fmt: skip
    assert r.returncode == 2, r.stdout + r.stderr
    assert "mesh_edge_zone" in r.stderr and "structured" in r.stderr
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("sides,ends,contact,model", [
    ("free", "free", "bilateral", "fe"),  # the κ-scaled 1-D layer: the grading dropped
    ("free", "free", "unilateral", "plate3d"),  # the box itself, graded
    ("free", "constrained", "unilateral", "plate2d"),  # the x-y section: y's grading as z
    ("constrained", "free", "unilateral", "plate2d"),  # the x-z section: z's grading
])  # fmt: skip
def test_tiers_carry_the_grading_where_the_section_has_the_free_faces(sides, ends, contact,
                                                                      model):  # fmt: skip
    from fe_frog.analysis.tiers import cheapest_tier

    scene = Scene.from_dict({**GRADED, "model": "auto", "cells": 8, "aspect": 3.0,
                             "width_aspect": 2.0, "sides": sides, "ends": ends,
                             "contact": contact, "outputs": ["series"], "fields": False,
                             "mesh_edge_h": 0.125})  # fmt: skip
    tier = cheapest_tier(scene)
    t = tier.scene
    if model == "fe":
        assert tier.name == "the κ-scaled 1-D layer"
        assert t["mesh_edge_zone"] == 0.0 and t["mesh_edge_h"] is None
        return
    assert t["model"] == model
    length = 2.0 if (model == "plate2d" and ends == "constrained") else 3.0
    z = structured_lines(t.values, model, float(t["aspect"]) if t["H"] is None else 0.0,
                         2.0 if model == "plate3d" else None)["z"]  # fmt: skip
    np.testing.assert_array_equal(z, face_nodes(length, 0.125, 0.5, 1.0))


def _csv_row(Wa, A, level):
    import csv

    path = ROOT / "docs" / "img" / "plate3d_regime_converged_rows.csv"
    with path.open() as f:
        for r in csv.DictReader(f):
            if (
                float(r["W_over_L"]),
                float(r["H_over_L"]),
                r["level"],
                float(r["stickslip"]),
                float(r["nx"]),
                float(r["dt"]),
            ) == (Wa, A, f"L{level}", 0.0, 16.0, 0.01):
                return r
    raise LookupError((Wa, A, level))


@pytest.mark.slow  # a study, 45-51 s of CPU: the fast tier has the bilateral transient
@pytest.mark.parametrize("Wa,A,level", [
    (1.0, 4.0, 8),  # z graded: 4 cells of L/8, then 3 growing, per half (51 s of CPU)
    (1.0, 1.0, 8),  # the zone covers each half (29 s)
])  # fmt: skip
def test_case4_unilateral_graded_box_reproduces_the_s6_row(comm, tmp_path, Wa, A, level):
    """The §6 regime study's run (benchmarks/plate3d_regime_converged.py, its quarter with
    rollers on the symmetry planes) as a scene: the whole box, every face free, on the
    scene keys' graded lines. Case 4 from rest, unilateral, nx = 16, dt = 0.01, bdf2,
    τ ≤ 40: the regime and p̄ at τ = 40 and its maximum are the row's of
    docs/img/plate3d_regime_converged_rows.csv (the quarter is the whole box by symmetry,
    tests/test_plate3d_regime_converged.py; observed p_end 2.4e-15 relative at H = 4 L,
    2.0e-15 at H = L: the round-off of a different MUMPS system)."""
    from fe_frog.run import run_scene

    row = _csv_row(Wa, A, level)
    scene = Scene.from_dict({
        "model": "plate3d", "contact": "unilateral", "plate_mesh": "structured", "cells": 16,
        "dt": 0.01, "scheme": "bdf2", "adaptive": False, "tau_end": 40.0,
        "outputs": ["series"], "fields": False, "plots": False, "checkpoint": False,
        "error_estimate": False, "width_aspect": Wa, "aspect": A, "mesh_edge_zone": 0.5,
        "mesh_edge_h": 1.0 / level, "mesh_edge_hmax": 1.0})  # fmt: skip
    lines = structured_lines(scene.values, "plate3d", A, Wa)
    assert (lines["y"].size - 1, lines["z"].size - 1) == (
        2 * int(float(row["ny_q"])),
        2 * int(float(row["nz_q"])),
    )
    run_dir = tmp_path / "run"
    s = run_scene(comm, scene, run_dir, progress=False)
    data = np.genfromtxt(run_dir / "timeseries.csv", delimiter=",", names=True)
    assert s["diagnostics"]["regime"] == row["regime"]
    assert data["tau"][-1] == pytest.approx(40.0)
    assert data["p"][-1] == pytest.approx(float(row["p_end"]), rel=1e-12)
    assert data["p"].max() == pytest.approx(float(row["p_max"]), rel=1e-12)


def test_planner_sizes_a_graded_box_by_halving_the_zone_cells(comm):
    """model = 'auto' on a graded unilateral box: the lift-off hook solves the static
    contact on the scene's graded mesh and on mesh_edge_h / 2 (zone and far cells kept);
    the plan keeps the grading and sets mesh_edge_h, never mesh_ny or mesh_nz."""
    from fe_frog.analysis.planner import plan_scene
    from fe_frog.run import lift_off_samples

    scene = Scene.from_dict({
        "model": "auto", "contact": "unilateral", "plate_mesh": "structured",
        "width_aspect": 1.0, "aspect": 2.0, "outputs": ["series", "fields"], "fields": True,
        "tau_end": 2.0, "mesh_edge_zone": 0.5, "accuracy_rtol": 0.05,
        "accuracy_quantities": ["p_max"]})  # fmt: skip
    plan = plan_scene(scene, comm=comm, lift_off=lift_off_samples)
    s = plan.scene
    assert s["model"] == "plate3d" and s["mesh_edge_zone"] == 0.5
    assert s["mesh_ny"] is None and s["mesh_nz"] is None
    h0 = 2.0 / s["cells"]  # level 0: the default 2/cells of the planned cells
    levels = plan.tier["sizing"]["levels"]
    assert [lv["mesh_edge_h"] for lv in levels][:2] == [h0, h0 / 2]
    assert s["mesh_edge_h"] in [lv["mesh_edge_h"] for lv in levels]
