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

**Heat across the open parts of the walls** (``Bi_gap`` ≠ Bi, :meth:`Heat2D.set_open`):
the exchange coefficient is the P1 wall function h = Bi at the wall nodes in contact and
Bi_gap at the open ones, so the Robin term is ∫ h θ v ds = Bi B + (Bi_gap − Bi) B_χ
(χ the P1 indicator of the open nodes) and the wall load is h_T ∫ h v ds. The operator
changes only where the open set changes: it is assembled once per set (B_χ on the wall
facets) and factorized per (set, c); the last :data:`OPEN_SETS` sets are kept. With every
node in contact (χ = 0) the solves are those of the constant operator, bit for bit.
"""

from __future__ import annotations

import time
from collections import OrderedDict

import numpy as np

from fe_frog.core.solver_costs import heat_choice
from fe_frog.fem._dolfinx import PETSc, fem, ufl
from fe_frog.fem.heat import Heat, _Op
from fe_frog.fem.linalg import OperatorCache, check_solve
from fe_frog.models.plate2d.solvers import ITERATIVE, make_solver

__all__ = ["OPEN_SETS", "Heat2D"]

#: Robin operators of distinct open sets kept (each with its factorizations per c).
OPEN_SETS = 4


class _OpenSet:
    """The heat operator of one set of open wall nodes: Kt_χ, its wall load, solvers per c."""

    __slots__ = ("Kt", "b_h", "beta", "d", "ops")

    def __init__(self, Kt, b_h, d, ops, beta=None):
        self.Kt, self.b_h, self.d, self.ops, self.beta = Kt, b_h, d, ops, beta


class _HeatOp(_Op):
    """A stage operator; ``a1`` = A 1 for the iterative kinds (:meth:`Heat2D._conserve`)."""

    __slots__ = ("a1", "a1_sum")

    def __init__(self, A, ksp, unit):
        super().__init__(A, ksp, unit)
        self.a1, self.a1_sum = None, 0.0


class Heat2D(Heat):
    """The discrete 2-D heat problem: constant matrices, one solver per c.

    Args:
        V: scalar P1 space on the plate mesh.
        ds_walls: the measure of the contact faces (both walls).
        Bi: Biot number.
        solver: ``"mumps"``, ``"cg-gamg"``, ``"cg-jacobi"``, or ``"auto"``: per operator,
            :func:`fe_frog.core.solver_costs.heat_choice` of its stiffness number (3-D).
        rtol: relative tolerance of the iterative solvers.
        prefix: PETSc options prefix.
    """

    def __init__(
        self, V: fem.FunctionSpace, ds_walls: ufl.Measure, Bi: float, *, solver: str = "mumps",
        rtol: float = 1e-10, prefix: str = "fe_frog_heat2d_",
    ) -> None:  # fmt: skip
        self.solver_kind = solver  #: "auto": per operator (:meth:`_build`, 3-D only)
        self.kinds: dict[str, int] = {}  #: operators built per solver kind
        self.sigmas: list[float] = []  #: the stiffness numbers of the "auto" operators
        self.rtol = rtol
        super().__init__(V, ds_walls, Bi, mass="lumped", prefix=prefix)
        self.iterations = 0
        self.solve_time = 0.0  #: seconds in KSPSolve (benchmarks)
        self._ds_walls = ds_walls
        self.Bi_gap = self.Bi
        self._sets: OrderedDict = OrderedDict()  # open-set key -> _OpenSet
        self._cur: _OpenSet | None = None  # None: every wall node in contact (Kt itself)
        self.open_key = None  #: the key of the current open set (None: all in contact)
        self.open_builds = 0  #: Robin operators assembled for an open set
        self._evicted_builds = 0
        self._K0: PETSc.Mat | None = None  # the stiffness alone (wall layers: enable_layers)
        #: the stage's whole wall load (wall layers): (M + c Kt_κ) Θ = M r + c wall_load
        self.wall_load: PETSc.Vec | None = None

    # ---------------------------------------------------------------- wall layers
    def enable_layers(self) -> None:
        """A Robin term of its own per wall node (fe_frog.models.plate2d.layers)."""
        u, v = ufl.TrialFunction(self.V), ufl.TestFunction(self.V)
        K0 = fem.petsc.assemble_matrix(fem.form(ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx))
        K0.assemble()
        self._K0 = K0
        self.wall_load = self.b.duplicate()
        self.wall_load.set(0.0)

    def set_layers(self, open_key, key, dofs: np.ndarray, mk: np.ndarray, beta: np.ndarray):
        """Select the operator K + diag(m κ) on the wall ``dofs`` (lumped, node by node).

        ``mk`` = m_i κ_i (m_i = ∫ v_i ds) at the owned wall dofs; ``beta`` scales the
        frictional wall load of :meth:`response` there (the share the plate keeps). ``key``
        (the same on every rank) caches the operator; ``open_key`` is the contact set's.
        The stage load is :attr:`wall_load`, set by the caller.
        """
        self.open_key = open_key

        def assemble() -> _OpenSet:
            Kt = self._K0.copy()
            dv = self.b.duplicate()
            dv.set(0.0)
            dv.array[dofs] = mk
            Kt.setDiagonal(dv, addv=PETSc.InsertMode.ADD_VALUES)
            dv.set(1.0)
            dv.array[dofs] = beta
            self.open_builds += 1
            ops = OperatorCache(lambda c: self._build(c, Kt), self._destroy)
            return _OpenSet(Kt, None, None, ops, beta=dv)

        self._select(key, assemble)

    # ---------------------------------------------------------------- open wall nodes
    def enable_gap(self, Bi_gap: float) -> None:
        """Exchange with ``Bi_gap`` at the open wall nodes (:meth:`set_open`)."""
        self.Bi_gap = float(Bi_gap)
        self._chi = fem.Function(self.V, name="open")
        u, v = ufl.TrialFunction(self.V), ufl.TestFunction(self.V)
        self._a_chi = fem.form(self._chi * u * v * self._ds_walls)
        self._L_chi = fem.form(self._chi * v * self._ds_walls)

    def set_open(self, key, dofs: np.ndarray | None) -> None:
        """Select the Robin operator of the open wall nodes ``dofs`` (owned V dofs).

        ``key`` identifies the set on every rank (collective decisions only); ``None``
        means every node in contact: the constant operator. A new set is assembled (B_χ
        on the wall facets) and its factorizations are built per c on first use.
        """
        self.open_key = key
        if key is None:
            self._cur = None
            return
        self._select(key, lambda: self._assemble_open(dofs))

    def set_exchange(self, key, dofs: np.ndarray, dh: np.ndarray) -> None:
        """Select the Robin operator of the wall function h = Bi + dh (owned wall ``dofs``).

        The per-node exchange of :mod:`fe_frog.models.plate2d.exchange` (h(P), h(gap)): the
        operator Kt + B_dh, B_dh = ∫ dh θ v ds with dh the P1 wall function of the nodal
        values, and the wall load h_T ∫ (Bi + dh) v ds. ``key``: the same on every rank.
        """
        self.open_key = key
        self._select(key, lambda: self._assemble_open(dofs, dh))

    def _select(self, key, assemble) -> None:
        """Make the operator set ``key`` current: kept, or ``assemble()``d (LRU of OPEN_SETS)."""
        cur = self._sets.get(key)
        if cur is None:
            cur = self._sets[key] = assemble()
            if len(self._sets) > OPEN_SETS:
                _, old = self._sets.popitem(last=False)
                self._evicted_builds += old.ops.builds
                self._destroy_set(old)
        else:
            self._sets.move_to_end(key)
        self._cur = cur

    def _assemble_open(self, dofs: np.ndarray, dh: np.ndarray | None = None) -> _OpenSet:
        """Kt + (Bi_gap − Bi) B_χ (χ the open nodes), or Kt + B_dh (``dh`` per node)."""
        chi = self._chi
        chi.x.array[:] = 0.0
        chi.x.array[dofs] = 1.0 if dh is None else dh
        chi.x.scatter_forward()
        scale = self.Bi_gap - self.Bi if dh is None else 1.0
        B = fem.petsc.assemble_matrix(self._a_chi)
        B.assemble()
        Kt = self.Kt.copy()
        Kt.axpy(scale, B, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
        B.destroy()
        b_chi = fem.petsc.assemble_vector(self._L_chi)
        b_chi.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        b_chi.scale(scale)  # d = (Bi_gap − Bi) ∫ χ v ds, or ∫ dh v ds
        b_h = self.b.copy()
        b_h.scale(self.Bi)
        b_h.axpy(1.0, b_chi)
        self.open_builds += 1
        ops = OperatorCache(lambda c: self._build(c, Kt), self._destroy)
        return _OpenSet(Kt, b_h, b_chi, ops)

    @staticmethod
    def _destroy_set(s: _OpenSet) -> None:
        s.ops.clear()
        for obj in (s.Kt, s.b_h, s.d, s.beta):
            if obj is not None:
                obj.destroy()

    def _op(self, c: float, keep: bool) -> _Op:
        """The operator of c for the current open set."""
        return self._ops(c, keep=keep) if self._cur is None else self._cur.ops(c, keep=keep)

    def gap_exchange(self, theta: PETSc.Vec, hT: float) -> float:
        """(Bi_gap − Bi) ∫ χ (h_T − θ) ds: the open nodes' exchange minus Bi's (collective).

        The heat the walls put in is Bi ∫ (h_T − θ) ds plus this (0 with every node in
        contact), exactly as the discrete operator exchanges it (its row sums).
        """
        if self._cur is None or self._cur.d is None:
            return 0.0
        d = self._cur.d
        return hT * d.sum() - d.dot(theta)

    # ---------------------------------------------------------------- operators
    def _build(self, c: float, Kt: PETSc.Mat | None = None) -> _Op:
        A = (self.Kt if Kt is None else Kt).copy()
        A.scale(c)
        kind = self.solver_kind
        if kind == "auto":  # per operator, by its stiffness number (3-D: heat_solver_kind)
            sigma = self.stiffness(A)
            kind = heat_choice(sigma, self.V.dofmap.index_map.size_global).kind
            self.sigmas.append(sigma)
        A.setDiagonal(self.mvec, addv=PETSc.InsertMode.ADD_VALUES)
        ksp = make_solver(A, self.prefix, kind, rtol=self.rtol)
        self.kinds[kind] = self.kinds.get(kind, 0) + 1
        op = _HeatOp(A, ksp, None)
        if kind in ITERATIVE:
            # the stage buffers hold a nearby state; "auto" starts from zero: then a solve
            # depends on its right-hand side alone (restarts continue bit for bit)
            ksp.setInitialGuessNonzero(self.solver_kind != "auto")
            op.a1 = A.createVecLeft()
            ones = A.createVecRight()
            ones.set(1.0)
            A.mult(ones, op.a1)  # A 1 = 1ᵀ A (symmetric): the residual's sum is a dot
            ones.destroy()
            op.a1_sum = op.a1.sum()
        return op

    def _conserve(self, op: _HeatOp, out: PETSc.Vec) -> None:
        """Shift ``out`` by a constant so that the residual of A out = rhs sums to zero.

        The row sums of the stage are the discrete heat balance (1ᵀ M = mvecᵀ, 1ᵀ K = 0):
        an exact solve keeps the energy residual at round-off, CG's leaves 1ᵀ r (about
        rtol). out += α 1 with α = 1ᵀ r / 1ᵀ A 1 removes it; the change is of CG's own size.
        """
        if op.a1 is None:
            return
        alpha = (self._rhs.sum() - op.a1.dot(out)) / op.a1_sum
        out.shift(alpha)

    def stiffness(self, cKt: PETSc.Mat) -> float:
        """σ = max_i (c Kt)_ii / m_i of ``cKt`` (collective): Jacobi-CG's conditioning."""
        d = cKt.getDiagonal()
        d.pointwiseDivide(d, self.mvec)
        sigma = d.max()[1]
        d.destroy()
        return float(sigma)

    @staticmethod
    def _destroy(op: _HeatOp) -> None:
        op.ksp.destroy()
        op.A.destroy()
        if op.a1 is not None:
            op.a1.destroy()

    def unit(self, c: float, *, keep: bool = True) -> PETSc.Vec:  # noqa: D102
        raise NotImplementedError("Heat2D: use response() with the flux shape")

    def response(self, c: float, load: PETSc.Vec, out: PETSc.Vec, *, keep: bool = True) -> None:
        """Solve (M + c Kt) out = c load (the stage response to a wall load)."""
        op = self._op(c, keep)
        self._rhs.set(0.0)
        self._rhs.axpy(c, load)
        if self._cur is not None and self._cur.beta is not None:  # the plate's share (layers)
            self._rhs.pointwiseMult(self._rhs, self._cur.beta)
        out.set(0.0)
        t0 = time.perf_counter()
        op.ksp.solve(self._rhs, out)
        self._conserve(op, out)
        self.solve_time += time.perf_counter() - t0
        self.solves += 1
        self.iterations += op.ksp.getIterationNumber()
        check_solve(op.ksp, "heat (unit flux response)")

    def solve_stage(self, c, r, q, out, *, keep=True, hT: float | None = None) -> None:
        """Solve (M + c Kt) out = M r + c q b; with open wall nodes the load is c h_T b_h.

        ``hT``: the wall temperature of the stage, needed while some nodes are open (the
        load ∫ h h_T v ds then has two coefficients; ``q`` = Bi h_T would lose it at Bi = 0).
        """
        t0 = time.perf_counter()
        if self._cur is None:
            super().solve_stage(c, r, q, out, keep=keep)
            self._conserve(self._op(c, keep), out)  # _rhs holds the stage's right-hand side
        elif self._cur.b_h is None:  # wall layers: the whole wall load is given
            op = self._op(c, keep)
            self.mass_action(r, self._rhs)
            self._rhs.axpy(c, self.wall_load)
            op.ksp.solve(self._rhs, out)
            self._conserve(op, out)
            self.solves += 1
            check_solve(op.ksp, "heat")
        else:
            if hT is None:
                raise ValueError("Heat2D.solve_stage: hT is needed while wall nodes are open")
            op = self._op(c, keep)
            self.mass_action(r, self._rhs)
            if hT != 0.0:
                self._rhs.axpy(c * hT, self._cur.b_h)
            op.ksp.solve(self._rhs, out)
            self._conserve(op, out)
            self.solves += 1
            check_solve(op.ksp, "heat")
        self.solve_time += time.perf_counter() - t0
        self.iterations += self._op(c, keep).ksp.getIterationNumber()

    def solve_mass_filtered(self, c, e, out, *, keep=True) -> None:  # noqa: D102
        # the wall layers' operator (b_h None) is per stage c: the filter takes Bi's, as the
        # 1-D models' filter does with their wall models
        if self._cur is None or self._cur.b_h is None:
            return super().solve_mass_filtered(c, e, out, keep=keep)
        op = self._op(c, keep)
        self.mass_action(e, self._rhs)
        op.ksp.solve(self._rhs, out)
        self.solves += 1
        check_solve(op.ksp, "heat (error filter)")
        return None

    @property
    def operators_built(self) -> int:  # noqa: D102
        live = sum(s.ops.builds for s in self._sets.values())
        return self._ops.builds + self._evicted_builds + live

    def destroy(self) -> None:  # noqa: D102
        for s in self._sets.values():
            self._destroy_set(s)
        self._sets.clear()
        for obj in (self._K0, self.wall_load):
            if obj is not None:
                obj.destroy()
        super().destroy()
