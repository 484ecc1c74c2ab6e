"""Plane-strain thermo-elasticity of the plate and the wall pressure as a reaction density.

Non-dimensional form (lengths by L, θ = T/T0, stresses by P* = T0 E α/(1 − 2ν), u by
U* = L α T0 (1 + ν)/(1 − ν), as in :mod:`fe_frog.fem.elasticity`). Plane strain across the
width (ε_yy = 0) gives, with ν' = ν/(1 − ν),

    s = λ' tr(e) I + 2 μ' e − θ I,   λ' = ν',  2 μ' = 1 − ν' = (1 − 2ν)/(1 − ν),
    s_yy = ν' tr(e) − θ,

so s_xx = e_xx + ν' e_zz − θ: with e_zz = 0 this is the 1-D law (8), s = u_x − θ.
Boundary conditions: u_x = 0 on the walls x = ±1 (frictionless in the elastic problem);
the ends z = 0, A are traction free (``ends = "free"``; the translation in z is then a
zero-energy mode, removed by pinning u_z at the corner (-1, 0) for the direct solver, or
by a null space on the operator for CG) or have u_z = 0 (``ends = "constrained"``).

**Pressure from reactions.** With the unconstrained residual r = A_full u − C θ, the
nodal reaction at a wall dof is r_x,i; the traction density is P_i = ∓ r_x,i / ∫ v_i ds
(right/left wall, compression positive) and the mean pressure

    p̄ = (1/A) ∫_wall P dz = (Σ_left r_x − Σ_right r_x) / (2A),

the average of both walls (equal by equilibrium). Testing the residual with w = (x+1)/2 e_x
gives the discrete identity p̄ = θ̄ − ν' ē_zz, θ̄ = ∫θ dΩ/(2A), ē_zz = ∫(u_z(A) − u_z(0))
dx/(2A): with constrained ends p̄ = θ̄, eq. (9), on every mesh.

**Unilateral contact** (``contact = "unilateral"``): u_x(+1) ≤ 0, u_x(−1) ≥ 0, P ≥ 0 and
P·(gap) = 0 nodally. The wall x-dofs of the *active set* carry u_x = 0; the others are
free (P = 0). The active set is updated by the primal-dual active-set rule (release where
P < 0, activate where the wall is penetrated), see :meth:`PlateElasticity.update_contact`.
For a fixed active set the map θ → (u, P) is linear, which the time loop relies on.

**A plate off both walls** (empty active set: a plate colder than the slot) has no
x-stiffness: its x-translation (and, with free ends, its rotation) costs no energy. It
gets a gauge instead of a singular solve: u_x is pinned at the left wall's lowest (and,
with free ends, highest) node, which removes those modes without any force (the thermal
load is self-equilibrated), and the solution is then centred, ∫ u_x dΩ = 0 and no mean
rotation, so the gaps come out symmetric and a wall node re-enters the active set where
the plate's free expansion reaches it.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass

import numpy as np

from fe_frog.fem._dolfinx import MPI, PETSc, fem, ufl
from fe_frog.fem.linalg import check_solve
from fe_frog.models.plate2d.mesh import BOTTOM, LEFT, RIGHT, TOP
from fe_frog.models.plate2d.solvers import ITERATIVE, make_solver, orthonormal_nullspace

__all__ = ["ROUNDOFF", "PlateElasticity", "WallState", "lame"]

#: Reactions and overlaps below ROUNDOFF · max |θ| are round-off: no active-set decision.
ROUNDOFF = 1e-12


def lame(nu: float) -> tuple[float, float]:
    """Non-dimensional Lamé pair (λ', μ') of the plane-strain law above."""
    nup = nu / (1.0 - nu)
    return nup, 0.5 * (1.0 - nup)


@dataclass
class WallState:
    """Wall quantities of one displacement solve, on the owned wall dofs (heat layout).

    Attributes:
        P: traction density (compression positive); 0 where the wall is inactive.
        pen: penetration u·n_wall (> 0 is inadmissible); 0 where the wall is active.
        pbar: mean pressure (collective value).
        scale: a bound on max |θ| of the solve's temperature (collective): the size of
            the thermal load, below whose round-off a reaction or overlap is no decision.
    """

    P: np.ndarray
    pen: np.ndarray
    pbar: float
    scale: float = 0.0

    def combine(self, g: float, other: WallState) -> WallState:
        """self + g other (P, pen, p̄ are linear in θ for a fixed active set)."""
        return WallState(self.P + g * other.P, self.pen + g * other.pen, self.pbar + g * other.pbar,
                         self.scale + abs(g) * other.scale)  # fmt: skip


class _ElasticOp:
    """One contact set's operator: its matrix, solver (``kind``), null space and uses."""

    __slots__ = ("A", "kind", "ksp", "nullspace", "rows_local", "uses")

    def __init__(self, A, ksp, rows_local, kind, nullspace):
        self.A, self.ksp, self.rows_local = A, ksp, rows_local
        self.kind, self.nullspace, self.uses = kind, nullspace, 0


class PlateElasticity:
    """Plane-strain thermo-elasticity, reactions and (optionally) unilateral contact.

    Args:
        W: vector P1 space (the displacement).
        V: the scalar temperature space, collapsed from ``W.sub(0)``.
        v_to_w: map from V dofs to the x-dofs of W (local, unrolled).
        facet_tags: :data:`~fe_frog.models.plate2d.mesh.LEFT`, ``RIGHT``, ``BOTTOM``, ``TOP``.
        wall_measure: ∫ v_i ds over the walls (a V vector).
        aspect: A = H/L.
        nu: Poisson's ratio.
        ends: ``"free"`` or ``"constrained"``.
        contact: ``"bilateral"`` or ``"unilateral"``.
        solver: ``"mumps"`` or ``"cg-gamg"``.
        rtol: iterative tolerance.
        contact_tol: relative tolerance of the active-set rule.
        prefix: PETSc options prefix.
    """

    def __init__(
        self, W: fem.FunctionSpace, V: fem.FunctionSpace, v_to_w: np.ndarray, facet_tags,
        wall_measure: PETSc.Vec, *, aspect: float, nu: float, ends: str = "free",
        contact: str = "bilateral", solver: str = "mumps", rtol: float = 1e-10,
        contact_tol: float = 1e-9, prefix: str = "fe_frog_elast2d_",
    ) -> None:  # fmt: skip
        self._init_common(W, V, v_to_w, facet_tags, wall_measure, aspect=aspect, nu=nu,
                          ends=ends, contact=contact, solver=solver, rtol=rtol,
                          contact_tol=contact_tol, prefix=prefix)  # fmt: skip
        fdim = W.mesh.topology.dim - 1
        self.z = V.tabulate_dof_coordinates()[self.wall, 1].copy()
        # fixed Dirichlet rows: u_z on the ends (constrained) or a pin (free + direct)
        fixed = []
        if ends == "constrained":
            for tag in (BOTTOM, TOP):
                d = fem.locate_dofs_topological(W.sub(1), fdim, facet_tags.find(tag))
                fixed.append(d[d < self._n_owned])
        elif solver not in ITERATIVE:
            V1, _ = W.sub(1).collapse()
            d = fem.locate_dofs_geometrical(
                (W.sub(1), V1), lambda x: np.isclose(x[0], -1.0) & np.isclose(x[1], 0.0)
            )[0]
            fixed.append(d[d < self._n_owned])
        self._fixed = (
            np.unique(np.concatenate(fixed)).astype(np.int32) if fixed else np.zeros(0, np.int32)
        )
        self._nullspace = None
        self._near = None
        if ends == "free" and solver in ITERATIVE:
            nz = self.A_full.createVecRight()
            nz.set(0.0)
            nz.array[1::2] = 1.0
            self._nullspace = orthonormal_nullspace([nz])
            nz.destroy()
        if solver == "cg-gamg":
            self._near = self._rigid_modes()
        self._init_state()
        # ∫ u_z dΩ / |Ω| as a dot product (the gauge of the translation in z)
        one = ufl.TestFunction(W)
        vz = fem.petsc.assemble_vector(fem.form(one[1] * ufl.dx(domain=W.mesh)))
        vz.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        vz.scale(1.0 / (2.0 * self.aspect))
        self._uz_mean = vz

    # ------------------------------------------------------------------ shared state
    def _init_common(
        self, W: fem.FunctionSpace, V: fem.FunctionSpace, v_to_w: np.ndarray, facet_tags,
        wall_measure: PETSc.Vec, *, aspect: float, nu: float, ends: str, contact: str,
        solver: str, rtol: float, contact_tol: float, prefix: str,
    ) -> None:  # fmt: skip
        """The options, operators and wall dofs of any dimension (2-D and 3-D share it).

        ``aspect``: the wall force is divided by 2·aspect (the wall area Wa·A in 3-D). The
        block size of W (2 or 3) sets the dof layout; the walls are the facets tagged
        LEFT, RIGHT (the same tags in 2-D and 3-D).
        """
        self.W, self.V = W, V
        self.comm = W.mesh.comm
        self.aspect = float(aspect)
        self.nu = float(nu)
        self.ends, self.contact, self.solver_kind = ends, contact, solver
        self.rtol, self.contact_tol, self.prefix = rtol, contact_tol, prefix
        msh = W.mesh
        fdim = msh.topology.dim - 1
        lam, mu = lame(nu)
        self.lam, self.mu = lam, mu
        u, w = ufl.TrialFunction(W), ufl.TestFunction(W)
        th = ufl.TrialFunction(V)
        dx = ufl.dx(domain=msh)

        def eps(v):
            return ufl.sym(ufl.grad(v))

        a = (lam * ufl.tr(eps(u)) * ufl.tr(eps(w)) + 2.0 * mu * ufl.inner(eps(u), eps(w))) * dx
        petsc = fem.petsc
        self.A_full = petsc.assemble_matrix(fem.form(a))
        self.A_full.assemble()
        self.C = petsc.assemble_matrix(fem.form(th * ufl.div(w) * dx))
        self.C.assemble()
        imap = W.dofmap.index_map
        bs = W.dofmap.index_map_bs
        self._n_owned = imap.size_local * bs
        self._row0 = imap.local_range[0] * bs
        nv_owned = V.dofmap.index_map.size_local
        # wall dofs (owned, heat layout) and their x-dofs in W
        walls, sgn = [], []
        for tag, s in ((LEFT, 1.0), (RIGHT, -1.0)):
            d = fem.locate_dofs_topological(V, fdim, facet_tags.find(tag))
            d = d[d < nv_owned]
            walls.append(d)
            sgn.append(np.full(d.size, s))
        self.wall = np.concatenate(walls).astype(np.int32)
        self.sgn = np.concatenate(sgn)
        self.wall_x = np.asarray(v_to_w, dtype=np.int32).reshape(-1)[self.wall]
        self.m = wall_measure.array_r[self.wall].copy()

    def _init_state(self) -> None:
        """The solver state every method reads (after ``_fixed``, ``_nullspace``, ``_near``)."""
        self.active = np.ones(self.wall.size, dtype=bool)
        self._ops: dict = {}
        self._op_order: list = []
        self.builds = 0
        #: the ``auto`` rule's switch (fe_frog.core.solver_costs): after this many solves
        #: on one operator it is factorized with MUMPS (None: the kind stays)
        self.switch_after = getattr(self, "switch_after", None)
        self.switched = 0  #: operators factorized by that switch
        self.solves = 0
        self.iterations = 0
        self.solve_time = 0.0  #: seconds in KSPSolve (benchmarks)
        self._f = self.A_full.createVecLeft()
        self._r = self.A_full.createVecLeft()
        self.u_vec = self.A_full.createVecRight()
        self.u = fem.Function(self.W, name="u")
        self._uz_mean = None  # the 2-D gauge of the translation in z (set by __init__)
        self._rigid = None  # the rigid modes of a plate off both walls, built when needed
        self._recent: list = []  # the last active sets of an unsettled active-set iteration
        self.held = False  #: the last update_contact(hold=True) held a set it would empty
        #: friction shear on the walls (``friction_shear``, :meth:`enable_shear`): off
        self.shear_point: str | None = None
        self.shear_F = 0.0  #: the frozen friction coefficient of the wall shear −F P(z)
        self.shear_drive = 0.0  #: m0 h_F of the stage (the drive, per unit wall area)
        self.shear_iterations = 0

    # ------------------------------------------------------------------ operators
    def _rigid_modes(self) -> PETSc.NullSpace:
        x = self.W.tabulate_dof_coordinates()[: self._n_owned // 2]
        vecs = [self.A_full.createVecRight() for _ in range(3)]
        for v in vecs:
            v.set(0.0)
        vecs[0].array[0::2] = 1.0
        vecs[1].array[1::2] = 1.0
        vecs[2].array[0::2] = -x[:, 1]
        vecs[2].array[1::2] = x[:, 0]
        ns = orthonormal_nullspace(vecs)
        for v in vecs:
            v.destroy()
        return ns

    def _key(self) -> tuple:
        h = hashlib.sha1(np.packbits(self.active).tobytes()).hexdigest()
        return tuple(self.comm.allgather(h))

    def _structure(self, kind: str) -> tuple[np.ndarray, PETSc.NullSpace | None]:
        """The fixed rows and the exact null space of an operator solved by ``kind``."""
        return self._fixed, self._nullspace

    def _op(self) -> _ElasticOp:
        key = self._key()
        op = self._ops.get(key)
        if op is None:
            op = self._build_op(self.solver_kind)
            self._ops[key] = op
            self._op_order.append(key)
            if len(self._op_order) > 4:  # contact sets seen recently (flip-backs hit)
                old = self._ops.pop(self._op_order.pop(0))
                old.ksp.destroy()
                old.A.destroy()
        elif (self.switch_after is not None and op.kind != "mumps"
              and op.uses >= self.switch_after):  # fmt: skip
            # the ski-rental switch: this set's GAMG solves have cost a factorization
            new = self._build_op("mumps")
            op.ksp.destroy()
            op.A.destroy()
            self._ops[key] = op = new
            self.switched += 1
        return op

    def _build_op(self, kind: str) -> _ElasticOp:
        fixed, nullspace = self._structure(kind)
        rows = np.concatenate([fixed, self.wall_x[self.active]]).astype(np.int32)
        if not self.comm.allreduce(bool(self.active.any()), op=MPI.LOR):
            rows = np.concatenate([rows, self._gauge_rows()]).astype(np.int32)
        A = self.A_full.copy()
        A.zeroRowsColumns((rows + self._row0).astype(PETSc.IntType), 1.0)
        if nullspace is not None:
            A.setNullSpace(nullspace)
        ksp = make_solver(A, self.prefix, kind, rtol=self.rtol,
                          near_nullspace=self._near if kind == "cg-gamg" else None)  # fmt: skip
        if kind in ITERATIVE:
            ksp.setInitialGuessNonzero(True)  # callers pass u holding a nearby solution
        self.builds += 1
        return _ElasticOp(A, ksp, rows, kind, nullspace)

    def _gauge_rows(self) -> np.ndarray:
        """u_x pins of a plate off both walls: the left wall's lowest (and highest) node."""
        left = self.sgn > 0.0
        z = self.z[left]
        zmin = self.comm.allreduce(float(z.min(initial=np.inf)), op=MPI.MIN)
        zmax = self.comm.allreduce(float(z.max(initial=-np.inf)), op=MPI.MAX)
        pick = z == zmin
        if self.ends == "free":  # the rotation is free too
            pick |= z == zmax
        return self.wall_x[left][pick]

    def _centre(self, u: PETSc.Vec) -> None:
        """Remove the x-translation (and, free ends, the rotation) of a plate off the walls."""
        if self._rigid is None:
            one = ufl.TestFunction(self.W)
            x = ufl.SpatialCoordinate(self.W.mesh)
            rot = ufl.as_vector((-(x[1] - 0.5 * self.aspect), x[0]))
            dx = ufl.dx(domain=self.W.mesh)
            vecs = []
            for form, norm in ((one[0] * dx, 1.0 * dx), (ufl.inner(rot, one) * dx,
                                                         ufl.inner(rot, rot) * dx)):  # fmt: skip
                vec = fem.petsc.assemble_vector(fem.form(form))
                vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
                vec.scale(1.0 / self.comm.allreduce(fem.assemble_scalar(fem.form(norm))))
                vecs.append(vec)
            xy = self.W.tabulate_dof_coordinates()[: self._n_owned // 2]
            self._rigid = (vecs, xy)
        (vx, vr), xy = self._rigid
        u.array[0::2] -= vx.dot(u)
        if self.ends == "free":
            w = vr.dot(u)
            u.array[0::2] += w * (xy[:, 1] - 0.5 * self.aspect)
            u.array[1::2] -= w * xy[:, 0]

    # ------------------------------------------------------------------ friction shear
    def enable_shear(self, point: str, facet_tags) -> None:
        """Friction shear on the walls in slip: the tangential traction −F P(z) (both walls).

        In the body frame the plate carries the drive (total 2 A m0 h_F per unit width,
        applied at ``point``: a uniform traction on the ``bottom`` end pushing, on the
        ``top`` end pulling, or ``distributed`` as a uniform body force), the wall shear
        −F P(z) and the d'Alembert force of the body's acceleration, the uniform body force
        −(m0 h_F − F p̄) per unit area; together they are in equilibrium. F and m0 h_F are
        set per stage (:attr:`shear_F`, :attr:`shear_drive`); the shear, which depends on
        the reaction it changes, is iterated to 1e-13 of max |P| (each iteration one
        solve with the cached factorization; the contraction factor is about ν' F).
        """
        if point not in ("bottom", "top", "distributed"):
            raise ValueError(f"drive point {point!r}")
        self.shear_point = point
        w = ufl.TestFunction(self.W)
        msh = self.W.mesh
        zc = msh.topology.dim - 1  # the sliding direction: z, the last component (2-D, 3-D)
        bottom, top = self._end_tags
        vecs = {"body": fem.form(w[zc] * ufl.dx(domain=msh))}
        ds = ufl.Measure("ds", domain=msh, subdomain_data=facet_tags)
        if point != "distributed":
            vecs["end"] = fem.form(w[zc] * ds(bottom if point == "bottom" else top))
        self._shear_vecs = {}
        for k, form in vecs.items():
            vec = fem.petsc.assemble_vector(form)
            vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
            self._shear_vecs[k] = vec
        self._shear_load = self.A_full.createVecLeft()
        self.wall_z = self.wall_x + zc  # the z-dof of each wall node (blocked, bs = dim)
        self._shear_start: dict = {}

    #: the facet tags of the ends z = 0, A (the 3-D model has its own)
    _end_tags = (BOTTOM, TOP)

    @property
    def _height(self) -> float:
        """A = H/L (2-D: ``aspect``; the 3-D model's ``aspect`` is the wall area Wa A)."""
        return self.aspect

    def _balance_shear(self, load: PETSc.Vec) -> None:
        """Balance the tangential load against the free rigid modes (2-D: nothing to do).

        The drive, the d'Alembert force and the wall shear have zero resultant along z by
        construction; no other rigid mode of the 2-D plate is free (the walls hold u_x).
        """

    def solve(self, theta: PETSc.Vec, u: PETSc.Vec | None = None, *,
              drive: bool = True) -> tuple[PETSc.Vec, WallState]:  # fmt: skip
        """Displacement driven by θ for the current active set, and its wall state.

        Iterative solvers start from the content of ``u`` (a nearby solution, or zero).
        With the friction shear on (:meth:`enable_shear`) and F or the drive non-zero, the
        wall shear is iterated; ``drive = False`` leaves out the drive's load (the part of
        the map θ ↦ P that is not linear: for the unit responses of the affine split).
        """
        if self.shear_point is None or (self.shear_F == 0.0 and self.shear_drive == 0.0):
            return self._solve(theta, u)
        F, D = self.shear_F, (self.shear_drive if drive else 0.0)
        load = self._shear_load
        # the lagged reaction magnitudes P_i ∫ v_i ds, started from the last solve of the
        # same kind (the fixed point does not depend on the start, only its cost does)
        R, pbar = self._shear_start.get(drive, (np.zeros(self.wall.size), 0.0))
        if R.size != self.wall.size:
            R, pbar = np.zeros(self.wall.size), 0.0
        for _ in range(200):
            load.set(0.0)
            body = -(D - F * pbar) + (D if self.shear_point == "distributed" else 0.0)
            load.axpy(body, self._shear_vecs["body"])
            if self.shear_point != "distributed":  # the end traction: total 2 (Wa) A D
                load.axpy(D * self._height, self._shear_vecs["end"])
            load.array[self.wall_z] -= F * R
            self._balance_shear(load)
            u, st = self._solve(theta, u, load)
            self.shear_iterations += 1
            R_new = st.P * self.m
            change = self.comm.allreduce(float(np.max(np.abs(R_new - R), initial=0.0)), op=MPI.MAX)
            scale = self.comm.allreduce(float(np.max(np.abs(R_new), initial=0.0)), op=MPI.MAX)
            R, pbar = R_new, st.pbar
            # relative to the reactions, or to the largest nodal load (thermal and
            # tangential) when the reactions are small: the solve's round-off floor
            f_max = float(np.max(np.abs(self._f.array_r), initial=0.0))
            scale = max(scale, self.comm.allreduce(f_max, op=MPI.MAX))
            if change <= 1e-13 * max(scale, 1e-300):
                self._shear_start[drive] = (R, pbar)
                return u, st
        raise RuntimeError("plate: the friction shear iteration did not converge in 200 solves")

    def _solve(self, theta: PETSc.Vec, u: PETSc.Vec | None = None,
               load: PETSc.Vec | None = None) -> tuple[PETSc.Vec, WallState]:  # fmt: skip
        u = self.u_vec if u is None else u
        op = self._op()
        f, r = self._f, self._r
        self.C.mult(theta, f)
        if load is not None:  # tangential loads only (z rows): the x reactions keep their form
            f.axpy(1.0, load)
        f.copy(r)
        r.array[op.rows_local] = 0.0
        if op.nullspace is not None:
            op.nullspace.remove(r)
        op.uses += 1
        t0 = time.perf_counter()
        op.ksp.solve(r, u)
        self.solve_time += time.perf_counter() - t0
        check_solve(op.ksp, "elasticity (2-D)")
        if self.contact == "unilateral" and not self.comm.allreduce(
            bool(self.active.any()), op=MPI.LOR
        ):
            self._centre(u)
        self.solves += 1
        self.iterations += op.ksp.getIterationNumber()
        self.A_full.mult(u, r)
        r.axpy(-1.0, f)
        rx = r.array_r[self.wall_x]
        ux = u.array_r[self.wall_x]
        act = self.active
        P = np.where(act, self.sgn * rx / self.m, 0.0)
        pen = np.where(act, 0.0, -self.sgn * ux)
        pbar = self.comm.allreduce(float(np.sum(self.sgn * rx * act)), op=MPI.SUM)
        scale = self.comm.allreduce(float(np.max(np.abs(theta.array_r), initial=0.0)), op=MPI.MAX)
        return u, WallState(P, pen, pbar / (2.0 * self.aspect), scale)

    def update_contact(self, state: WallState, *, hold: bool = False) -> bool:
        """Primal-dual active-set update from a (total) wall state; True if it changed.

        Release an active dof whose pressure is tensile (P < −tol·scale); activate an
        inactive one that penetrates the wall (pen > tol·scale); scale = max(|p̄|, max P).
        ``hold``: never empty a non-empty set; the last nodes in contact are held, and
        their p̄ turns negative where the plate leaves both walls (the coupler's located
        contact loss, :class:`fe_frog.models.plate2d.model.FrogSlider2D`).
        """
        if self.contact != "unilateral":
            return False
        pmax = self.comm.allreduce(float(np.max(np.abs(state.P), initial=0.0)), op=MPI.MAX)
        tol = self.contact_tol * max(abs(state.pbar), pmax, 1e-300)
        # not below the round-off of the solve (where the plate is about to leave or touch
        # the walls, P and pen are differences of O(θ) terms)
        tol = max(tol, ROUNDOFF * state.scale)
        new = np.where(self.active, state.P > -tol, state.pen > tol)
        changed = self.comm.allreduce(bool(np.any(new != self.active)), op=MPI.LOR)
        self.held = False
        if changed and hold and not self._any(new) and self._any(self.active):
            changed = self.held = True  # the whole plate would leave: hold the set
            self._recent.clear()
            return False
        if not changed:
            self._recent.clear()
        else:
            key = self._set_key(new)
            if key in self._recent:  # the full update cycles: one node per wall at a time
                new = self._one_node_per_wall(state, tol)
                if hold and not self._any(new):
                    self._recent.clear()
                    self.held = True
                    return False
            self._recent = [*self._recent[-5:], self._set_key(self.active)]
            self.active = new
        return changed

    def _any(self, active: np.ndarray) -> bool:
        """Whether any wall dof of ``active`` is in contact, on any rank (collective)."""
        return self.comm.allreduce(bool(active.any()), op=MPI.LOR)

    def fit(self, state: WallState) -> float:
        """½ (max pen_left + max pen_right): how far a plate off both walls overlaps the slot.

        Negative while it fits: then −fit is the clearance left at each wall when the
        plate is centred between them by translation. It is independent of the
        x-translation of the gauge, and it turns positive where the free thermal expansion
        first fills the slot (the located contact closure).
        """
        worst = []
        for side in (1.0, -1.0):
            pen = state.pen[self.sgn == side]
            worst.append(self.comm.allreduce(float(pen.max(initial=-np.inf)), op=MPI.MAX))
        return 0.5 * (worst[0] + worst[1])

    def _set_key(self, active: np.ndarray) -> tuple:
        h = hashlib.sha1(np.packbits(active).tobytes()).hexdigest()
        return tuple(self.comm.allgather(h))

    def _one_node_per_wall(self, state: WallState, tol: float) -> np.ndarray:
        """A damped active-set step, taken when the full one would repeat a recent set.

        Near a closure (or a release) the full primal-dual update can alternate between
        two sets, each violating the other's conditions (most often when the plate comes
        back to walls it had left entirely). Then only the worst violation of each wall
        changes: release the most tensile node if there is one, else activate the most
        penetrating one. Each such step changes the set by one node per wall, so the
        iteration cannot cycle through the same pair again.
        """
        new = self.active.copy()
        release = self.active & (state.P < -tol)
        enter = ~self.active & (state.pen > tol)
        use_release = self.comm.allreduce(bool(release.any()), op=MPI.LOR)
        cand, val = (release, -state.P) if use_release else (enter, state.pen)
        for side in (1.0, -1.0):
            mask = cand & (self.sgn == side)
            worst = self.comm.allreduce(float(val[mask].max(initial=-np.inf)), op=MPI.MAX)
            if np.isfinite(worst):
                new[mask & (val == worst)] = not use_release
        return new

    def solve_contact(self, theta: PETSc.Vec, *, max_it: int = 100,
                      hold: bool = False) -> WallState:  # fmt: skip
        """Solve the (unilateral) contact problem for θ by active-set iterations."""
        for _ in range(max_it):
            _, st = self.solve(theta)
            if not self.update_contact(st, hold=hold):
                return st
        raise RuntimeError(f"contact active set did not settle in {max_it} iterations")

    def set_all_active(self) -> None:
        """Every wall dof in contact (the plate fits the slot: the initial state)."""
        self.active[:] = True

    # ------------------------------------------------------------------ fields
    def displacement(self, theta: PETSc.Vec) -> fem.Function:
        """u for θ (current active set) as a Function, gauge ∫ u_z dΩ = 0 for free ends."""
        u, _ = self.solve(theta, self.u.x.petsc_vec)
        if self.ends == "free":
            mean = self._uz_mean.dot(u)
            u.array[1::2] -= mean
        self.u.x.scatter_forward()
        return self.u

    def stress_expression(self, u: fem.Function, theta: fem.Function) -> ufl.core.expr.Expr:
        """s = λ' tr(e) I + 2 μ' e − θ I (in-plane, 2×2)."""
        e = ufl.sym(ufl.grad(u))
        return self.lam * ufl.tr(e) * ufl.Identity(2) + 2.0 * self.mu * e - theta * ufl.Identity(2)

    def syy_expression(self, u: fem.Function, theta: fem.Function) -> ufl.core.expr.Expr:
        """The out-of-plane stress s_yy = ν' tr(e) − θ (plane strain, ε_yy = 0)."""
        return self.lam * ufl.div(u) - theta

    def destroy(self) -> None:
        """Free the PETSc objects."""
        for op in self._ops.values():
            op.ksp.destroy()
            op.A.destroy()
        self._ops.clear()
        for obj in (self.A_full, self.C, self._f, self._r, self.u_vec, self._uz_mean):
            if obj is not None:
                obj.destroy()
        if self.shear_point is not None:
            for vec in (*self._shear_vecs.values(), self._shear_load):
                vec.destroy()
        if self._rigid is not None:
            for vec in self._rigid[0]:
                vec.destroy()
