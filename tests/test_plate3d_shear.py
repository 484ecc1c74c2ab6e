"""Friction shear (``friction_shear``) in the 3-D plate and in generalized plane strain.

Reference values and where they come from:

* sides held (frictionless rollers u_y = 0) on a hexahedral tensor mesh: θ, u and the wall
  shear do not depend on y, so the box is its x-z cross-section in plane strain with the
  same shear (docs/plate3d.md §3 with the tangential load added): the static wall maps and
  the transient through stick and slip equal plate2d's to round-off;
* stick keeps the normal-only problem: the series before the first slip equals the
  shear-off run;
* generalized plane strain against a wide 3-D box with free sides at mid-width: with the
  drive alone (no wall shear) they agree to the y-resolution error; with the wall shear
  the 3-D mid-width section carries a bending moment M = −(moment of the tangential loads
  on one half about the cut), the edge couple of the side zones' lower pressure, which does
  not fall with W; with that moment prescribed (``moment``) the generalized section is the
  3-D mid-width one again (docs/thermal-contact.md §6);
* free sides and ends: the wall shear's moment about x is balanced by the d'Alembert force
  of the angular acceleration, so the pins carry no reaction (the full residual vanishes
  off the walls) and MUMPS with pins equals CG with the null space;
* energy balance to round-off; 2 ranks = serial.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest
from conftest import tracked

from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.models.plate2d.mesh import structured_plate
from fe_frog.models.plate2d.static import StaticPlate
from fe_frog.models.plate3d.mesh import structured_box
from fe_frog.models.plate3d.static import StaticBox

SELF = MPI.COMM_SELF
NU = 0.3
A = 2.0


def th_xz(x, k):
    """θ(x, z) with z = x[k] (k = 1 in 2-D, 2 in 3-D): nothing special."""
    return 1.0 + 0.5 * np.cos(3.0 * x[0]) * np.sin(x[k])


def wall_heated(x, k):
    return np.cosh(5.0 * x[0]) / np.cosh(5.0) * (1.0 + 0.3 * np.sin(2.0 * x[k]))


def _sheared(static, ft, point, F, D):
    static.el.enable_shear(point, ft)
    static.el.shear_F, static.el.shear_drive = F, D
    return static


# ------------------------------------------------------------------ sides held = plane strain
@pytest.mark.mpi
@pytest.mark.parametrize("ends", ["free", "constrained"])
@pytest.mark.parametrize("point", ["bottom", "top", "distributed"])
def test_a_box_with_sides_held_and_shear_is_the_plane_strain_section(comm, point, ends):
    F, D, Wa = 0.12, 0.1, 1.5
    msh, ft = structured_plate(comm, A, 8, 8, cell="quadrilateral")
    sp = _sheared(StaticPlate(msh, ft, A, nu=NU, ends=ends, contact="bilateral"), ft, point, F, D)
    w2 = sp.solve(lambda x: th_xz(x, 1))
    mb, fb = structured_box(comm, A, Wa, 8, 3, 8, cell="hexahedron")
    sb = _sheared(StaticBox(mb, fb, A, Wa, nu=NU, ends=ends, sides="constrained",
                            contact="bilateral"), fb, point, F, D)  # fmt: skip
    w3 = sb.solve(lambda x: th_xz(x, 2))
    worst = 0.0
    for y in np.unique(np.round(w3.y, 9)):
        sel = (w3.wall < 0) & np.isclose(w3.y, y)
        worst = max(worst, float(np.abs(w3.P[sel] - w2.P).max()))
    # measured: 2.4e-14 on max |P| ~ 1 (free ends), 4e-15 (constrained)
    assert worst < 3e-13
    assert w3.pbar == pytest.approx(w2.pbar, abs=5e-14)  # measured 4e-15
    sp.destroy()
    sb.destroy()


# stick (θ0 = 3: F0 p̄ > m0 until the plate cools), then slip; pulled from the top (with a
# pushing drive the shear raises p̄ at the onset of slip and set-valued friction chatters,
# docs/thermal-contact.md §6)
STICK_SLIP = {"plate_mesh": "structured", "cells": 8, "aspect": 1.0, "mesh_nz": 4,
              "outputs": ["series"], "fields": False, "contact": "bilateral",
              "friction": "set-valued", "theta0": 3.0, "dt": 0.01, "friction_shear": True,
              "drive_point": "top"}  # fmt: skip


def _rows(comm, kw, tau):
    from fe_frog.run import make_model

    m = tracked(make_model(comm, Scene.from_dict(kw)))
    rows = np.array([(i.tau, i.z, i.zdot, i.p, i.theta_wall, i.energy_residual)
                     for i in m.evolve(tau, 0.25)])  # fmt: skip
    return rows, m


def _box(kw):
    return {**kw, "model": "plate3d", "sides": "constrained", "width_aspect": 1.0, "mesh_ny": 1}


@pytest.mark.mpi
def test_the_box_with_sides_held_runs_as_the_plane_strain_plate_through_stick_and_slip(comm):
    two, _ = _rows(comm, {**STICK_SLIP, "model": "plate2d"}, 0.6)
    box, m = _rows(comm, _box(STICK_SLIP), 0.6)
    assert m.fe.describe()["friction_shear"]["shear_iterations"] > 0
    stuck = two[:, 2] == 0.0
    assert stuck.sum() > 5 and (~stuck).sum() > 5  # both phases are in the run
    assert box.shape == two.shape
    scale = np.abs(two[:, :5]).max(axis=0)
    # measured: 6.8e-14 relative (z), 4.8e-14 (zdot), 3e-15 (p), 1.4e-15 (theta_wall)
    assert np.max(np.abs(box[:, 1:5] - two[:, 1:5]) / scale[1:5]) < 1e-12
    assert np.max(np.abs(box[:, 5])) < 1e-13  # the energy balance, measured 1.3e-15


@pytest.mark.parametrize("model", ["plate3d", "generalized"])
def test_stick_keeps_the_normal_only_problem(model):
    # (generalized: p̄ = (1 − 2ν) θ̄ at uniform θ, a hotter start to stick as long)
    over = _box(STICK_SLIP) if model == "plate3d" else {**STICK_SLIP, "model": "plate2d",
                                                        "plane": "generalized", "theta0": 4.5}
    on, _ = _rows(SELF, over, 0.5)
    off, _ = _rows(SELF, {k: v for k, v in over.items()
                          if k not in ("friction_shear", "drive_point")}, 0.5)  # fmt: skip
    stuck = np.flatnonzero(on[:, 2] != 0.0)[0]  # the first slipping output
    assert stuck > 5
    # in stick the shear is off: the same problem, bit for bit
    np.testing.assert_array_equal(on[:stuck], off[:stuck])
    # and in slip it acts (measured: p̄ moves by 1.7 % (plate3d), 1.1 % (generalized) of max p̄)
    assert np.max(np.abs(on[stuck:, 3] - off[stuck:, 3])) > 1e-3 * np.abs(off[:, 3]).max()


# ------------------------------------------------------------------ the null space in 3-D
@pytest.mark.mpi
def test_free_box_balances_the_shear_moment_and_the_pins_carry_nothing(comm):
    """θ not symmetric in y: the wall shear has a moment about x; the d'Alembert rotation
    force balances it, so the full residual is zero off the wall x-dofs and the pinned
    direct solve equals CG on the null space."""
    Wa, F, D = 1.5, 0.12, 0.1

    def theta(x):
        return 1.0 + 0.5 * np.cos(3.0 * x[0]) * np.sin(x[2]) * (1.0 + 0.4 * x[1])

    maps = {}
    for solver in ("mumps", "cg-gamg"):
        mb, fb = structured_box(comm, A, Wa, 6, 5, 6, cell="hexahedron")
        sb = _sheared(StaticBox(mb, fb, A, Wa, nu=NU, ends="free", sides="free",
                                solver=solver, rtol=1e-13), fb, "bottom", F, D)  # fmt: skip
        maps[solver] = sb.solve(theta)
        el = sb.el
        assert el._shear_rot is not None
        u, _ = el.solve(sb.theta.x.petsc_vec)
        r = el.A_full.createVecLeft()
        el.A_full.mult(u, r)
        r.axpy(-1.0, el._f)
        a = r.array.copy()
        a[el.wall_x] = 0.0
        res = comm.allreduce(float(np.abs(a).max(initial=0.0)), op=MPI.MAX)
        moment = el._shear_load.dot(el._shear_vecs["rot_mode"])
        # measured: 1.0e-14 (mumps), 4.7e-15 (cg) against loads of 0.18; the moment 4e-17
        assert res < 1e-13 and abs(moment) < 1e-15
        r.destroy()
        sb.destroy()
    # measured: 1.6e-13 (CG to rtol 1e-13)
    assert np.abs(maps["mumps"].P - maps["cg-gamg"].P).max() < 2e-12


# ------------------------------------------------------------------ generalized vs a wide box
def _mid_width(comm, point, F, D, Wa, ny, *, moment_from_3d=False):
    """max |P_3D(W/2, z) − P_GPS(z)| / max |P_GPS|, and the 3-D half-plate load moment."""
    msh, ft = structured_plate(comm, A, 8, 8)
    sp = _sheared(StaticPlate(msh, ft, A, nu=NU, ends="free", plane="generalized"), ft, point,
                  F, D)  # fmt: skip
    mb, fb = structured_box(comm, A, Wa, 8, ny, 8)
    sb = _sheared(StaticBox(mb, fb, A, Wa, nu=NU, ends="free", sides="free"), fb, point, F, D)
    w3 = sb.solve(lambda x: wall_heated(x, 2))
    # the moment of the tangential loads on the half y > W/2 about the cut (z rows of the
    # converged load; the drive, the d'Alembert force and the wall shear)
    el = sb.el
    xy = el.W.tabulate_dof_coordinates()[: el._n_owned // 3]
    fz = el._shear_load.array_r[2::3]
    half = xy[:, 1] > 0.5 * Wa + 1e-9
    m_half = comm.allreduce(float(np.sum(fz[half] * (xy[half, 1] - 0.5 * Wa))), op=MPI.SUM)
    if moment_from_3d:
        sp.el.moment = -m_half  # the section's moment that balances the half's loads
    w2 = sp.solve(lambda x: wall_heated(x, 1))
    sel = (w3.wall < 0) & np.isclose(w3.y, 0.5 * Wa)
    p2 = np.interp(w3.z[sel], w2.z, w2.P)
    err = float(np.abs(w3.P[sel] - p2).max() / np.abs(p2).max())
    sp.destroy()
    sb.destroy()
    return err, m_half


@pytest.mark.mpi
def test_generalized_with_the_drive_alone_is_the_mid_width_of_a_wide_box(comm):
    """No wall shear (F = 0), a pushing drive and its d'Alembert force: uniform along y, so
    the mid-width of a wide free box is the generalized section (the y-resolution error,
    falling at rate 2 in h_y: observed 1.75e-3, 4.5e-4 for ny = 20, 40 at W/L = 10)."""
    e = [_mid_width(comm, "bottom", 0.0, 0.1, 10.0, ny)[0] for ny in (20, 40)]
    assert e[1] < 5e-3 and e[1] < 0.5 * e[0]


@pytest.mark.mpi
def test_the_wall_shear_bends_a_wide_box_by_its_edge_couple(comm):
    """F = 0.12, D = 0.1 (pushing): the side zones carry less pressure, hence less shear; the
    uniform d'Alembert force then leaves a couple at each side that bends the whole box
    about x, the same for every W (observed half-plate moment 0.011274 at W/L = 10,
    0.011289 at 20). The generalized section with M = 0 misses it (observed 1.04 % in P at
    mid-width for both, not falling with W or h_y); with M set to that couple it is the 3-D
    mid-width section again, to the y-resolution error (observed 2.4e-3, 6.0e-4, 1.5e-4 for
    ny = 20, 40, 80: rate 2)."""
    e0_10, m10 = _mid_width(comm, "bottom", 0.12, 0.1, 10.0, 20)
    e0_20, m20 = _mid_width(comm, "bottom", 0.12, 0.1, 20.0, 40)
    assert m10 == pytest.approx(m20, rel=1e-2)  # the couple does not depend on W
    assert e0_10 > 5e-3 and e0_20 > 5e-3  # M = 0: a model error that does not go away
    e = [_mid_width(comm, "bottom", 0.12, 0.1, 10.0, ny, moment_from_3d=True)[0]
         for ny in (20, 40)]  # fmt: skip
    assert e[1] < 6e-3 and e[1] < 0.5 * e[0]


def test_generalized_shear_meets_the_resultant_conditions_and_bends_the_section():
    """N = M = 0 with the shear in place (the shear's axial strain enters s_yy through
    ν' tr e), and the shear changes the bending e1 (without it e1 = −0.025, with it −0.080
    for this θ); the constrained ends carry the moment (e1 = 0) and keep p̄ = κ θ̄."""
    out = {}
    for ends in ("free", "constrained"):
        msh, ft = structured_plate(SELF, A, 8, 8)
        sp = StaticPlate(msh, ft, A, nu=NU, ends=ends, plane="generalized")
        off = sp.solve(lambda x: wall_heated(x, 1))
        e_off = sp.el.e
        _sheared(sp, ft, "bottom", 0.12, 0.1)
        on = sp.solve(lambda x: wall_heated(x, 1))
        u, _ = sp.el.solve(sp.theta.x.petsc_vec)
        n, m = sp.el.resultants(sp.theta.x.petsc_vec, u)
        assert abs(n) < 1e-14  # measured 0
        if ends == "free":
            assert abs(m) < 1e-14  # measured 5e-17
            assert abs(sp.el.e[1] - e_off[1]) > 0.01
        else:
            assert sp.el.e[1] == 0.0
            k = (1.0 - 2.0 * NU) / (1.0 - NU)
            assert on.pbar == pytest.approx(k * on.theta_bar, abs=1e-14)  # measured 1e-16
        out[ends] = (off.pbar, on.pbar)
        sp.destroy()
    assert out["free"][1] > 1.1 * out["free"][0]  # a pushing drive raises p̄ (+29 % here)


# ------------------------------------------------------------------ runs: energy, MPI, input
@pytest.mark.mpi
@pytest.mark.parametrize("model", ["plate3d", "generalized"])
def test_shear_runs_on_two_ranks_equal_the_serial_run(comm, model):
    if model == "plate3d":
        over = {**STICK_SLIP, "model": "plate3d", "width_aspect": 1.0, "mesh_ny": 2}
    else:
        over = {**STICK_SLIP, "model": "plate2d", "plane": "generalized", "theta0": 4.5}
    par, _ = _rows(comm, over, 0.45)
    ser, _ = _rows(SELF, over, 0.45)
    scale = np.maximum(np.abs(ser[:, :5]).max(axis=0), 1e-300)
    # measured on 2 ranks: 1.9e-15 (plate3d), 7.1e-15 (generalized) relative; the energy
    # residual 5e-15, 7e-15
    assert np.max(np.abs(par[:, :5] - ser[:, :5]) / scale) <= 1e-13
    assert np.max(np.abs(par[:, 5])) < 1e-13 and np.any(ser[:, 2] != 0.0)


def test_the_unilateral_free_box_with_shear_keeps_its_energy_balance():
    """Unilateral walls, free sides and ends, regularized friction from rest: the contact
    set changes (the cold box's edges), the shear acts from the second step."""
    over = {"model": "plate3d", "plate_mesh": "structured", "cells": 4, "aspect": 1.0,
            "width_aspect": 1.0, "mesh_ny": 2, "mesh_nz": 2, "outputs": ["series"],
            "fields": False, "contact": "unilateral", "friction_shear": True, "dt": 0.01}
    rows, m = _rows(SELF, over, 1.0)
    assert m.fe.contact_updates > 0 and m.fe.describe()["friction_shear"]["shear_updates"] > 0
    assert np.max(np.abs(rows[:, 5])) < 1e-13  # measured 1.1e-14


@pytest.mark.parametrize("model", ["fe", "modal", "lumped", "auto"])
def test_friction_shear_is_rejected_for_the_1d_models(model):
    with pytest.raises(ParameterError) as exc:
        Scene.from_dict({"model": model, "friction_shear": True})
    assert "friction_shear" in str(exc.value) and f"model = {model!r}" in str(exc.value)


def test_the_planner_maps_a_sheared_box_with_sides_held_to_plane_strain_only():
    """Sides held: the plane-strain section with the same shear (the identity tested above);
    ends held: the box is loaded along z, across its x-y section: plate3d stays."""
    from fe_frog.analysis.planner import plan_scene
    from fe_frog.analysis.tiers import cheapest_tier

    base = {"friction_shear": True, "drive_point": "top", "outputs": ["series"],
            "fields": False}  # fmt: skip
    plan = plan_scene(Scene.from_dict({**base, "model": "auto", "sides": "constrained"}))
    assert plan.scene["model"] == "plate2d" and plan.scene["plane"] is None
    assert plan.scene["friction_shear"] and plan.scene["drive_point"] == "top"
    tier = cheapest_tier(Scene.from_dict({**base, "model": "plate3d", "ends": "constrained"}))
    assert tier.scene["model"] == "plate3d"
    assert any("x-y cross-section: friction_shear" in r for r in tier.rejected)
    assert any("1-D layer: friction_shear" in r for r in tier.rejected)
