"""Tests of the generalized plane strain (plate2d, ``plane = "generalized"``) and the 3-D plate
(``model = "plate3d"``, fe_frog.models.plate3d).

Reference values and where they come from (docs/plate3d.md §3 derives each as a discrete
identity, so it holds to solver precision on every mesh, for every W and H):

* uniform θ, bilateral walls, no drive: the free thermal expansion across the free face
  pairs is the exact (linear) solution, and P ≡ κ θ on every wall node, with
  κ = 1 (sides and ends constrained: eq. (9), paper notes §1),
  κ = (1 − 2ν)/(1 − ν) (one pair free: paper notes §14, the 2-D free-ends factor),
  κ = 1 − 2ν (both free: the uniaxial-strain modulus ratio; the generalized plane strain
  with free ends gives the same);
* bilateral walls, any θ: p̄ = κ θ̄ (the reciprocity identity: test functions
  (x + 1)/2 e_x, y e_y, z e_z in the P1/Q1 space);
* on a tensor (hexahedral) mesh the (y, z)-average of the discrete heat problem is the 1-D
  one, so the bilateral 3-D transient equals the 1-D model with P* → κ P* (eqs. (11)-(12):
  ε1 → κ ε1, γ → κ γ, m0 → m0/κ) to round-off.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import run_cli

from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.models.plate2d.mesh import PlateMeshSpec, gmsh_plate, structured_plate
from fe_frog.models.plate2d.static import StaticPlate
from fe_frog.models.plate3d.elasticity3d import kappa3
from fe_frog.models.plate3d.mesh import gmsh_box, structured_box
from fe_frog.models.plate3d.static import StaticBox

NU = 0.3
K_ONE = (1.0 - 2.0 * NU) / (1.0 - NU)  # one face pair free (paper notes §14)
K_TWO = 1.0 - 2.0 * NU  # both free


def uniform(x):
    return 1.0 + 0.0 * x[0]


def wall_heated(x):
    """θ = cosh(5x)/cosh(5), modulated along the other coordinates (nothing special)."""
    return np.cosh(5.0 * x[0]) / np.cosh(5.0) * (1.0 + 0.3 * np.sin(x[1] + 2.0 * x[2]))


def theta_xz(x):
    return x[0] ** 4 * (1.0 + x[1]) + 0.3 * np.sin(2.0 * x[1]) * np.cos(x[0])


# --------------------------------------------------------------------------------------
# generalized plane strain (plate2d)
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def meshes_2d(comm):
    return {"quad": structured_plate(comm, 2.0, 8, 8),
            "gmsh": gmsh_plate(comm, PlateMeshSpec(2.0, 0.2, 0.05))}  # fmt: skip


@pytest.mark.mpi
@pytest.mark.parametrize("mesh", ["quad", "gmsh"])
@pytest.mark.parametrize("ends,factor", [("free", K_TWO), ("constrained", K_ONE)])
def test_generalized_plane_strain_uniform_theta_and_any_theta(meshes_2d, mesh, ends, factor):
    """Uniform θ, free ends: P ≡ (1 − 2ν) θ on every node (constrained: κ); any θ: p̄ = factor θ̄;
    the width resultants N = ∫s_yy and (free ends: bending free) M = ∫s_yy (z − H/2) vanish."""
    msh, ft = meshes_2d[mesh]
    sp = StaticPlate(msh, ft, 2.0, nu=NU, ends=ends, plane="generalized")
    w = sp.solve(uniform)
    np.testing.assert_allclose(w.P, factor, rtol=1e-11)
    assert w.pbar == pytest.approx(factor, rel=1e-12)
    for theta in (wall_heated, theta_xz):
        w = sp.solve(theta)
        assert w.pbar == pytest.approx(factor * w.theta_bar, rel=1e-11)
        n, m = sp.el.resultants(sp.theta.x.petsc_vec, sp.el.u_vec)
        assert abs(n) < 1e-12
        assert abs(m) < 1e-12 or ends == "constrained"
    sp.destroy()


def test_generalized_differs_from_plane_strain_and_is_unilateral_consistent(meshes_2d):
    """Plane strain with free ends gives κ θ̄; generalized gives (1 − 2ν) θ̄; unilateral ≥."""
    msh, ft = meshes_2d["quad"]
    plane = StaticPlate(msh, ft, 2.0, nu=NU, ends="free").solve(wall_heated)
    gen = StaticPlate(msh, ft, 2.0, nu=NU, ends="free", plane="generalized")
    g = gen.solve(wall_heated)
    assert plane.pbar == pytest.approx(K_ONE * plane.theta_bar, rel=1e-11)
    assert g.pbar == pytest.approx(K_TWO * g.theta_bar, rel=1e-11)
    uni = StaticPlate(msh, ft, 2.0, nu=NU, ends="free", plane="generalized",
                      contact="unilateral").solve(wall_heated)  # fmt: skip
    assert uni.pbar > K_TWO * uni.theta_bar
    assert uni.P.min() >= 0.0 and (uni.gap > 0).any()


def _mid_width_error(comm, ends, Wa, ny):
    """max |P_3D(y = W/2, z) − P_GPS(z)| / max |P_GPS|, θ(x, z), the same x-z tensor mesh."""
    A = 2.0

    def th(x, k):
        return np.cosh(5.0 * x[0]) / np.cosh(5.0) * (1.0 + 0.3 * np.sin(2.0 * x[k]))

    sp = StaticPlate(*structured_plate(comm, A, 8, 8), A, nu=NU, ends=ends, plane="generalized")
    w2 = sp.solve(lambda x: th(x, 1))
    msh, ft = structured_box(comm, A, Wa, 8, ny, 8)
    sb = StaticBox(msh, ft, A, Wa, nu=NU, ends=ends, sides="free")
    w3 = sb.solve(lambda x: th(x, 2))
    sel = (w3.wall < 0) & np.isclose(w3.y, 0.5 * Wa)
    p2 = np.interp(w3.z[sel], w2.z, w2.P)
    sp.destroy()
    sb.destroy()
    return np.abs(w3.P[sel] - p2).max() / np.abs(p2).max()


@pytest.mark.mpi
def test_generalized_plane_strain_is_the_mid_width_limit_of_the_3d_plate(comm):
    """W/L = 20, free sides, non-uniform θ(x, z): at mid-width the 3-D wall pressure is the
    generalized plane strain one. Constrained ends (e_yy = e0): to 1e-8 (observed 9e-10).
    Free ends (bending e1: u_z ∝ y², not in Q1 along y): the difference is the y-resolution
    error, rate 2 in h_y (observed 6.8e-4, 1.7e-4 for ny = 40, 80)."""
    assert _mid_width_error(comm, "constrained", 20.0, 40) < 1e-8
    e = [_mid_width_error(comm, "free", 20.0, ny) for ny in (40, 80)]
    assert e[1] < 1e-3 and np.log2(e[0] / e[1]) > 1.8


def test_generalized_transient_equals_scaled_1d_on_tensor_mesh(comm):
    """Bilateral, free ends, generalized plane strain on quads: the 1-D model with
    P* → (1 − 2ν) P* (κ2 = 1 − 2ν), to round-off."""
    k = K_TWO
    base = {"cells": 16, "outputs": ["series"], "fields": False, "contact": "bilateral"}
    g = Scene.from_dict(base).groups
    a = _run(comm, {**base, "eps1": k * g["eps1"], "gamma": k * g["gamma"], "m0": g["m0"] / k})
    gen = {**base, "model": "plate2d", "plane": "generalized", "ends": "free",
           "plate_mesh": "structured", "aspect": 2.0, "mesh_nz": 4}  # fmt: skip
    b, m = _run(comm, gen, model=True)
    assert m.fe.shape_updates > 0
    np.testing.assert_allclose(b[:, 2], a[:, 2], rtol=1e-9, atol=1e-9 * np.abs(a[:, 2]).max())
    np.testing.assert_allclose(b[:, 3], k * a[:, 3], rtol=1e-9, atol=1e-9 * np.abs(a[:, 3]).max())


# --------------------------------------------------------------------------------------
# the 3-D plate: κ at uniform θ, reciprocity for every θ
# --------------------------------------------------------------------------------------

FACES = [("constrained", "constrained", 1.0), ("free", "constrained", K_ONE),
         ("constrained", "free", K_ONE), ("free", "free", K_TWO)]  # fmt: skip


def test_kappa3_table():
    for sides, ends, k in FACES:
        assert kappa3(NU, sides, ends) == pytest.approx(k, rel=1e-15)


@pytest.mark.mpi
@pytest.mark.parametrize("cell", ["hexahedron", "tetrahedron"])
@pytest.mark.parametrize("dims", [(1.5, 2.0), (0.5, 3.0)])
@pytest.mark.parametrize("sides,ends,kappa", FACES)
def test_plate3d_uniform_theta_gives_kappa_on_every_node(comm, cell, dims, sides, ends, kappa):
    """p = κ θ̄ exactly at uniform θ (every wall node), and p̄ = κ θ̄ for any θ (bilateral)."""
    A, Wa = dims
    msh, ft = structured_box(comm, A, Wa, 4, 3, 3, cell=cell)
    sb = StaticBox(msh, ft, A, Wa, nu=NU, sides=sides, ends=ends)
    w = sb.solve(lambda x: 0.7 + 0.0 * x[0])
    np.testing.assert_allclose(w.P, kappa * 0.7, rtol=1e-11)
    assert w.pbar == pytest.approx(kappa * 0.7, rel=1e-12)
    for theta in (wall_heated, theta_xz):
        w = sb.solve(theta)
        assert w.pbar == pytest.approx(kappa * w.theta_bar, rel=1e-11)
    sb.destroy()


@pytest.mark.mpi
def test_plate3d_cg_gamg_null_space_and_gmsh_mesh(comm):
    """CG + GAMG with the exact null space (3 modes with every face free) and a graded gmsh
    box: the same identities to the solver tolerance."""
    msh, ft = gmsh_box(comm, 1.0, 1.5, h=0.4, h_corner=0.2)
    for solver, rtol in (("mumps", 1e-11), ("cg-gamg", 1e-8)):
        sb = StaticBox(msh, ft, 1.0, 1.5, nu=NU, solver=solver, rtol=1e-13)
        assert sb.el.modes == ["translation y", "translation z", "rotation about x"]
        w = sb.solve(uniform)
        np.testing.assert_allclose(w.P, K_TWO, rtol=rtol)
        w = sb.solve(wall_heated)
        assert w.pbar == pytest.approx(K_TWO * w.theta_bar, rel=rtol)
        sb.destroy()


@pytest.mark.mpi
def test_plate3d_unilateral_gap_identity(comm):
    """Unilateral, both pairs free: p̄ = (1 − 2ν) θ̄ + c ∫(gaps)/(2 Wa A) with
    c = (1 − ν')(1 + 2ν')/(1 + ν') (docs/plate3d.md §3), P ≥ 0, P·gap = 0."""
    A, Wa = 2.0, 2.0
    msh, ft = structured_box(comm, A, Wa, 8, 4, 4)
    sb = StaticBox(msh, ft, A, Wa, nu=NU, contact="unilateral")
    w = sb.solve(lambda x: np.cosh(5.0 * x[0]) / np.cosh(5.0))
    assert (w.gap > 0).any() and w.P.min() >= 0.0
    assert np.all(w.P * w.gap == 0.0)
    nup = NU / (1.0 - NU)
    c = (1.0 - nup) * (1.0 + 2.0 * nup) / (1.0 + nup)
    # ∫ gap over both walls with the lumped wall weights (exact for the P1/Q1 trace)
    m = sb.heat.b.array_r[sb.el.wall]
    gap = np.maximum(-sb.el.solve(sb.theta.x.petsc_vec)[1].pen, 0.0)
    gap_int = comm.allreduce(float(np.sum(m * gap)))
    assert w.pbar == pytest.approx(K_TWO * w.theta_bar + c * gap_int / (2.0 * A * Wa), rel=1e-10)
    sb.destroy()


@pytest.mark.mpi
def test_plate3d_interior_pressure_converges(comm):
    """Wall-heated θ, every face free, nested hexahedral boxes n = 4, 8, 16 (W/L = H/L = 2):
    the wall-centre pressure converges at rate ≥ 2 (observed 3.3: P/κθ̄ = 1.8179, 1.7073,
    1.6961; docs/plate3d.md §5), while p̄ = κθ̄ at every n."""
    vals = []
    for n in (4, 8, 16):
        msh, ft = structured_box(comm, 2.0, 2.0, n, n, n)
        sb = StaticBox(msh, ft, 2.0, 2.0, nu=NU)
        w = sb.solve(lambda x: np.cosh(5.0 * x[0]) / np.cosh(5.0))
        assert w.pbar == pytest.approx(K_TWO * w.theta_bar, rel=1e-11)
        sel = (w.wall < 0) & np.isclose(w.y, 1.0) & np.isclose(w.z, 1.0)
        vals.append(float(w.P[sel][0]) / (K_TWO * w.theta_bar))
        sb.destroy()
    assert vals[2] == pytest.approx(1.6961314789360882, rel=1e-9)  # this module's n = 16
    assert np.log2(abs(vals[1] - vals[0]) / abs(vals[2] - vals[1])) > 2.0


# --------------------------------------------------------------------------------------
# transients
# --------------------------------------------------------------------------------------


def _run(comm, overrides, *, tau_end=1.0, model=False):
    """The series (τ, z, ż, p, θ_wall) of a plate model, or of the 1-D FE model (Python loop,
    as tests/test_plate2d.py) when ``overrides`` names no model."""
    from fe_frog.models.fe.problem import FrogSlider1D
    from fe_frog.run import make_model

    scene = Scene.from_dict(overrides)
    m = make_model(comm, scene) if "model" in overrides else FrogSlider1D(comm, scene)
    rows = np.array([(i.tau, i.z, i.zdot, i.p, i.theta_wall) for i in m.evolve(tau_end, 0.25)])
    return (rows, m) if model else rows


BASE3 = {"model": "plate3d", "cells": 8, "plate_mesh": "structured", "aspect": 1.0,
         "width_aspect": 1.0, "mesh_ny": 2, "mesh_nz": 2, "outputs": ["series"],
         "fields": False, "contact": "bilateral"}  # fmt: skip


@pytest.mark.mpi
@pytest.mark.parametrize("sides,ends,kappa", [FACES[0], FACES[3]])
def test_plate3d_uniform_theta_no_drive_keeps_p_kappa(comm, sides, ends, kappa):
    """θ0 = h_T = 1, no force (m0 = 0): θ stays 1, ż = 0, and p = κ at every step."""
    rows, m = _run(comm, {**BASE3, "sides": sides, "ends": ends, "theta0": 1.0, "h_T": 1.0,
                          "m0": 0.0, "tau_end": 0.2}, tau_end=0.2, model=True)  # fmt: skip
    np.testing.assert_allclose(rows[:, 3], kappa, rtol=1e-12)
    np.testing.assert_allclose(rows[:, 2], 0.0, atol=1e-14)
    assert m.fe.describe()["kappa_bilateral"] == pytest.approx(kappa)


@pytest.mark.mpi
def test_plate3d_bilateral_transient_equals_kappa_scaled_1d(comm):
    """Reciprocity: the bilateral 3-D plate with free sides and ends on a hexahedral tensor
    mesh is the 1-D model with P* → (1 − 2ν) P*, to round-off (paper case 4 from rest)."""
    k = K_TWO
    base = {"cells": 8, "outputs": ["series"], "fields": False, "contact": "bilateral"}
    g = Scene.from_dict(base).groups
    a = _run(comm, {**base, "eps1": k * g["eps1"], "gamma": k * g["gamma"], "m0": g["m0"] / k},
             tau_end=0.5)  # fmt: skip
    b, m = _run(comm, BASE3, tau_end=0.5, model=True)
    assert m.fe.shape_updates > 0  # P(y, z) is not uniform: the edge effects are there
    eq = m.fe.describe()["equivalent_1d"]
    assert eq["eps1"] == pytest.approx(k * g["eps1"]) and eq["m0"] == pytest.approx(g["m0"] / k)
    assert a.shape == b.shape
    for col, fac in ((2, 1.0), (3, k), (4, 1.0)):  # zdot, p, theta_wall
        np.testing.assert_allclose(b[:, col], fac * a[:, col], rtol=1e-9,
                                   atol=1e-9 * np.abs(a[:, col]).max())  # fmt: skip


@pytest.mark.mpi
def test_plate3d_energy_balance_closes_unilateral_gmsh(comm):
    """(1/(Wa A))∫θ dΩ − W − Q stays at round-off on a graded gmsh box with unilateral
    contact (lift-off at the edges: the contact set changes during the run)."""
    over = {**BASE3, "plate_mesh": "gmsh", "mesh_h": 0.4, "mesh_h_corner": 0.2,
            "contact": "unilateral"}  # fmt: skip
    for k in ("mesh_ny", "mesh_nz"):
        over.pop(k)
    _, m = _run(comm, over, tau_end=0.3, model=True)
    assert abs(m.info(0.0).energy_residual) < 1e-12
    assert m.fe.contact_updates > 0


@pytest.mark.mpi
def test_cheapest_tier_is_the_kappa_scaled_1d_model_where_exact(comm):
    """fe_frog.analysis.tiers: a bilateral series-only plate scene maps to the 1-D model with
    P* → κ P*, and that model's run is the plate's (p = κ p_1D); unilateral or fields: the
    plate model itself."""
    from fe_frog.analysis.tiers import cheapest_tier, plate_kappa

    for over, k in (({"model": "plate3d"}, K_TWO),
                    ({"model": "plate3d", "sides": "constrained"}, K_ONE),
                    ({"model": "plate3d", "sides": "constrained", "ends": "constrained"}, 1.0),
                    ({"model": "plate2d"}, K_ONE),
                    ({"model": "plate2d", "plane": "generalized"}, K_TWO),
                    ({"model": "plate2d", "plane": "generalized", "ends": "constrained"}, K_ONE),
                    ({"model": "plate2d", "ends": "constrained"}, 1.0)):  # fmt: skip
        assert plate_kappa(Scene.from_dict(over)) == pytest.approx(k, rel=1e-15)
    assert cheapest_tier(Scene.from_dict({"model": "plate3d"})).scene["model"] == "plate3d"
    assert cheapest_tier(Scene.from_dict({**BASE3, "contact": "unilateral"})).scene[
        "model"] == "plate3d"  # fmt: skip
    tier = cheapest_tier(Scene.from_dict(BASE3))
    assert tier.scene["model"] == "fe" and tier.p_factor == pytest.approx(K_TWO)
    assert "κ" in tier.why
    m1 = _run(comm, tier.scene.given(), tau_end=0.5)
    m3 = _run(comm, BASE3, tau_end=0.5)
    np.testing.assert_allclose(m3[:, 3], tier.p_factor * m1[:, 3], rtol=1e-9,
                               atol=1e-9 * np.abs(m1[:, 3]).max())  # fmt: skip


# --------------------------------------------------------------------------------------
# bad input, CLI, MPI = serial
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad",
    [
        {"model": "plate3d", "plane": "generalized"},
        {"model": "plate2d", "sides": "free"},
        {"model": "plate2d", "width_aspect": 2.0},
        {"model": "fe", "plane": "strain"},
        {"model": "plate3d", "W": 0.04, "width_aspect": 4.0},
        {"model": "plate3d", "width_aspect": 0.0},
        {"model": "plate3d", "sides": "glued"},
        {"model": "plate2d", "plane": "generalised"},
        {"model": "plate3d", "mesh_cell": "quadrilateral"},
        {"model": "plate2d", "mesh_cell": "hexahedron"},
        {"model": "plate3d", "mesh_cell": "hexahedron"},  # gmsh makes tetrahedra
        {"model": "plate3d", "mesh_ny": 0},
        {"model": "plate3d", "degree": 2},
        {"model": "plate3d", "plate_mesh": "structured"},  # cells = 64: 3.2e6 dofs for MUMPS
    ],
)
def test_plate_keys_reject_bad_input(bad):
    with pytest.raises(ParameterError):
        Scene.from_dict(bad)


def test_plate3d_width_in_metres():
    from fe_frog.models.plate3d.model import plate_width

    assert plate_width(Scene.from_dict({"model": "plate3d", "W": 0.03})) == pytest.approx(3.0)
    assert plate_width(Scene.from_dict({"model": "plate3d"})) == 4.0


@pytest.mark.serial
@pytest.mark.parametrize("sets", [["model='plate3d'", "plane='strain'"],
                                  ["model='plate2d'", "sides='free'"]])  # fmt: skip
def test_cli_rejects_plate_keys_with_exit_2_and_writes_nothing(tmp_path, sets):
    out = tmp_path / "run"
    args = [a for s in sets for a in ("--set", s)]
    r = run_cli("run", *args, "--out", str(out), "--no-progress")
    assert r.returncode == 2, r.stdout + r.stderr
    assert ("plane" in r.stderr) or ("sides" in r.stderr)
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.serial
def test_plate3d_mpi_two_ranks_equal_serial_with_outputs(tmp_path):
    """A short unilateral run on a hexahedral box: the 2-rank series and wall maps equal the
    serial ones (MUMPS: round-off); the outputs are all there."""
    sets = ["model='plate3d'", "plate_mesh='structured'", "cells=4", "aspect=2.0",
            "width_aspect=2.0", "tau_end=0.2", "output_dtau=0.1", "dt=0.01"]  # fmt: skip
    args = [a for s in sets for a in ("--set", s)]
    out = {}
    for np_ in (1, 2):
        d = tmp_path / f"np{np_}"
        extra = [] if np_ == 1 else ["--set", "plots=false"]
        r = run_cli("run", *args, *extra, "--out", str(d), "--no-progress", np=np_)
        assert r.returncode == 0, r.stdout + r.stderr
        out[np_] = d
    s1 = np.genfromtxt(out[1] / "timeseries.csv", delimiter=",", skip_header=1)
    s2 = np.genfromtxt(out[2] / "timeseries.csv", delimiter=",", skip_header=1)
    np.testing.assert_allclose(s2[:, :8], s1[:, :8], rtol=1e-9, atol=1e-12)
    cols = (0, 2, 3, 4, 5, 6)
    p1 = np.genfromtxt(out[1] / "profiles.csv", delimiter=",", skip_header=1, usecols=cols)
    p2 = np.genfromtxt(out[2] / "profiles.csv", delimiter=",", skip_header=1, usecols=cols)
    np.testing.assert_allclose(p2, p1, rtol=1e-9, atol=1e-12)
    summary = json.loads((out[1] / "summary.json").read_text())
    assert summary["model"]["name"] == "plate3d"
    assert summary["model"]["null_space"] == ["translation y", "translation z",
                                              "rotation about x"]  # fmt: skip
    for name in ("fields.xdmf", "fields.h5", "profiles.csv", "profiles.png", "timeseries.png"):
        assert (out[1] / name).is_file(), name
    # fields_3d.png is optional (pyvista off-screen); when drawn it is listed
    if (out[1] / "fields_3d.png").is_file():
        assert "fields_3d.png" in summary["files"]["plots"]


@pytest.mark.serial
def test_generalized_plane_strain_run_writes_its_fields(tmp_path):
    """plate2d with plane = "generalized" through the CLI: fields (s_yy includes e_yy),
    profiles and the summary's ``plane``."""
    sets = ["model='plate2d'", "plane='generalized'", "plate_mesh='structured'", "cells=8",
            "aspect=2.0", "tau_end=0.1", "output_dtau=0.05", "dt=0.01"]  # fmt: skip
    out = tmp_path / "run"
    r = run_cli("run", *[a for s in sets for a in ("--set", s)], "--out", str(out),
                "--no-progress")  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["model"]["plane"] == "generalized"
    for name in ("fields.xdmf", "profiles.csv", "fields_2d.png"):
        assert (out / name).is_file(), name


@pytest.mark.serial
def test_plate3d_restart_continues_the_run(tmp_path):
    """A run to τ = 0.1 continued to 0.2 from its checkpoint ends where a run to 0.2 does
    (the flux shape and contact set are re-derived from θ: agreement to shape_tol, observed
    round-off)."""
    sets = ["model='plate3d'", "plate_mesh='structured'", "cells=4", "aspect=1.0",
            "width_aspect=1.0", "output_dtau=0.05", "dt=0.01", "plots=false"]  # fmt: skip
    args = [a for s in sets for a in ("--set", s)]
    a, b = tmp_path / "a", tmp_path / "b"
    for out, extra in ((a, ["--set", "tau_end=0.1"]),
                       (a, ["--set", "tau_end=0.2", "--restart", str(a / "checkpoint.npz")]),
                       (b, ["--set", "tau_end=0.2"])):  # fmt: skip
        r = run_cli("run", *args, *extra, "--out", str(out), "--no-progress")
        assert r.returncode == 0, r.stdout + r.stderr
    sa = np.genfromtxt(a / "timeseries.csv", delimiter=",", names=True)
    sb = np.genfromtxt(b / "timeseries.csv", delimiter=",", names=True)
    assert sa["tau"][-1] == pytest.approx(0.2)
    for k in ("zdot", "p", "theta_wall"):
        assert sa[k][-1] == pytest.approx(sb[k][-1], rel=1e-9, abs=1e-12)
