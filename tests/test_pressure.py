"""The contact pressure as the wall reaction equals eq. (9) on every mesh; σ_xx(±1) does not.

For Lagrange elements the discrete equilibrium makes u_x − Π θ constant, so the
reaction at the wall dofs is exactly ½ ∫ θ_h dx (eq. (9) applied to the discrete θ)
for any mesh and degree. The pointwise stress u_x(±1) − θ(±1) of the same solution
is off by tens of percent on coarse meshes and only converges as h → 0.
"""

from __future__ import annotations

import numpy as np
import pytest

from fe_frog._dolfinx import fem, ufl
from fe_frog.elasticity import Elasticity
from fe_frog.heat import Heat
from fe_frog.mesh import interval


def _theta(x):
    return np.exp(2.0 * x[0]) + np.cos(3.0 * x[0])


# ½ ∫_{-1}^{1} (e^{2x} + cos 3x) dx, eq. (9) of the continuous field
P_EXACT = 0.5 * (np.sinh(2.0) + 2.0 * np.sin(3.0) / 3.0)


def _setup(comm, cells, degree):
    msh, tags = interval(comm, cells)
    V = fem.functionspace(msh, ("Lagrange", degree))
    ds = ufl.Measure("ds", domain=msh, subdomain_data=tags)
    heat = Heat(V, ds, 5.0)
    el = Elasticity(V, tags)
    th = fem.Function(V)
    th.interpolate(_theta)
    return heat, el, th


@pytest.mark.parametrize("degree", [1, 2])
@pytest.mark.parametrize("cells", [1, 2, 3, 4, 8, 16, 64])
def test_reaction_equals_eq9(comm, cells, degree):
    heat, el, th = _setup(comm, cells, degree)
    u = el.solve(th.x.petsc_vec)
    r_left, r_right = el.reactions(u, th.x.petsc_vec)
    p_eq9 = 0.5 * heat.integral(th.x.petsc_vec)
    # both walls, to solver precision (LU on a tiny system)
    assert r_left == pytest.approx(p_eq9, rel=1e-12, abs=1e-13)
    assert -r_right == pytest.approx(p_eq9, rel=1e-12, abs=1e-13)
    assert el(th.x.petsc_vec) == pytest.approx(p_eq9, rel=1e-12)


@pytest.mark.parametrize("degree", [1, 2])
def test_pointwise_stress_only_converges(comm, degree):
    cells = [4, 16, 32, 64, 128, 256]
    err_point, err_react = [], []
    for n in cells:
        heat, el, th = _setup(comm, n, degree)
        el.solve(th.x.petsc_vec)
        el.u.x.scatter_forward()
        s_left, s_right = el.pointwise_wall_stress(el.u, th)
        p_reac = el(th.x.petsc_vec)
        err_point.append(max(abs(-s_left - P_EXACT), abs(-s_right - P_EXACT)) / P_EXACT)
        err_react.append(abs(p_reac - 0.5 * heat.integral(th.x.petsc_vec)))
    # on the coarsest mesh the pointwise wall stress is wrong by tens of percent (P1)
    if degree == 1:
        assert err_point[0] > 0.2
    # ... and it converges only at rate k in h (asymptotic range: 32-256 cells) ...
    rate = np.polyfit(np.log(1.0 / np.array(cells[2:])), np.log(err_point[2:]), 1)[0]
    assert rate == pytest.approx(degree, abs=0.1)
    # ... while the reaction equals eq. (9) of θ_h on every mesh
    assert max(err_react) < 1e-12


def test_reaction_of_x_dependent_theta_is_linear(comm):
    """p(a θ1 + b θ2) = a p(θ1) + b p(θ2): the reaction functional the coupler relies on."""
    _, el, th = _setup(comm, 7, 2)
    th2 = fem.Function(th.function_space)
    th2.interpolate(lambda x: x[0] ** 3 + 1.0)
    v1, v2 = th.x.petsc_vec, th2.x.petsc_vec
    p1, p2 = el(v1), el(v2)
    comb = v1.copy()
    comb.scale(0.3)
    comb.axpy(-1.7, v2)
    assert el(comb) == pytest.approx(0.3 * p1 - 1.7 * p2, rel=1e-12)
