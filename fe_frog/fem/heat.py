"""Heat conduction, eq. (13), with the Robin frictional flux of eqs. (15) and (17).

Weak form on x ∈ (-1, 1), for every test function v:

    ∫ θ_τ v dx + ∫ θ_x v_x dx + Bi Σ_walls θ v = Σ_walls q(τ) v,
    q(τ) = Bi h_T(τ) + g(τ),   g = γ F(ż) ż p                      (15), (17)

so the semi-discrete system is M θ' = -Kt θ + q(τ) b with Kt = K + Bi B and b the
wall vector (1 at the two wall dofs). Every implicit stage of the time schemes has
the form (M + c Kt) Θ = M r + c q b, with c = (stage coefficient)·dt. Since that is
affine in the unknown frictional flux g, a stage is split into

    Θ = Θ_hom + g Θ_unit,   (M + c Kt) Θ_hom = M r + c Bi h_T b,   (M + c Kt) Θ_unit = c b,

and Θ_unit is cached per c together with the factorization. The coupler can then
iterate on g without further heat solves.
"""

from __future__ import annotations

from fe_frog.fem._dolfinx import PETSc, fem, ufl
from fe_frog.fem.linalg import OperatorCache, check_solve, lu_solver

__all__ = ["Heat"]


class _Op:
    __slots__ = ("A", "ksp", "unit", "unit_right")

    def __init__(self, A, ksp, unit):
        self.A, self.ksp, self.unit = A, ksp, unit
        self.unit_right = None  # the response to a unit flux at x = +1 alone (on demand)


class Heat:
    """The discrete heat problem: constant matrices assembled once, solvers per c.

    Args:
        V: the temperature space (Lagrange, degree 1 or 2).
        ds: boundary measure on the walls.
        Bi: Biot number.
        mass: ``"lumped"`` (row-sum, keeps the discrete maximum principle on the Robin
            jump) or ``"consistent"``.
        prefix: PETSc options prefix of the solvers.
    """

    def __init__(
        self, V: fem.FunctionSpace, ds: ufl.Measure, Bi: float, *, mass: str = "lumped",
        prefix: str = "fe_frog_heat_",
    ) -> None:
        self.V = V
        self.ds = ds
        self.comm = V.mesh.comm
        self.Bi = float(Bi)
        self.mass = mass
        self.prefix = prefix
        u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
        dx = ufl.dx(domain=V.mesh)
        petsc = fem.petsc
        M = petsc.assemble_matrix(fem.form(u * v * dx))
        M.assemble()
        K = petsc.assemble_matrix(fem.form(ufl.inner(ufl.grad(u), ufl.grad(v)) * dx))
        K.assemble()
        B = petsc.assemble_matrix(fem.form(u * v * ds))
        B.assemble()
        K.axpy(self.Bi, B, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
        self.Kt = K
        B.destroy()
        # ∫ φ_i dx: the exact integral of a FE function is mvec·θ (eq. 9 / eq. 17)
        self.mvec = M.getRowSum()
        if mass == "lumped":
            M.destroy()
            self.M = None
        else:
            self.M = M
        self.b = petsc.assemble_vector(fem.form(v * ds))
        self.b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        self._rhs = self.Kt.createVecLeft()
        self._b_right: PETSc.Vec | None = None  # the wall vector of x = +1 (on demand)
        self._ops = OperatorCache(self._build, self._destroy)
        self.solves = 0

    # ---------------------------------------------------------------- operators
    def _build(self, c: float) -> _Op:
        A = self.Kt.copy()
        A.scale(c)
        if self.M is None:
            A.setDiagonal(self.mvec, addv=PETSc.InsertMode.ADD_VALUES)
        else:
            A.axpy(1.0, self.M, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        ksp = lu_solver(A, self.prefix)
        unit = A.createVecRight()
        self._rhs.set(0.0)
        self._rhs.axpy(c, self.b)
        ksp.solve(self._rhs, unit)
        check_solve(ksp, "heat (unit flux response)")
        return _Op(A, ksp, unit)

    @staticmethod
    def _destroy(op: _Op) -> None:
        op.ksp.destroy()
        op.A.destroy()
        op.unit.destroy()
        if op.unit_right is not None:
            op.unit_right.destroy()

    @property
    def operators_built(self) -> int:
        """How many (M + c Kt) factorizations were made so far."""
        return self._ops.builds

    def unit(self, c: float, *, keep: bool = True) -> PETSc.Vec:
        """Θ_unit(c): the stage response to a unit wall flux."""
        return self._ops(c, keep=keep).unit

    def b_right(self) -> PETSc.Vec:
        """The wall vector of the face x = +1 alone (b = b_left + b_right; collective)."""
        if self._b_right is None:
            from fe_frog.fem.mesh import RIGHT

            v = ufl.TestFunction(self.V)
            self._b_right = fem.petsc.assemble_vector(fem.form(v * self.ds(RIGHT)))
            self._b_right.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        return self._b_right

    def unit_right(self, c: float, *, keep: bool = True) -> PETSc.Vec:
        """The stage response to a unit flux at x = +1 alone, (M + c Kt) Θ = c b_right.

        Cached with the factorization (one extra solve per c, on first use); the left
        face's response is Θ_unit − this (b = b_left + b_right).
        """
        op = self._ops(c, keep=keep)
        if op.unit_right is None:
            br = self.b_right()
            op.unit_right = op.A.createVecRight()
            self._rhs.set(0.0)
            self._rhs.axpy(c, br)
            op.ksp.solve(self._rhs, op.unit_right)
            check_solve(op.ksp, "heat (unit flux response of the right face)")
        return op.unit_right

    def mass_action(self, r: PETSc.Vec, out: PETSc.Vec) -> None:
        """Out = M r."""
        if self.M is None:
            out.pointwiseMult(self.mvec, r)
        else:
            self.M.mult(r, out)

    def solve_stage(
        self, c: float, r: PETSc.Vec, q: float, out: PETSc.Vec, *, keep: bool = True
    ) -> None:
        """Solve (M + c Kt) out = M r + c q b (q: the known part of the wall flux)."""
        op = self._ops(c, keep=keep)
        self.mass_action(r, self._rhs)
        if q != 0.0:
            self._rhs.axpy(c * q, self.b)
        op.ksp.solve(self._rhs, out)
        self.solves += 1
        check_solve(op.ksp, "heat")

    def solve_mass_filtered(
        self, c: float, e: PETSc.Vec, out: PETSc.Vec, *, keep: bool = True
    ) -> None:
        """Out = (M + c Kt)⁻¹ M e: the stiff filter of an error estimate (Shampine)."""
        op = self._ops(c, keep=keep)
        self.mass_action(e, self._rhs)
        op.ksp.solve(self._rhs, out)
        self.solves += 1
        check_solve(op.ksp, "heat (error filter)")

    # ---------------------------------------------------------------- functionals
    def integral(self, theta: PETSc.Vec) -> float:
        """∫ θ dx (collective)."""
        return self.mvec.dot(theta)

    def wall_sum(self, theta: PETSc.Vec) -> float:
        """θ(-1) + θ(1) (collective)."""
        return self.b.dot(theta)

    def destroy(self) -> None:
        """Free the PETSc objects."""
        self._ops.clear()
        for obj in (self.Kt, self.M, self.mvec, self.b, self._rhs, self._b_right):
            if obj is not None:
                obj.destroy()
