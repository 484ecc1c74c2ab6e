"""elastic_solver = "auto": the measured fastest elasticity solver per size (docs/plate3d.md §7).

The rule (benchmarks/plate3d_solvers.py measures the crossover): MUMPS in 2-D; in 3-D
MUMPS up to PLATE3D_AUTO_MUMPS_MAX_DOFS elastic dofs and CG + GAMG above. Both solvers
give the same answer (the null space is removed exactly either way), so the choice is
one of speed and memory; the scene rejects structured boxes beyond what fits.
"""

from __future__ import annotations

import numpy as np
import pytest

from fe_frog.config.scene import Scene
from fe_frog.config.spec import (
    PLATE3D_AUTO_MUMPS_MAX_DOFS,
    PLATE3D_MAX_DOFS,
    PLATE3D_MUMPS_MAX_DOFS,
)
from fe_frog.core.parameters import ParameterError
from fe_frog.models.plate2d import solvers

BOX = {"model": "plate3d", "cells": 4, "plate_mesh": "structured", "aspect": 1.0,
       "width_aspect": 1.0, "mesh_ny": 2, "mesh_nz": 2, "outputs": ["series"],
       "fields": False, "contact": "unilateral", "tau_end": 0.3, "dt": 0.01}  # fmt: skip


def test_auto_is_mumps_up_to_the_crossover_and_cg_gamg_above():
    n = PLATE3D_AUTO_MUMPS_MAX_DOFS
    assert solvers.elastic_solver_kind("auto", n, 3) == "mumps"
    assert solvers.elastic_solver_kind("auto", n + 1, 3) == "cg-gamg"
    assert solvers.elastic_solver_kind("auto", 10 * n, 2) == "mumps"
    for kind in ("mumps", "cg-gamg"):
        assert solvers.elastic_solver_kind(kind, 10 * n, 3) == kind
        assert solvers.elastic_solver_kind(kind, 10, 3) == kind
    assert Scene.from_dict({"model": "plate3d"}).values["elastic_solver"] == "auto"


def _series(monkeypatch, limit):
    from mpi4py import MPI

    from fe_frog.run import make_model

    monkeypatch.setattr(solvers, "PLATE3D_AUTO_MUMPS_MAX_DOFS", limit)
    m = make_model(MPI.COMM_SELF, Scene.from_dict(BOX))
    rows = np.array([(i.tau, i.zdot, i.p, i.theta_wall) for i in m.evolve()])
    return rows, m.fe.describe()["elastic_solver"]


def test_the_model_takes_the_rule_and_both_solvers_agree(monkeypatch):
    a, kind_a = _series(monkeypatch, PLATE3D_AUTO_MUMPS_MAX_DOFS)
    b, kind_b = _series(monkeypatch, 10)  # the same box above a lowered crossover
    assert (kind_a, kind_b) == ("mumps", "cg-gamg")
    # CG stops at ksp_rtol = 1e-10: measured up to 4.9e-11 (p) of each column's largest value
    for k in range(a.shape[1]):
        np.testing.assert_allclose(b[:, k], a[:, k], rtol=0, atol=1e-8 * np.abs(a[:, k]).max())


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
