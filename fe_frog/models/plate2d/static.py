"""Static thermo-elastic contact of the plate for a given temperature field (no time loop).

Used by the verification tests and the edge-effect demo: the wall pressure profile P(z),
the mean pressure p̄ and the mean temperature θ̄ for θ(x, z) on a plate mesh, with
bilateral or unilateral contact and free or constrained ends.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fe_frog.fem._dolfinx import fem, ufl
from fe_frog.models.plate2d.elasticity2d import PlateElasticity
from fe_frog.models.plate2d.heat2d import Heat2D
from fe_frog.models.plate2d.mesh import LEFT, RIGHT

__all__ = ["StaticPlate", "WallProfile"]


@dataclass
class WallProfile:
    """The right-wall profile (sorted by z, on every rank) and the means."""

    z: np.ndarray
    P: np.ndarray
    gap: np.ndarray
    pbar: float
    theta_bar: float


class StaticPlate:
    """Elasticity and contact of a plate mesh for prescribed temperatures.

    Args:
        msh: the plate mesh, (-1, 1) × (0, aspect).
        facet_tags: its facet tags.
        aspect: A = H/L.
        nu: Poisson's ratio.
        ends: ``"free"`` or ``"constrained"``.
        contact: ``"bilateral"`` or ``"unilateral"``.
        plane: ``"strain"`` or ``"generalized"`` (:mod:`fe_frog.models.plate2d.generalized`).
        solver: elasticity solver kind.
        rtol: iterative tolerance.
    """

    def __init__(
        self, msh, facet_tags, aspect: float, *, nu: float = 0.3, ends: str = "free",
        contact: str = "bilateral", solver: str = "mumps", rtol: float = 1e-12,
        plane: str = "strain",
    ) -> None:  # fmt: skip
        self.comm = msh.comm
        self.aspect = aspect
        self.W = fem.functionspace(msh, ("Lagrange", 1, (2,)))
        self.V, v_to_w = self.W.sub(0).collapse()
        ds = ufl.Measure("ds", domain=msh, subdomain_data=facet_tags)
        self.heat = Heat2D(self.V, ds((LEFT, RIGHT)), 0.0)
        cls = PlateElasticity
        if plane == "generalized":
            from fe_frog.models.plate2d.generalized import GeneralizedPlateElasticity as cls
        self.el = cls(
            self.W, self.V, np.asarray(v_to_w), facet_tags, self.heat.b, aspect=aspect, nu=nu,
            ends=ends, contact=contact, solver=solver, rtol=rtol,
        )  # fmt: skip
        self.theta = fem.Function(self.V, name="theta")

    def solve(self, theta: Callable[[np.ndarray], np.ndarray]) -> WallProfile:
        """The contact solution for θ(x) given as ``theta(x)`` with x = (x, z, 0) rows."""
        self.theta.interpolate(theta)
        vec = self.theta.x.petsc_vec
        self.el.set_all_active()
        st = self.el.solve_contact(vec)
        theta_bar = self.heat.mvec.dot(vec) / (2.0 * self.aspect)
        el = self.el
        right = el.sgn < 0
        rows = np.column_stack([el.z[right], st.P[right], np.maximum(-st.pen[right], 0.0)])
        rows = np.concatenate(self.comm.allgather(rows))
        rows = rows[np.argsort(rows[:, 0], kind="stable")]
        return WallProfile(rows[:, 0], rows[:, 1], rows[:, 2], st.pbar, theta_bar)

    def destroy(self) -> None:
        """Free the PETSc objects."""
        self.el.destroy()
        self.heat.destroy()
