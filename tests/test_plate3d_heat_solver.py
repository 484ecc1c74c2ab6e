"""heat_solver = "auto": the plate's heat solver per operator (docs/plate3d.md §7).

The rule (fe_frog/core/solver_costs.py, on the costs benchmarks/plate3d_heat_solvers.py
measured): MUMPS in 2-D (the results of before the rule); in 3-D, per operator M + c Kt
(one per c and open set), CG + Jacobi where its stiffness number σ = c max_i (Kt_ii / m_i)
is small and CG + GAMG above. The solvers agree to CG's ksp_rtol, so the choice is one of
speed.
"""

from __future__ import annotations

import numpy as np
import pytest

from fe_frog.config.scene import Scene
from fe_frog.core import solver_costs
from fe_frog.core.solver_costs import HEAT_JACOBI_SIGMA, HEAT_MUMPS_BELOW, heat_choice
from fe_frog.models.plate2d import solvers

BOX = {"model": "plate3d", "cells": 4, "plate_mesh": "structured", "aspect": 1.0,
       "width_aspect": 1.0, "mesh_ny": 2, "mesh_nz": 2, "outputs": ["series"],
       "fields": False, "contact": "unilateral", "tau_end": 0.1, "dt": 0.01}  # fmt: skip


def test_auto_is_the_default_and_mumps_in_2d():
    assert Scene.from_dict({"model": "plate3d"}).values["heat_solver"] == "auto"
    assert Scene.from_dict({"model": "plate2d"}).values["heat_solver"] == "auto"
    assert solvers.heat_solver_kind("auto", 2) == "mumps"
    assert solvers.heat_solver_kind("auto", 3) == "auto"  # resolved per operator
    for kind in ("mumps", "cg-gamg", "cg-jacobi"):
        assert solvers.heat_solver_kind(kind, 2) == solvers.heat_solver_kind(kind, 3) == kind


@pytest.mark.parametrize("dofs", [97_336, 357_911])
def test_the_rule_takes_jacobi_below_its_threshold_and_gamg_above(dofs):
    s0, p = HEAT_JACOBI_SIGMA
    limit = s0 * (dofs / 1e5) ** p
    # the case-4 fixed step (c = 1.33e-3) on the box of this size: σ = 8 c / (3 h²), h = 2/n
    n = round(dofs ** (1 / 3)) - 1
    assert heat_choice(8.0 * 1.333e-3 / (3.0 * (2.0 / n) ** 2), dofs).kind == "cg-jacobi"
    assert heat_choice(0.99 * limit, dofs).kind == "cg-jacobi"
    assert heat_choice(1.01 * limit, dofs).kind == "cg-gamg"


def test_small_boxes_keep_mumps():
    for sigma in (1e-3, 1.0, 1e3):
        assert heat_choice(sigma, HEAT_MUMPS_BELOW - 1).kind == "mumps"
        assert heat_choice(sigma, HEAT_MUMPS_BELOW).kind != "mumps"


def test_the_stiffness_number_of_the_uniform_box():
    # Q1 hexahedra, lumped mass, Bi = 0: K_ii = 8h/3 and m_i = h³ inside, both halved per
    # free face, so every row has K_ii / m_i = 8 / (3 h²) (benchmarks/plate3d_heat_solvers.py's
    # sigma())
    from fe_frog.fem._dolfinx import MPI, fem, ufl
    from fe_frog.models.plate2d.heat2d import Heat2D
    from fe_frog.models.plate3d.mesh import LEFT, RIGHT, structured_box

    n, c = 6, 0.01
    msh, ft = structured_box(MPI.COMM_WORLD, 2.0, 2.0, n, n, n)
    V = fem.functionspace(msh, ("Lagrange", 1))
    ds = ufl.Measure("ds", domain=msh, subdomain_data=ft)
    heat = Heat2D(V, ds((LEFT, RIGHT)), 0.0, solver="auto", prefix="test_sigma_")
    cK = heat.Kt.copy()
    cK.scale(c)
    assert heat.stiffness(cK) == pytest.approx(8.0 * c / (3.0 * (2.0 / n) ** 2), rel=1e-12)
    # with Bi the wall rows add Bi B_ii / m_i = Bi (4 h² / 9) / (h³ / 2): the maximum
    walls = Heat2D(V, ds((LEFT, RIGHT)), 5.0, solver="auto", prefix="test_sigma_bi_")
    cKb = walls.Kt.copy()
    cKb.scale(c)
    h = 2.0 / n
    assert walls.stiffness(cKb) == pytest.approx(c * (8.0 / (3 * h * h) + 8.0 * 5.0 / (9 * h)),
                                                 rel=1e-12)  # fmt: skip
    cKb.destroy()
    walls.destroy()
    heat._op(c, keep=True)
    assert heat.kinds == {heat_choice(heat.sigmas[0], V.dofmap.index_map.size_global).kind: 1}
    cK.destroy()
    heat.destroy()


def _series(comm, **over):
    from fe_frog.run import make_model

    m = make_model(comm, Scene.from_dict({**BOX, **over}))
    rows = np.array([(i.tau, i.zdot, i.p, i.theta_wall) for i in m.evolve()])
    return rows, m.fe.describe()


def _split(monkeypatch, comm):
    """Put the threshold between BDF2's σ (c = 2 dt / 3) and the first step's (backward
    Euler, c = dt), read from a run with CG + Jacobi throughout (returned too): the next run
    builds operators of both kinds."""
    monkeypatch.setattr(solver_costs, "HEAT_MUMPS_BELOW", 0)  # the box is small
    monkeypatch.setattr(solver_costs, "HEAT_JACOBI_SIGMA", (np.inf, 0.0))
    rows, d = _series(comm)
    assert set(d["heat_solver_rule"]["operators"]) == {"cg-jacobi"}
    lo, hi = d["heat_solver_rule"]["sigma_range"]
    assert hi == pytest.approx(1.5 * lo, rel=1e-12)  # the same Kt, scaled by c
    monkeypatch.setattr(solver_costs, "HEAT_JACOBI_SIGMA", (0.5 * (lo + hi), 0.0))
    return rows


def test_a_run_under_auto_equals_the_mumps_run(monkeypatch):
    from mpi4py import MPI

    ref, dref = _series(MPI.COMM_SELF, heat_solver="mumps")
    same, dsame = _series(MPI.COMM_SELF)  # the default: a small box keeps MUMPS
    assert set(dsame["heat_solver_rule"]["operators"]) == {"mumps"}
    assert np.array_equal(same, ref)
    jac = _split(monkeypatch, MPI.COMM_SELF)
    got, d = _series(MPI.COMM_SELF)
    assert dref["heat_solver"] == "mumps" and "heat_solver_rule" not in dref
    assert d["heat_solver"] == "auto"
    rule = d["heat_solver_rule"]
    assert rule["operators"].get("cg-jacobi", 0) >= 1 and rule["operators"].get("cg-gamg", 0) >= 1
    assert "cg-jacobi" in rule["why"]
    # CG stops at ksp_rtol = 1e-10 on the unpreconditioned residual
    for other in (jac, got):
        for k in range(ref.shape[1]):
            np.testing.assert_allclose(other[:, k], ref[:, k], rtol=0,
                                       atol=1e-8 * np.abs(ref[:, k]).max())  # fmt: skip


def test_a_2d_plate_under_auto_keeps_mumps():
    from mpi4py import MPI

    from fe_frog.run import make_model

    scene = {"model": "plate2d", "cells": 4, "aspect": 1.0, "outputs": ["series"],
             "fields": False, "tau_end": 0.02, "dt": 0.01}  # fmt: skip
    m = make_model(MPI.COMM_SELF, Scene.from_dict(scene))
    assert m.fe.heat.solver_kind == "mumps"
    assert m.fe.describe()["heat_solver"] == "mumps"


@pytest.mark.mpi
def test_auto_on_the_communicator_equals_the_serial_mumps_run(monkeypatch):
    from mpi4py import MPI

    ref, _ = _series(MPI.COMM_SELF, heat_solver="mumps")
    _split(monkeypatch, MPI.COMM_WORLD)
    got, d = _series(MPI.COMM_WORLD)
    kinds = MPI.COMM_WORLD.allgather(d["heat_solver_rule"]["operators"])
    assert all(k == kinds[0] for k in kinds)  # σ is a global max: every rank agrees
    for k in range(ref.shape[1]):
        np.testing.assert_allclose(got[:, k], ref[:, k], rtol=0,
                                   atol=1e-8 * np.abs(ref[:, k]).max())  # fmt: skip


def test_a_restart_under_the_iterative_rule_continues_bit_for_bit(monkeypatch, tmp_path):
    # "auto" starts CG from zero, so a solve depends on its right-hand side alone: the
    # held box with wall layers (tests/test_plate_wall_layers.py) checkpointed at τ = 0.25
    # and continued is the whole run, bit for bit, with every heat operator on CG + Jacobi
    from mpi4py import MPI

    from test_plate_wall_layers import BRONZE, HELD, STEEL, _model, _restarted_is_whole

    monkeypatch.setattr(solver_costs, "HEAT_MUMPS_BELOW", 0)
    kw = {**HELD["plate3d"], "cells": 8, "contact": "bilateral", **STEEL,
          "heat_partition": 0.6, "wall_right": {**BRONZE, "heat_partition": "contact"}}  # fmt: skip
    m = _model(MPI.COMM_SELF, kw)
    for _ in m.evolve(0.02, 0.02):
        pass
    assert set(m.fe.describe()["heat_solver_rule"]["operators"]) == {"cg-jacobi"}
    _restarted_is_whole(MPI.COMM_SELF, tmp_path / "ck.npz", kw, lambda first, second: None)
