"""2-D heat conduction on the plate cross-section, with the local frictional wall flux.

The weak form is that of :mod:`fe_frog.fem.heat` with the Robin term on the contact faces
only (the ends z = 0, A are insulated):

    ∫ θ_τ v + ∫ ∇θ·∇v + Bi ∫_walls θ v ds = ∫_walls (Bi h_T + γ F(ż) ż P(z)) v ds,

so a stage is (M + c Kt) Θ = M r + c Bi h_T b + c κ f_P with κ = γ F(ż) ż and f_P the
load vector of the wall pressure density. With the flux *shape* s = P/p̄ frozen over a
stage, f_P = p̄ b_s, b_s = ∫ s v ds, and the stage is affine in the scalar g = κ p̄, as in
1-D: Θ = Θ_hom + g Θ_unit(s), (M + c Kt) Θ_unit = c b_s (see :mod:`fe_frog.models.plate2d.model`).
The load b_s is lumped, b_s,i = s_i ∫ v_i ds, the discrete form that matches the reaction
densities (nodal reaction / ∫ v_i ds) of :mod:`fe_frog.models.plate2d.elasticity2d`.
"""

from __future__ import annotations

import time

from fe_frog.fem._dolfinx import PETSc, fem, ufl
from fe_frog.fem.heat import Heat, _Op
from fe_frog.fem.linalg import check_solve
from fe_frog.models.plate2d.solvers import ITERATIVE, make_solver

__all__ = ["Heat2D"]


class Heat2D(Heat):
    """The discrete 2-D heat problem: constant matrices, one solver per c.

    Args:
        V: scalar P1 space on the plate mesh.
        ds_walls: the measure of the contact faces (both walls).
        Bi: Biot number.
        solver: ``"mumps"``, ``"cg-gamg"`` or ``"cg-jacobi"``.
        rtol: relative tolerance of the iterative solvers.
        prefix: PETSc options prefix.
    """

    def __init__(
        self, V: fem.FunctionSpace, ds_walls: ufl.Measure, Bi: float, *, solver: str = "mumps",
        rtol: float = 1e-10, prefix: str = "fe_frog_heat2d_",
    ) -> None:  # fmt: skip
        self.solver_kind = solver
        self.rtol = rtol
        super().__init__(V, ds_walls, Bi, mass="lumped", prefix=prefix)
        self.iterations = 0
        self.solve_time = 0.0  #: seconds in KSPSolve (benchmarks)

    def _build(self, c: float) -> _Op:
        A = self.Kt.copy()
        A.scale(c)
        A.setDiagonal(self.mvec, addv=PETSc.InsertMode.ADD_VALUES)
        ksp = make_solver(A, self.prefix, self.solver_kind, rtol=self.rtol)
        if self.solver_kind in ITERATIVE:
            ksp.setInitialGuessNonzero(True)  # the stage buffers hold a nearby state
        return _Op(A, ksp, None)

    @staticmethod
    def _destroy(op: _Op) -> None:
        op.ksp.destroy()
        op.A.destroy()

    def unit(self, c: float, *, keep: bool = True) -> PETSc.Vec:  # noqa: D102
        raise NotImplementedError("Heat2D: use response() with the flux shape")

    def response(self, c: float, load: PETSc.Vec, out: PETSc.Vec, *, keep: bool = True) -> None:
        """Solve (M + c Kt) out = c load (the stage response to a wall load)."""
        op = self._ops(c, keep=keep)
        self._rhs.set(0.0)
        self._rhs.axpy(c, load)
        out.set(0.0)
        t0 = time.perf_counter()
        op.ksp.solve(self._rhs, out)
        self.solve_time += time.perf_counter() - t0
        self.solves += 1
        self.iterations += op.ksp.getIterationNumber()
        check_solve(op.ksp, "heat (unit flux response)")

    def solve_stage(self, c, r, q, out, *, keep=True) -> None:  # noqa: D102
        t0 = time.perf_counter()
        super().solve_stage(c, r, q, out, keep=keep)
        self.solve_time += time.perf_counter() - t0
        self.iterations += self._ops(c, keep=keep).ksp.getIterationNumber()
