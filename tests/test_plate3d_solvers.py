"""elastic_solver = "auto": the elasticity solver per size and per operator (docs/plate3d.md §7).

The rule (fe_frog/core/solver_costs.py, on the costs benchmarks/plate3d_solvers.py measured):
MUMPS in 2-D; in 3-D MUMPS outright where its set-up is cheap, CG + GAMG where MUMPS would
not fit, and between them CG + GAMG that factorizes an operator (contact set) with MUMPS
once it has served K = S_M / (s_G − s_M) solves (ski rental). Both solvers give the same
answer (the null space is removed exactly either way: pinned for MUMPS, projected for CG),
so the choice is one of speed and memory; the scene rejects structured boxes beyond what
fits.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from fe_frog.config.scene import Scene
from fe_frog.config.spec import PLATE3D_MAX_DOFS, PLATE3D_MUMPS_MAX_DOFS
from fe_frog.core import solver_costs
from fe_frog.core.parameters import ParameterError
from fe_frog.core.solver_costs import MEASURED, SolverChoice, SolverCosts, choose
from fe_frog.models.plate2d import solvers

BOX = {"model": "plate3d", "cells": 4, "plate_mesh": "structured", "aspect": 1.0,
       "width_aspect": 1.0, "mesh_ny": 2, "mesh_nz": 2, "outputs": ["series"],
       "fields": False, "contact": "unilateral", "tau_end": 0.3, "dt": 0.01}  # fmt: skip


def test_the_costs_pass_through_the_measured_sizes():
    for n, (sm, ssm, gib, sg, ssg) in MEASURED.items():
        c = SolverCosts(n)
        for got, want in ((c.mumps_setup, sm), (c.mumps_solve, ssm), (c.mumps_gib, gib),
                          (c.gamg_setup, sg), (c.gamg_solve, ssg)):  # fmt: skip
            assert math.isclose(got, want, rel_tol=1e-12)
        assert c.switch_after() == math.ceil(sm / (ssg - ssm))


def test_auto_takes_mumps_outright_small_switches_between_and_gamg_beyond_memory():
    big = PLATE3D_MUMPS_MAX_DOFS
    small = choose(3_000, mumps_max=big, memory_gib=24.0)
    assert (small.kind, small.switch_after) == ("mumps", None)
    mid = choose(98_304, mumps_max=big, memory_gib=24.0)
    assert mid.kind == "cg-gamg" and mid.switch_after == SolverCosts(98_304).switch_after()
    # MUMPS at 6e5 dofs would need about 12.7 GiB: more than half of 24 GiB
    assert choose(600_000, mumps_max=big, memory_gib=24.0).switch_after is None
    assert choose(600_000, mumps_max=big, memory_gib=64.0).switch_after is not None
    assert "limit" in choose(big + 1, mumps_max=big, memory_gib=1e6).why
    # a bilateral run keeps one operator: with at least K fixed steps, MUMPS from the start
    k = mid.switch_after
    for steps, kind in ((k, "mumps"), (k - 1, "cg-gamg")):
        c = choose(98_304, mumps_max=big, memory_gib=24.0, one_operator_solves=steps)
        assert c.kind == kind
    # the cheap-set-up bound: outright exactly where MUMPS's set-up + solve <= 2 x GAMG's
    for n in (5_000, 20_000, 40_000, 60_000):
        c = SolverCosts(n)
        want = c.mumps_setup + c.mumps_solve <= 2.0 * (c.gamg_setup + c.gamg_solve)
        assert (choose(n, mumps_max=big, memory_gib=1e6).kind == "mumps") == want
    for kind in ("mumps", "cg-gamg"):
        assert solvers.elastic_solver_kind(kind, 10 * big, 3).kind == kind
    assert solvers.elastic_solver_kind("auto", 10 * big, 2).kind == "mumps"
    assert Scene.from_dict({"model": "plate3d"}).values["elastic_solver"] == "auto"


@pytest.mark.parametrize("n", [50_000, 98_304, 292_008])
def test_the_rule_costs_at_most_twice_the_better_fixed_solver_plus_a_gamg_setup(n):
    # the ski-rental bound, per operator, on random operator lifetimes from 1 to 5 K solves
    c = SolverCosts(n)
    k = c.switch_after()
    rng = random.Random(n)
    worst = 0.0
    for _ in range(200):
        uses = [rng.randint(1, 5 * k) for _ in range(rng.randint(1, 8))]
        best = min(c.cost("mumps", uses), c.cost("cg-gamg", uses))
        slack = len(uses) * (c.gamg_setup + c.gamg_solve)  # a GAMG set-up, K's rounding
        assert c.cost("auto", uses) <= 2.0 * best + slack
        worst = max(worst, c.cost("auto", uses) / best)
    assert worst > 1.2  # the bound is approached, not met trivially


def _series(monkeypatch, choice):
    from mpi4py import MPI

    from fe_frog.run import make_model

    monkeypatch.setattr(solvers, "choose", lambda dofs, **kw: choice)
    m = make_model(MPI.COMM_SELF, Scene.from_dict(BOX))
    rows = np.array([(i.tau, i.zdot, i.p, i.theta_wall) for i in m.evolve()])
    return rows, m.fe.describe()


def test_the_model_takes_the_rule_and_every_solver_agrees(monkeypatch):
    a, da = _series(monkeypatch, SolverChoice("mumps", None, "test"))
    b, db = _series(monkeypatch, SolverChoice("cg-gamg", None, "test"))
    c, dc = _series(monkeypatch, SolverChoice("cg-gamg", 5, "test"))
    assert (da["elastic_solver"], db["elastic_solver"]) == ("mumps", "cg-gamg")
    assert db["elastic_solver_rule"]["operators_switched_to_mumps"] == 0
    # the switched run's operators moved to MUMPS after 5 solves each (its lifted-off
    # sets too: the unilateral box changes its contact set in this transient)
    assert dc["elastic_solver_rule"]["operators_switched_to_mumps"] >= 1
    assert dc["elastic_solver_rule"]["switch_after"] == 5
    # CG stops at ksp_rtol = 1e-10: measured up to 4.9e-11 (p) of each column's largest value
    for other in (b, c):
        for k in range(a.shape[1]):
            np.testing.assert_allclose(other[:, k], a[:, k], rtol=0,
                                       atol=1e-8 * np.abs(a[:, k]).max())  # fmt: skip


def test_the_memory_of_the_machine_is_read():
    assert solver_costs.machine_gib() > 0.5


@pytest.mark.parametrize(
    ("cells", "solver", "ok"),
    [
        (40, "auto", True),  # 40 × 80 × 80 hexahedra at W = H = 4: 8.0e5 dofs, CG + GAMG
        (40, "mumps", False),  # more than PLATE3D_MUMPS_MAX_DOFS for the direct solver
        (64, "auto", False),  # the default cells = 64: 3.2e6 dofs, more than PLATE3D_MAX_DOFS
        (64, "cg-gamg", False),
    ],
)
def test_structured_boxes_beyond_memory_are_rejected(cells, solver, ok):
    dofs = 3 * (cells + 1) * (2 * cells + 1) ** 2
    assert (dofs <= PLATE3D_MUMPS_MAX_DOFS, dofs <= PLATE3D_MAX_DOFS) == (
        (False, True) if cells == 40 else (False, False)
    )
    scene = {"model": "plate3d", "plate_mesh": "structured", "cells": cells,
             "elastic_solver": solver}  # fmt: skip
    if ok:
        Scene.from_dict(scene)
    else:
        with pytest.raises(ParameterError, match=r"elastic dofs, more than"):
            Scene.from_dict(scene)


@pytest.mark.mpi
def test_the_switch_is_collective_and_rank_independent(monkeypatch):
    # every rank counts the same solves on the same operator, so all switch together;
    # the switched run on the communicator equals the serial MUMPS run
    from mpi4py import MPI

    from fe_frog.run import make_model

    ref, _ = _series(monkeypatch, SolverChoice("mumps", None, "test"))
    monkeypatch.setattr(solvers, "choose", lambda dofs, **kw: SolverChoice("cg-gamg", 3, "t"))
    m = make_model(MPI.COMM_WORLD, Scene.from_dict(BOX))
    rows = np.array([(i.tau, i.zdot, i.p, i.theta_wall) for i in m.evolve()])
    d = m.fe.describe()
    assert d["elastic_solver_rule"]["operators_switched_to_mumps"] >= 1
    counts = MPI.COMM_WORLD.allgather(d["elastic_solver_rule"]["operators_switched_to_mumps"])
    assert len(set(counts)) == 1
    for k in range(ref.shape[1]):
        np.testing.assert_allclose(rows[:, k], ref[:, k], rtol=0,
                                   atol=1e-8 * np.abs(ref[:, k]).max())  # fmt: skip
