"""Tests of the 2-D plate model (fe_frog.models.plate2d): the plane-strain law, the mean pressure
against eq. (9) and the free-ends factor κ (paper notes §14), edge effects, unilateral
contact, the transient against the 1-D model, mesh convergence, the coupling tolerance, MPI.

Reference values and where they come from:

* eq. (9) / paper notes §1: p = θ̄ (constrained ends); paper notes §14:
  p = (1 − 2ν)/(1 − ν) θ̄ for a plate free to expand along its height (κ = 0.571 for
  ν = 0.3). docs/plate2d.md derives both as discrete identities (test functions
  (x + 1)/2 e_x and z e_z), so they hold to solver precision on every mesh, for every θ,
  for every H/L.
* The 1-D FE model (fe_frog.models.fe.problem) on the same x-nodes: on a tensor (quadrilateral)
  mesh, a θ(x) state stays θ(x) exactly, and on free ends the z-averaged heat problem is
  the 1-D one with P* → κ P* (γ → κγ, ε1 → κε1, m0 → m0/κ, eqs. (11)-(12)).
* The interior decay rate π (per L) of the end disturbance: the first Fourier mode
  sin(πx), cos(πx) of a strip between frictionless walls (docs/plate2d.md).
* PETSc's SNESVI (vinewtonrsls) solves the same discrete Signorini problem independently
  of the active-set method.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from conftest import run_cli

from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.fem._dolfinx import MPI, PETSc, fem, ufl
from fe_frog.models.plate2d.elasticity2d import lame
from fe_frog.models.plate2d.mesh import (
    BOTTOM,
    LEFT,
    RIGHT,
    TOP,
    PlateMeshSpec,
    gmsh_plate,
    structured_plate,
    write_msh,
)
from fe_frog.models.plate2d.static import StaticPlate

NU = 0.3
KAPPA = (1.0 - 2.0 * NU) / (1.0 - NU)  # paper notes §14


def boundary_layer(x):
    """A wall-heated profile θ = cosh(5x)/cosh(5) (the transient's shape)."""
    return np.cosh(5.0 * x[0]) / np.cosh(5.0)


def theta_xz(x):
    """A 2-D field that is nothing special."""
    return x[0] ** 4 * (1.0 + x[1]) + 0.3 * np.sin(2.0 * x[1]) * np.cos(x[0])


# --------------------------------------------------------------------------------------
# the plane-strain law and its 1-D limit
# --------------------------------------------------------------------------------------


def test_plane_strain_law_in_units_of_pstar_and_its_1d_limit():
    """s = λ'tr(e)I + 2μ'e − θI is 3-D Hooke with ε_yy = 0 in units P*, U*/L, T0."""
    E, alpha, T0, L = 1.9e11, 14e-6, 5.0, 0.01
    lam3 = E * NU / ((1 + NU) * (1 - 2 * NU))
    mu3 = E / (2 * (1 + NU))
    P_star = T0 * E * alpha / (1 - 2 * NU)
    U_star = L * alpha * T0 * (1 + NU) / (1 - NU)
    rng = np.random.default_rng(1)
    lam, mu = lame(NU)
    for _ in range(5):
        e = rng.normal(size=(2, 2))
        e = 0.5 * (e + e.T)  # non-dimensional in-plane strain (x, z)
        theta = rng.normal()
        eps = U_star / L * e
        T = T0 * theta
        tr = np.trace(eps)  # ε_yy = 0
        sig = lam3 * tr * np.eye(2) + 2 * mu3 * eps - (3 * lam3 + 2 * mu3) * alpha * T * np.eye(2)
        sig_yy = lam3 * tr - (3 * lam3 + 2 * mu3) * alpha * T
        s = lam * np.trace(e) * np.eye(2) + 2 * mu * e - theta * np.eye(2)
        np.testing.assert_allclose(sig / P_star, s, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(sig_yy / P_star, lam * np.trace(e) - theta, rtol=1e-12)
        # 1-D limit (e_zz = e_xz = 0): s_xx = u_x − θ, the law (8) in fe_frog.fem.elasticity
        assert lam * e[0, 0] + 2 * mu * e[0, 0] - theta == pytest.approx(e[0, 0] - theta)


# --------------------------------------------------------------------------------------
# mean pressure: eq. (9) (constrained) and the paper notes §14 factor (free), any θ, any mesh
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def gmsh_A2(comm):
    return gmsh_plate(comm, PlateMeshSpec(2.0, 0.15, 0.03))


@pytest.mark.parametrize("solver,rtol", [("mumps", 1e-12), ("cg-gamg", 1e-9)])
@pytest.mark.parametrize("ends,factor", [("constrained", 1.0), ("free", KAPPA)])
def test_mean_pressure_is_eq9_times_factor_for_any_theta(gmsh_A2, ends, factor, solver, rtol):
    msh, ft = gmsh_A2
    sp = StaticPlate(msh, ft, 2.0, ends=ends, solver=solver, rtol=1e-13)
    for theta in (boundary_layer, theta_xz, lambda x: x[0] ** 4):
        w = sp.solve(theta)
        assert w.pbar == pytest.approx(factor * w.theta_bar, rel=rtol)
    sp.destroy()


def test_mean_pressure_of_an_x_profile_is_eq9_as_in_1d(gmsh_A2):
    """Constrained, θ(x): p̄ = ½∫θ dx of the same interpolated profile (eq. (9))."""
    msh, ft = gmsh_A2
    sp = StaticPlate(msh, ft, 2.0, ends="constrained")
    w = sp.solve(lambda x: 1.0 + 0.0 * x[0])
    assert w.pbar == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(w.P, 1.0, rtol=1e-10)  # exact solution in the FE space
    sp.destroy()


def test_free_uniform_theta_gives_factor_everywhere(gmsh_A2):
    """Uniform θ, free ends: u = (0, θ z) is exact, P(z) ≡ κ θ (paper notes §14) on every node."""
    msh, ft = gmsh_A2
    sp = StaticPlate(msh, ft, 2.0, ends="free")
    w = sp.solve(lambda x: 1.0 + 0.0 * x[0])
    np.testing.assert_allclose(w.P, KAPPA, rtol=1e-10)
    sp.destroy()


def test_free_interior_pressure_tends_to_factor_with_decay_rate_pi(comm):
    """|P(H/2)/(κ θ̄) − 1| ~ (a + b d) e^{−π d}, d = A/2 the distance to the ends."""
    dev = {}
    for A in (3.0, 4.0, 6.0):
        msh, ft = structured_plate(comm, A, 32, int(32 * A))
        sp = StaticPlate(msh, ft, A, ends="free")
        w = sp.solve(boundary_layer)
        dev[A] = abs(np.interp(A / 2, w.z, w.P) / (KAPPA * w.theta_bar) - 1.0)
        sp.destroy()
    assert dev[3.0] > dev[4.0] > dev[6.0]
    # log-slope between d = 2 and 3: ln(1 + b/(a + 2b)) − π ∈ [−π, −π + ln 1.5]
    slope = np.log(dev[6.0] / dev[4.0])
    assert -np.pi - 0.15 < slope < -np.pi + np.log(1.5) + 0.15
    assert dev[6.0] < 3e-3


def test_edge_effect_corner_tension_bilateral_separation_unilateral(comm):
    """A wall-heated plate pulls on the walls near the free ends; unilateral contact opens."""
    msh, ft = structured_plate(comm, 4.0, 32, 64)
    bi = StaticPlate(msh, ft, 4.0, ends="free").solve(boundary_layer)
    uni = StaticPlate(msh, ft, 4.0, ends="free", contact="unilateral").solve(boundary_layer)
    assert bi.P[0] < 0.0 and bi.P[-1] < 0.0  # tension at both corners
    assert uni.P.min() >= 0.0
    assert uni.gap[0] > 0.0 and uni.gap[-1] > 0.0
    # released tension raises the mean above the factor (docs/plate2d.md, unilateral identity)
    assert uni.pbar > KAPPA * uni.theta_bar * (1.0 + 1e-3)
    assert bi.pbar == pytest.approx(KAPPA * bi.theta_bar, rel=1e-12)


# --------------------------------------------------------------------------------------
# unilateral contact: the active-set solution is PETSc SNESVI's, and complementary
# --------------------------------------------------------------------------------------


def _snesvi_solution(sp: StaticPlate) -> PETSc.Vec:
    el = sp.el
    th = sp.theta.x.petsc_vec
    f = el.A_full.createVecLeft()
    el.C.mult(th, f)
    A = el.A_full.copy()
    A.zeroRowsColumns((el._fixed + el._row0).astype(PETSc.IntType), 1.0)
    f.array[el._fixed] = 0.0
    xl, xu = f.duplicate(), f.duplicate()
    xl.set(PETSc.NINFINITY)
    xu.set(PETSc.INFINITY)
    right = el.sgn < 0
    xu.array[el.wall_x[right]] = 0.0  # u_x(+1) ≤ 0
    xl.array[el.wall_x[~right]] = 0.0  # u_x(−1) ≥ 0
    snes = PETSc.SNES().create(f.getComm())
    snes.setType("vinewtonrsls")

    def residual(_snes, x, out):
        A.mult(x, out)
        out.axpy(-1.0, f)

    snes.setFunction(residual, f.duplicate())
    snes.setJacobian(lambda *_: None, A)
    snes.setVariableBounds(xl, xu)
    snes.setTolerances(atol=1e-13, rtol=1e-13, stol=0.0, max_it=50)
    ksp = snes.getKSP()
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    ksp.getPC().setFactorSolverType("mumps")
    x = f.duplicate()
    x.set(0.0)
    snes.solve(None, x)
    assert snes.getConvergedReason() > 0
    return x


def test_unilateral_active_set_equals_snesvi_and_is_complementary(gmsh_A2):
    msh, ft = gmsh_A2
    sp = StaticPlate(msh, ft, 2.0, ends="free", contact="unilateral")
    w = sp.solve(boundary_layer)
    x = _snesvi_solution(sp)
    d = x.copy()
    d.axpy(-1.0, sp.el.u_vec)
    assert d.norm() <= 1e-10 * x.norm()
    el = sp.el
    _, st = el.solve(sp.theta.x.petsc_vec)
    assert el.comm.allreduce(int((~el.active).sum())) > 0  # the corners separate
    scale = abs(w.pbar)
    gap = np.maximum(-st.pen, 0.0)
    assert st.P.min(initial=0.0) >= -1e-12 * scale
    assert st.pen.max(initial=0.0) <= 1e-12 * scale
    assert np.abs(st.P * gap).max(initial=0.0) <= 1e-12 * scale**2
    # the unilateral identity (docs/plate2d.md): p̄ = κ θ̄ + (1 − ν'²) ∫(gap_L + gap_R) dz / (2A)
    nup = NU / (1.0 - NU)
    gap_int = el.comm.allreduce(float(np.sum(el.m * gap)), op=MPI.SUM)
    assert gap_int > 0.0
    expected = KAPPA * w.theta_bar + (1.0 - nup**2) * gap_int / (2.0 * 2.0)
    assert w.pbar == pytest.approx(expected, rel=1e-11)
    sp.destroy()


# --------------------------------------------------------------------------------------
# mesh convergence of the edge profile (nested tensor meshes)
# --------------------------------------------------------------------------------------


def _slope(h, e):
    return np.polyfit(np.log(h), np.log(e), 1)[0]


def test_edge_profile_mesh_convergence_bilateral(comm):
    """Away from the corners P converges at rate 2 (P1), in L2 over the wall at ≥ 1; the
    corner value converges, slower (a weak singularity of the slope at the corner)."""
    A = 2.0
    ns = (16, 32, 64, 128)
    res = []
    for n in (*ns, 256):
        msh, ft = structured_plate(comm, A, n, n)
        sp = StaticPlate(msh, ft, A, ends="free")
        res.append(sp.solve(boundary_layer))
        sp.destroy()
    ref = res[-1]
    h = 2.0 / np.array(ns)
    interior, l2, corner = [], [], []
    for w in res[:-1]:
        d = w.P - np.interp(w.z, ref.z, ref.P)  # nested: coarse nodes are fine nodes
        sel = (w.z >= 0.25) & (w.z <= A - 0.25)
        interior.append(np.abs(d[sel]).max())
        l2.append(np.sqrt(np.trapezoid(d**2, w.z) / A))
        corner.append(abs(d[0]))
    assert _slope(h, interior) > 1.8
    assert _slope(h, l2) > 1.0
    assert 0.4 < _slope(h, corner) < 1.6
    assert all(a > b for a, b in itertools.pairwise(corner))


@pytest.mark.slow
def test_edge_profile_mesh_convergence_unilateral(comm):
    """Unilateral: interior rate 2; the separation point converges at first order in h."""
    A = 2.0
    ns = (16, 32, 64, 128)
    res = []
    for n in (*ns, 512):
        msh, ft = structured_plate(comm, A, n, n)
        sp = StaticPlate(msh, ft, A, ends="free", contact="unilateral")
        res.append(sp.solve(boundary_layer))
        sp.destroy()
    ref = res[-1]

    def sep(w):
        half = w.z < A / 2
        return w.z[half & (w.gap > 0)].max()

    h = 2.0 / np.array(ns)
    interior = []
    for w in res[:-1]:
        d = w.P - np.interp(w.z, ref.z, ref.P)
        sel = (w.z >= 0.5) & (w.z <= A - 0.5)
        interior.append(np.abs(d[sel]).max())
        assert abs(sep(w) - sep(ref)) <= 1.01 * 2.0 / w.z.size * A + 2.0 / 512
    assert _slope(h, interior) > 1.8


# --------------------------------------------------------------------------------------
# transients against the 1-D model
# --------------------------------------------------------------------------------------


def _series(model, tau_end):
    rows = [(i.tau, i.z, i.zdot, i.p, i.theta_wall) for i in model.evolve(tau_end, 0.25)]
    return np.array(rows)


def _run_1d(comm, overrides, tau_end):
    from fe_frog.models.fe.problem import FrogSlider1D

    return _series(FrogSlider1D(comm, Scene.from_dict(overrides)), tau_end)


def _run_2d(comm, overrides, tau_end):
    from fe_frog.models.plate2d.model import FrogSlider2D

    m = FrogSlider2D(comm, Scene.from_dict({"model": "plate2d", **overrides}))
    out = _series(m, tau_end), m
    return out


BASE = {"cells": 16, "outputs": ["series"], "fields": False, "contact": "bilateral"}
TAU = 1.0  # paper case 4 from rest: the body accelerates to zdot ≈ 90 and heats the walls


@pytest.mark.mpi
def test_constrained_transient_equals_1d_on_tensor_mesh(comm):
    a = _run_1d(comm, BASE, TAU)
    b, _ = _run_2d(comm, {**BASE, "ends": "constrained", "plate_mesh": "structured",
                         "aspect": 2.0, "mesh_nz": 6}, TAU)  # fmt: skip
    assert a.shape == b.shape
    np.testing.assert_allclose(b[:, 0], a[:, 0], rtol=0, atol=1e-12)
    for k in (1, 2, 3, 4):  # z, zdot, p, theta_wall
        np.testing.assert_allclose(b[:, k], a[:, k], rtol=1e-9, atol=1e-9 * np.abs(a[:, k]).max())


def test_free_transient_equals_scaled_1d_on_tensor_mesh(comm):
    g = Scene.from_dict(BASE).groups
    scaled = {**BASE, "eps1": KAPPA * g["eps1"], "gamma": KAPPA * g["gamma"],
              "m0": g["m0"] / KAPPA}  # fmt: skip
    a = _run_1d(comm, scaled, TAU)
    b, m = _run_2d(comm, {**BASE, "ends": "free", "plate_mesh": "structured", "aspect": 2.0,
                          "mesh_nz": 6}, TAU)  # fmt: skip
    assert m.fe.shape_updates > 0  # P(z) is not uniform: the edge effects are there
    np.testing.assert_allclose(b[:, 2], a[:, 2], rtol=1e-9, atol=1e-9 * np.abs(a[:, 2]).max())
    np.testing.assert_allclose(b[:, 3], KAPPA * a[:, 3], rtol=1e-9,
                               atol=1e-9 * np.abs(a[:, 3]).max())  # fmt: skip
    np.testing.assert_allclose(b[:, 4], a[:, 4], rtol=1e-9, atol=1e-9 * np.abs(a[:, 4]).max())


@pytest.mark.mpi
def test_plate_energy_balance_closes(comm):
    """(1/A)∫θ dΩ − W − Q stays at round-off on a graded gmsh mesh, unilateral contact."""
    _, m = _run_2d(comm, {**BASE, "contact": "unilateral", "aspect": 2.0, "mesh_h": 0.2,
                          "mesh_h_corner": 0.05}, 0.5)  # fmt: skip
    assert abs(m.info(0.0).energy_residual) < 1e-12
    assert m.fe.contact_updates > 0


def test_flux_shape_tolerance_controls_the_coupling_error(comm):
    """Field error against a converged shape iteration decreases at least linearly in
    shape_tol (the flux error is bounded by shape_tol · g pointwise)."""
    over = {**BASE, "aspect": 2.0, "mesh_h": 0.2, "mesh_h_corner": 0.05}
    runs = {}
    for tol in (1e-2, 1e-3, 1e-4, 1e-10):
        _, m = _run_2d(comm, {**over, "shape_tol": tol}, 0.5)
        runs[tol] = (m.now.theta.array_r.copy(), m.fe.restages)  # same mesh, same layout
        m.destroy()
    ref = runs[1e-10][0]
    tols = np.array([1e-2, 1e-3, 1e-4])
    err = [comm.allreduce(np.abs(runs[t][0] - ref).max(), op=MPI.MAX) for t in tols]
    assert _slope(tols, err) > 0.9
    assert runs[1e-2][1] < runs[1e-4][1] < runs[1e-10][1]  # the price: stage re-solves


# --------------------------------------------------------------------------------------
# meshes, scene keys
# --------------------------------------------------------------------------------------


@pytest.mark.mpi
def test_gmsh_mesh_tags_measure_and_corner_grading(comm, shared_tmp):
    spec = PlateMeshSpec(3.0, 0.2, 0.02)
    if comm.rank == 0:
        write_msh(spec, shared_tmp / (spec.key() + ".msh"))
    comm.barrier()
    msh, ft = gmsh_plate(comm, spec, cache_dir=shared_tmp)  # read from the cache
    msh2, _ = gmsh_plate(comm, spec, cache_dir=shared_tmp / "none")  # meshed in memory
    n1 = msh.topology.index_map(2).size_global
    assert n1 == msh2.topology.index_map(2).size_global
    ds = ufl.Measure("ds", domain=msh, subdomain_data=ft)
    one = fem.Constant(msh, 1.0)
    for tag, length in ((LEFT, 3.0), (RIGHT, 3.0), (BOTTOM, 2.0), (TOP, 2.0)):
        val = comm.allreduce(fem.assemble_scalar(fem.form(one * ds(tag))), op=MPI.SUM)
        assert val == pytest.approx(length, rel=1e-12)
    tdim = msh.topology.dim
    nloc = msh.topology.index_map(tdim).size_local
    h = msh.h(tdim, np.arange(nloc, dtype=np.int32))
    mid = _midpoints(msh)[:nloc]
    corners = np.array([[-1, 0], [1, 0], [1, 3], [-1, 3]])
    dist = np.min(np.linalg.norm(mid[:, None, :2] - corners[None], axis=2), axis=1)
    near = h[dist < 0.05]
    far = h[dist > 0.6]
    h_near = comm.allreduce(near.max(initial=0.0), op=MPI.MAX)
    h_far = comm.allreduce(far.min(initial=np.inf), op=MPI.MIN)
    assert h_near < 3.5 * spec.h_corner
    assert h_far > 0.5 * spec.h


def _midpoints(msh):
    return msh.geometry.x[msh.geometry.dofmaps[0]].mean(axis=1)


@pytest.mark.parametrize(
    "bad",
    [
        {"degree": 2},
        {"mass": "consistent"},
        {"pressure": "eq9"},
        {"H": 0.04, "aspect": 2.0},
        {"ends": "glued"},
        {"mesh_h": 0.05, "mesh_h_corner": 0.1},
        {"scheme": "etd1"},
    ],
)
def test_plate_scene_rejects_bad_input(bad):
    with pytest.raises(ParameterError):
        Scene.from_dict({"model": "plate2d", **bad})


def test_plate_scene_height_in_metres():
    from fe_frog.models.plate2d.model import plate_aspect

    assert plate_aspect(Scene.from_dict({"model": "plate2d", "H": 0.04})) == pytest.approx(4.0)


# --------------------------------------------------------------------------------------
# CLI, outputs, MPI = serial
# --------------------------------------------------------------------------------------


@pytest.mark.serial
def test_cli_mesh_writes_cache_and_xdmf(tmp_path):
    r = run_cli("mesh", "--set", "aspect=1.5", "--set", "mesh_h=0.2", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert len(list(tmp_path.glob("plate_A1.5_*.msh"))) == 1
    assert len(list(tmp_path.glob("plate_A1.5_*.xdmf"))) == 1


@pytest.mark.serial
def test_mpi_two_ranks_equal_serial_with_outputs(tmp_path):
    """A short unilateral run on a graded gmsh mesh: the 2-rank series and P(z) profiles
    equal the serial ones to solver tolerance (MUMPS: round-off)."""
    sets = ["--set", "model='plate2d'", "--set", "contact='unilateral'", "--set", "aspect=2.0",
            "--set", "mesh_h=0.2", "--set", "mesh_h_corner=0.05", "--set", "tau_end=0.5",
            "--set", "output_dtau=0.25", "--set", "plots=false"]  # fmt: skip
    out = {}
    for np_ in (1, 2):
        d = tmp_path / f"np{np_}"
        r = run_cli("run", *sets, "--out", str(d), "--no-progress", np=np_)
        assert r.returncode == 0, r.stdout + r.stderr
        out[np_] = d
    s1 = np.genfromtxt(out[1] / "timeseries.csv", delimiter=",", skip_header=1)
    s2 = np.genfromtxt(out[2] / "timeseries.csv", delimiter=",", skip_header=1)
    assert s1.shape == s2.shape
    np.testing.assert_allclose(s2[:, :8], s1[:, :8], rtol=1e-9, atol=1e-9)
    p1 = np.genfromtxt(out[1] / "profiles.csv", delimiter=",", skip_header=1, usecols=(0, 2, 3, 4))
    p2 = np.genfromtxt(out[2] / "profiles.csv", delimiter=",", skip_header=1, usecols=(0, 2, 3, 4))
    w1 = np.genfromtxt(out[1] / "profiles.csv", delimiter=",", skip_header=1, usecols=1, dtype=str)
    w2 = np.genfromtxt(out[2] / "profiles.csv", delimiter=",", skip_header=1, usecols=1, dtype=str)
    assert (w1 == w2).all()
    np.testing.assert_allclose(p2, p1, rtol=1e-9, atol=1e-9)
    summary = json.loads((out[2] / "summary.json").read_text())
    assert summary["model"]["name"] == "plate2d"
    assert (out[2] / "fields.xdmf").is_file()


def test_constrained_transient_on_graded_meshes_converges_to_1d_at_second_order(comm):
    """Unstructured gmsh meshes: the constrained plate's p(τ) tends to the converged 1-D
    run (cells = 512) at rate 2 in h (P1, lumped mass; observed 1.9, 2.0, 2.0)."""
    ref = _run_1d(comm, {**BASE, "cells": 512}, TAU)
    hs = np.array([0.2, 0.1, 0.05])
    err = []
    for h in hs:
        b, _ = _run_2d(comm, {**BASE, "ends": "constrained", "aspect": 2.0, "mesh_h": h,
                              "mesh_h_corner": h}, TAU)  # fmt: skip
        err.append(np.abs(b[:, 3] - ref[:, 3]).max() / np.abs(ref[:, 3]).max())
    assert _slope(hs, err) > 1.8


@pytest.mark.serial
@pytest.mark.parametrize("np_", [1, 2])
def test_demos_run_small(tmp_path, np_):
    """Demos are tests: both plate demos at a small size, serially and on 2 ranks."""
    import os
    import subprocess
    import sys

    from conftest import ROOT, VENV_BIN

    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    env.update(OMP_NUM_THREADS="1", MPLBACKEND="Agg")
    pre = [str(VENV_BIN / "mpirun"), "-n", str(np_)] if np_ > 1 else []
    demos = {
        "plate2d.py": ["--set", "tau_end=0.1", "--set", "mesh_h=0.25", "--set",
                       "mesh_h_corner=0.1", "--set", "output_dtau=0.05"],
        "plate2d_aspect.py": ["--aspects", "1", "2", "--nx", "8"],
    }  # fmt: skip
    for demo, extra in demos.items():
        out = tmp_path / demo
        cmd = [*pre, sys.executable, str(ROOT / "demos" / demo), "--out", str(out), *extra]
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
        assert res.returncode == 0, res.stdout + res.stderr
    run_dir = tmp_path / "plate2d.py"
    assert (run_dir / "profiles.png").is_file()
    assert (run_dir / "fields.xdmf").is_file()
    _check_fields_png(run_dir)
    assert (tmp_path / "plate2d_aspect.py" / "aspect_table.csv").is_file()


@pytest.mark.serial
@pytest.mark.parametrize(
    ("plate_mesh", "cell"),
    [("structured", None), ("structured", "triangle"), ("gmsh", "quadrilateral")],
    ids=["structured-quadrilateral", "structured-triangle", "gmsh-quadrilateral"],
)
def test_every_mesh_and_cell_type_runs_to_the_end_and_renders(tmp_path, plate_mesh, cell):
    """The run reaches summary.json and draws fields_2d.png on every mesh and cell type
    (the structured mesh defaults to quadrilaterals; gmsh triangles: test_demos_run_small).

    The quadrilaterals are drawn as read from fields.h5: their nodes go round the cell
    (not DOLFINx's tensor-product order), so the shoelace areas of the cells sum to the
    plate's area 2 H/L, and a bow-tie would give less.
    """
    sets = ["--set", "model='plate2d'", "--set", f"plate_mesh='{plate_mesh}'",
            "--set", "aspect=1.0", "--set", "tau_end=0.2", "--set", "output_dtau=0.05"]  # fmt: skip
    if plate_mesh == "structured":
        sets += ["--set", "cells=8", "--set", "mesh_nz=4"]
    else:
        sets += ["--set", "mesh_h=0.25", "--set", "mesh_h_corner=0.1"]
    if cell is not None:
        sets += ["--set", f"mesh_cell='{cell}'"]
    r = run_cli("run", *sets, "--out", str(tmp_path), "--no-progress")
    assert r.returncode == 0, r.stdout + r.stderr
    _check_fields_png(tmp_path)
    from fe_frog.models.plate2d.render import read_plate_fields

    d = read_plate_fields(tmp_path / "fields.h5")
    nodes = 3 if cell == "triangle" else 4
    assert d["cells"].shape[1] == nodes
    xy = d["points"][d["cells"]]  # (C, nodes, 2)
    x, y = xy[..., 0], xy[..., 1]
    area = 0.5 * np.abs(np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1))
    assert area.min() > 0.0
    assert area.sum() == pytest.approx(2.0 * 1.0, rel=1e-12)


def _check_fields_png(run_dir):
    """fields_2d.png (pyvista, off-screen) is listed, drawn from the data, and not blank."""
    from matplotlib.image import imread

    from fe_frog.models.plate2d.render import read_plate_fields
    from fe_frog.output.series import xdmf_times

    summary = json.loads((run_dir / "summary.json").read_text())
    assert "fields_2d.png" in summary["files"]["plots"]
    img = imread(run_dir / "fields_2d.png")
    colours = np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 200  # two colour maps with their bars, not an empty frame
    times = xdmf_times(run_dir / "fields.xdmf")
    d = read_plate_fields(run_dir / "fields.h5", tau=times[1] + 0.1 * (times[2] - times[1]))
    assert d["tau"] == pytest.approx(times[1])
    assert d["theta"].shape == (d["points"].shape[0],)
    assert d["s_xx"].shape == (d["cells"].shape[0],)
    assert read_plate_fields(run_dir / "fields.h5")["tau"] == pytest.approx(times[-1])
