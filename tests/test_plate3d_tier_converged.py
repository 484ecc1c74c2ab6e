"""The meshes of the converged tier study (benchmarks/plate3d_tier_converged.py, §6).

The study solves each free box on its quarter, on tensor meshes refined toward the free
edges (`edge_nodes`, `wall_nodes`). It relies on the quarter giving the whole box's
unilateral solution also when W ≠ H (the mirror images of the quarter's node lines make
the whole box's mesh), which is checked here against the whole box itself.
"""

from __future__ import annotations

import numpy as np
import pytest

from fe_frog.models.plate3d.mesh import edge_nodes, quarter_tags, tensor_box, wall_nodes
from fe_frog.models.plate3d.static import StaticBox

NU = 0.3
KAPPA = 1.0 - 2.0 * NU


def _theta(x):
    return np.cosh(5.0 * x[0]) / np.cosh(5.0)


def test_edge_nodes_refine_the_zone_and_grow_to_the_far_cells():
    n = edge_nodes(4.0, 1.0 / 16, 0.5, 1.0)
    h = np.diff(n)
    assert n[0] == 0.0 and n[-1] == 4.0 and np.all(h > 0.0)
    assert np.allclose(h[:8], 1.0 / 16, rtol=1e-12)  # the zone (0, 0.5)
    assert np.all(h[8:] >= 1.0 / 16) and h.max() <= 1.0 + 1e-12
    assert np.all(h[9:] / h[8:-1] <= 2.0 + 1e-12)  # growth by at most 2 per cell
    small = edge_nodes(0.5, 1.0 / 8, 0.5, 1.0)  # shorter than the zone: equal cells
    assert np.allclose(np.diff(small), 1.0 / 8)
    x = wall_nodes(1.0 / 16, 0.25, 0.125)
    assert np.allclose(x, -x[::-1], atol=1e-15) and x[0] == -1.0 and x[-1] == 1.0
    assert np.allclose(np.diff(x)[:4], 1.0 / 16)
    with pytest.raises(ValueError, match="h_max"):
        edge_nodes(1.0, 0.5, 0.5, 0.25)


def _solve(comm, Wa, A, full):
    he = 1.0 / 8
    xs = wall_nodes(he, 0.25, 0.25)
    ys, zs = edge_nodes(0.5 * Wa, he, 0.5, 1.0), edge_nodes(0.5 * A, he, 0.5, 1.0)
    if full:
        ys = np.concatenate([ys, (Wa - ys[::-1])[1:]])
        zs = np.concatenate([zs, (A - zs[::-1])[1:]])
        msh, ft = tensor_box(comm, xs, ys, zs)
        sb = StaticBox(msh, ft, A, Wa, nu=NU, contact="unilateral")
    else:
        msh, ft = tensor_box(comm, xs, ys, zs)
        sb = StaticBox(msh, quarter_tags(msh, ft), 0.5 * A, 0.5 * Wa, nu=NU,
                       sides="constrained", ends="constrained", contact="unilateral")  # fmt: skip
    w = sb.solve(_theta)
    sb.destroy()
    r = w.wall < 0
    s = KAPPA * w.theta_bar
    return w.y[r], w.z[r], w.P[r] / s, w.gap[r], w.pbar / s


@pytest.mark.mpi
def test_graded_quarter_is_the_whole_box_when_w_differs_from_h(comm):
    """W/L = 3, H/L = 1, unilateral, every face free, θ = θ(x): the quarter y < 1.5, z < 0.5
    with rollers on the symmetry planes has the whole box's p̄, contact set and wall
    pressures (observed serially: p̄ to 6e-15, P to 1.2e-13 of max P; a third of the wall
    nodes open); lift-off happens (p̄ > κθ̄)."""
    yq, zq, Pq, gq, pq = _solve(comm, 3.0, 1.0, full=False)
    yf, zf, Pf, gf, pf = _solve(comm, 3.0, 1.0, full=True)
    assert pq == pytest.approx(pf, rel=1e-13)
    assert pq > 1.01 and np.any(gq > 0.0) and np.any(gq == 0.0)
    for y, z, P, g in zip(yq, zq, Pq, gq, strict=True):
        i = np.argmin((yf - y) ** 2 + (zf - z) ** 2)
        assert abs(yf[i] - y) + abs(zf[i] - z) < 1e-12
        assert P == pytest.approx(Pf[i], abs=1e-12 * np.max(np.abs(Pf)))
        assert (g > 0.0) == (gf[i] > 0.0)  # the same contact set
    # the whole box is symmetric about y = 1.5 and z = 0.5: mirrored nodes agree (2e-13 observed)
    ym, zm = 3.0 - yf, 1.0 - zf
    for y, z, P in zip(ym, zm, Pf, strict=True):
        i = np.argmin((yf - y) ** 2 + (zf - z) ** 2)
        assert P == pytest.approx(Pf[i], abs=2e-12 * np.max(np.abs(Pf)))
