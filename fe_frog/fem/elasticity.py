"""Quasi-static thermo-elasticity, eqs. (2) and (8), and the contact pressure p.

Scaling U by L α1 T0 (1 + ν1)/(1 − ν1) and σ_xx by P*, eqs. (2), (4), (8) read

    s = u_x − θ,   s_x = 0 on (-1, 1),   u(±1) = 0,

with s = σ_xx / P*. The contact pressure is the wall traction, p = −σ_xx(±1)/P*.

The pressure is computed *variationally*, as the reaction at the constrained dofs
(the consistent flux): with the unconstrained residual R(u, θ)_i = ∫ (u_x − θ) φ_i' dx,

    p = R_left = −R_right,

evaluated at the two wall dofs. For Lagrange elements of any degree this equals
½ ∫ θ_h dx, i.e. eq. (9) applied to the discrete temperature, to solver precision on
every mesh; the pointwise stress u_x(±1) − θ(±1) only converges as h → 0
(see ``tests/test_pressure.py``).

Since R is linear, p = a·u − c·θ with a = A_fullᵀ w and c = Cᵀ w, w = ½(e_left − e_right):
two dot products after the elasticity solve. :class:`MeanPressure` takes p from eq. (9)
directly and skips the elasticity solve when only scalar histories are needed.
"""

from __future__ import annotations

import numpy as np

from fe_frog.fem._dolfinx import PETSc, fem, ufl
from fe_frog.fem.linalg import check_solve, lu_solver
from fe_frog.fem.mesh import LEFT, RIGHT

__all__ = ["Elasticity", "MeanPressure"]


class Elasticity:
    """The elasticity solve and the reaction-based contact pressure.

    Args:
        V: the displacement space (the temperature space is the same).
        facet_tags: wall tags :data:`~fe_frog.fem.mesh.LEFT` and :data:`~fe_frog.fem.mesh.RIGHT`.
        prefix: PETSc options prefix of the solver.
    """

    name = "reaction"

    def __init__(self, V: fem.FunctionSpace, facet_tags, *, prefix: str = "fe_frog_elast_"):
        self.V = V
        self.facet_tags = facet_tags
        msh = V.mesh
        fdim = msh.topology.dim - 1
        u, w = ufl.TrialFunction(V), ufl.TestFunction(V)
        dx = ufl.dx(domain=msh)
        a = fem.form(ufl.inner(ufl.grad(u), ufl.grad(w)) * dx)
        c = fem.form(u * w.dx(0) * dx)  # coupling ∫ θ w' dx, θ in the trial slot
        dofs = {}
        for tag in (LEFT, RIGHT):
            dofs[tag] = fem.locate_dofs_topological(V, fdim, facet_tags.find(tag))
        bc_dofs = np.concatenate([dofs[LEFT], dofs[RIGHT]])
        self.bc = fem.dirichletbc(PETSc.ScalarType(0.0), bc_dofs, V)
        petsc = fem.petsc
        self.A = petsc.assemble_matrix(a, bcs=[self.bc])
        self.A.assemble()
        A_full = petsc.assemble_matrix(a)
        A_full.assemble()
        self.C = petsc.assemble_matrix(c)
        self.C.assemble()
        n_owned = V.dofmap.index_map.size_local
        self._bc_owned = bc_dofs[bc_dofs < n_owned].astype(np.int32)
        # indicator vectors of the wall dofs, and the reaction functionals
        self._e = {}
        for tag in (LEFT, RIGHT):
            e = self.A.createVecRight()
            e.set(0.0)
            own = dofs[tag][dofs[tag] < n_owned]
            e.array[own] = 1.0
            self._e[tag] = e
        self._react = {}
        for tag in (LEFT, RIGHT):
            av, cv = self.A.createVecRight(), self.A.createVecRight()
            A_full.multTranspose(self._e[tag], av)
            self.C.multTranspose(self._e[tag], cv)
            self._react[tag] = (av, cv)
        A_full.destroy()
        self.ksp = lu_solver(self.A, prefix)
        self._rhs = self.A.createVecLeft()
        self.u = fem.Function(V, name="u")
        self.solves = 0

    def solve(self, theta: PETSc.Vec, u: PETSc.Vec | None = None) -> PETSc.Vec:
        """Solve for the displacement driven by θ; returns u (into ``u`` if given)."""
        u = self.u.x.petsc_vec if u is None else u
        self.C.mult(theta, self._rhs)
        self._rhs.array[self._bc_owned] = 0.0
        self.ksp.solve(self._rhs, u)
        self.solves += 1
        check_solve(self.ksp, "elasticity")
        return u

    def reactions(self, u: PETSc.Vec, theta: PETSc.Vec) -> tuple[float, float]:
        """Wall reactions (R_left, R_right) of the unconstrained residual (collective)."""
        out = []
        for tag in (LEFT, RIGHT):
            av, cv = self._react[tag]
            out.append(av.dot(u) - cv.dot(theta))
        return out[0], out[1]

    def __call__(self, theta: PETSc.Vec) -> float:
        """Contact pressure p(θ): elasticity solve, then the mean of the two wall reactions."""
        u = self.solve(theta)
        r_left, r_right = self.reactions(u, theta)
        return 0.5 * (r_left - r_right)

    def pointwise_wall_stress(self, u: fem.Function, theta: fem.Function) -> tuple[float, float]:
        """σ_xx/P* = u_x − θ evaluated pointwise at x = -1 and x = +1 (for comparison only).

        A vertex "integral" over ds(tag) is the trace of the adjacent cell's field there.
        """
        ds = ufl.Measure("ds", domain=self.V.mesh, subdomain_data=self.facet_tags)
        comm = self.V.mesh.comm
        vals = []
        for tag in (LEFT, RIGHT):
            form = fem.form((u.dx(0) - theta) * ds(tag))
            vals.append(comm.allreduce(fem.assemble_scalar(form)))
        return vals[0], vals[1]

    def destroy(self) -> None:
        """Free the PETSc objects."""
        self.ksp.destroy()
        for obj in (self.A, self.C, self._rhs, *self._e.values()):
            obj.destroy()
        for av, cv in self._react.values():
            av.destroy()
            cv.destroy()


class MeanPressure:
    """p = ½ ∫ θ dx, eq. (9)/(17): no elasticity solve (model only what is needed)."""

    name = "eq9"

    def __init__(self, mvec: PETSc.Vec) -> None:
        self.mvec = mvec

    def __call__(self, theta: PETSc.Vec) -> float:
        """Contact pressure from eq. (9) (collective)."""
        return 0.5 * self.mvec.dot(theta)
