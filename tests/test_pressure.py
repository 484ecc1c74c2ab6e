"""The contact pressure as the wall reaction equals eq. (9) on every mesh; σ_xx(±1) does not.

For Lagrange elements the discrete equilibrium makes u_x − Π θ constant, so the
reaction at the wall dofs is exactly ½ ∫ θ_h dx (eq. (9) applied to the discrete θ)
for any mesh and degree. The pointwise stress u_x(±1) − θ(±1) of the same solution
is off by tens of percent on coarse meshes and only converges as h → 0.
"""

from __future__ import annotations

import numpy as np
import pytest

from fe_frog.fem._dolfinx import fem, ufl
from fe_frog.fem.elasticity import Elasticity
from fe_frog.fem.heat import Heat
from fe_frog.fem.mesh import interval
from fe_frog.studies.verification import pressure_errors, slope


@pytest.mark.mpi
@pytest.mark.parametrize("degree", [1, 2])
@pytest.mark.parametrize("cells", [1, 2, 3, 4, 8, 16, 64])
def test_reaction_equals_eq9(comm, cells, degree):
    e = pressure_errors(comm, cells, degree)
    # both walls, to solver precision (LU on a tiny system)
    assert e["reaction_left"] == pytest.approx(e["eq9"], rel=1e-12, abs=1e-13)
    assert e["reaction_right"] == pytest.approx(e["eq9"], rel=1e-12, abs=1e-13)


@pytest.mark.parametrize("degree", [1, 2])
def test_pointwise_stress_only_converges(comm, degree):
    cells = [4, 16, 32, 64, 128, 256]
    res = [pressure_errors(comm, n, degree) for n in cells]
    err_point = [r["pointwise_rel_error"] for r in res]
    # on the coarsest mesh the pointwise wall stress is wrong by tens of percent (P1: 70 %)
    if degree == 1:
        assert err_point[0] > 0.2
    # ... and it converges only at rate k in h (asymptotic range: 32-256 cells) ...
    assert slope(1.0 / np.array(cells[2:]), err_point[2:]) == pytest.approx(degree, abs=0.1)
    # ... while the reaction equals eq. (9) of θ_h on every mesh, to solver precision:
    # round-off of an LU solve with condition number ~ N^2 (N dofs), i.e. eps N^2 |p|
    for n, r in zip(cells, res, strict=True):
        n_dofs = n * degree + 1
        assert r["reaction_minus_eq9"] <= np.finfo(float).eps * n_dofs**2 * abs(r["eq9"])


def test_reaction_of_x_dependent_theta_is_linear(comm):
    """p(a θ1 + b θ2) = a p(θ1) + b p(θ2): the reaction functional the coupler relies on."""
    msh, tags = interval(comm, 7)
    V = fem.functionspace(msh, ("Lagrange", 2))
    Heat(V, ufl.Measure("ds", domain=msh, subdomain_data=tags), 5.0)
    el = Elasticity(V, tags)
    th1, th2 = fem.Function(V), fem.Function(V)
    th1.interpolate(lambda x: np.exp(2.0 * x[0]))
    th2.interpolate(lambda x: x[0] ** 3 + 1.0)
    v1, v2 = th1.x.petsc_vec, th2.x.petsc_vec
    p1, p2 = el(v1), el(v2)
    comb = v1.copy()
    comb.scale(0.3)
    comb.axpy(-1.7, v2)
    assert el(comb) == pytest.approx(0.3 * p1 - 1.7 * p2, rel=1e-12)
