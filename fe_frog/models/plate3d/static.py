"""Static thermo-elastic contact of the 3-D plate for a given temperature field.

For the verification tests and studies: the wall pressure map P(y, z) on both walls, the
mean pressure p̄ and the mean temperature θ̄ for θ(x, y, z), bilateral or unilateral,
free or constrained sides and ends.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fe_frog.fem._dolfinx import fem, ufl
from fe_frog.models.plate2d.heat2d import Heat2D
from fe_frog.models.plate3d.elasticity3d import PlateElasticity3D
from fe_frog.models.plate3d.mesh import LEFT, RIGHT

__all__ = ["StaticBox", "WallMap"]


@dataclass
class WallMap:
    """Both walls' nodes (gathered on every rank, sorted by wall, y, z) and the means."""

    wall: np.ndarray  #: +1 left (x = -1), -1 right
    y: np.ndarray
    z: np.ndarray
    P: np.ndarray
    gap: np.ndarray
    pbar: float
    theta_bar: float


class StaticBox:
    """Elasticity and contact of a box mesh for prescribed temperatures.

    Args:
        msh, facet_tags: the mesh of :mod:`fe_frog.models.plate3d.mesh`.
        aspect: A = H/L.
        width: Wa = W/L.
        nu: Poisson's ratio.
        ends, sides: ``"free"`` or ``"constrained"``.
        contact: ``"bilateral"`` or ``"unilateral"``.
        solver: elasticity solver kind.
        rtol: iterative tolerance.
    """

    def __init__(
        self, msh, facet_tags, aspect: float, width: float, *, nu: float = 0.3,
        ends: str = "free", sides: str = "free", contact: str = "bilateral",
        solver: str = "mumps", rtol: float = 1e-12,
    ) -> None:  # fmt: skip
        self.comm = msh.comm
        self.area = aspect * width
        self.W = fem.functionspace(msh, ("Lagrange", 1, (3,)))
        self.V, v_to_w = self.W.sub(0).collapse()
        ds = ufl.Measure("ds", domain=msh, subdomain_data=facet_tags)
        self.heat = Heat2D(self.V, ds((LEFT, RIGHT)), 0.0, prefix="fe_frog_heat3d_")
        self.el = PlateElasticity3D(
            self.W, self.V, np.asarray(v_to_w), facet_tags, self.heat.b, aspect=aspect,
            width=width, nu=nu, ends=ends, sides=sides, contact=contact, solver=solver, rtol=rtol,
        )  # fmt: skip
        self.theta = fem.Function(self.V, name="theta")

    def solve(self, theta: Callable[[np.ndarray], np.ndarray]) -> WallMap:
        """The contact solution for θ given as ``theta(x)`` with x = (x, y, z) rows."""
        self.theta.interpolate(theta)
        vec = self.theta.x.petsc_vec
        self.el.set_all_active()
        st = self.el.solve_contact(vec)
        theta_bar = self.heat.mvec.dot(vec) / (2.0 * self.area)
        el = self.el
        rows = np.column_stack([el.sgn, el.y, el.z, st.P, np.maximum(-st.pen, 0.0)])
        rows = np.concatenate(self.comm.allgather(rows))
        rows = rows[np.lexsort((np.round(rows[:, 2], 9), np.round(rows[:, 1], 9), -rows[:, 0]))]
        return WallMap(rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4], st.pbar,
                       theta_bar)  # fmt: skip

    def destroy(self) -> None:
        """Free the PETSc objects."""
        self.el.destroy()
        self.heat.destroy()
