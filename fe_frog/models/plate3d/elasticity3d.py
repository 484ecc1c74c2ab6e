"""3-D thermo-elasticity of the plate, the wall pressure map P(y, z) as a reaction density.

Units as in 2-D (stresses by P* = T0 E α/(1 − 2ν), u by U* = L α T0 (1 + ν)/(1 − ν),
lengths by L): 3-D Hooke's law is

    s = ν' tr(e) I + κ e − θ I,   ν' = ν/(1 − ν),  κ = 1 − ν' = (1 − 2ν)/(1 − ν),

the same Lamé pair as the plane-strain law of :mod:`fe_frog.models.plate2d.elasticity2d` (whose
in-plane part it is when e_yy = 0), so with e = e_xx only it is the 1-D law (8).

Boundary conditions: the walls x = ±1 carry u_x = 0 on their active (in-contact) nodes
(frictionless); the ends z = 0, A (``ends``) and the sides y = 0, Wa (``sides``) are each
traction free or a frictionless roller (u_z = 0, resp. u_y = 0).

**Null space.** With the walls holding u_x, the rigid motions left are the translation in
y (sides free), the translation in z (ends free) and the rotation about the x axis,
(0, −(z − A/2), y − Wa/2) (both free). They are removed exactly: the direct solver pins
u_y and u_z at the corner (−1, 0, 0) and u_y at (−1, 0, A), as many pins as modes (the
thermal load ∫θ div w vanishes on every rigid w, so the pins carry no reaction: the
solution is the singular problem's, in a gauge); CG gets the modes with MatSetNullSpace
and the right-hand side is projected. GAMG gets the six rigid-body modes as near-null
space. Fields are written in the gauge u ⟂ (modes) (Euclidean on the dofs), the same for
every solver.

**Pressure.** P_i = ∓ r_x,i / ∫ v_i ds at the wall dofs (r = A_full u − C θ, compression
positive); p̄ = (1/(Wa A)) ∫_wall P dy dz, the mean of both walls. Testing with
w = (x + 1)/2 e_x gives ½ ∫ s_xx dΩ = −Wa A p̄; with w = z e_z (free ends) ∫ s_zz = 0, with
w = y e_y (free sides) ∫ s_yy = 0: for bilateral walls p̄ = κ3 θ̄ for every θ with κ3 = 1
(both constrained), (1 − 2ν)/(1 − ν) (one free), 1 − 2ν (both free) (docs/plate3d.md).
"""

from __future__ import annotations

import numpy as np

from fe_frog.fem._dolfinx import PETSc, fem, ufl
from fe_frog.models.plate2d.elasticity2d import PlateElasticity
from fe_frog.models.plate2d.solvers import ITERATIVE, orthonormal_nullspace
from fe_frog.models.plate3d.mesh import BACK, BOTTOM, FRONT, TOP

__all__ = ["PlateElasticity3D", "kappa3"]


def kappa3(nu: float, sides: str, ends: str) -> float:
    """p̄/θ̄ of a bilateral plate: 1, (1 − 2ν)/(1 − ν) or 1 − 2ν with 0, 1, 2 free face pairs."""
    free = (sides == "free") + (ends == "free")
    return (1.0, (1.0 - 2.0 * nu) / (1.0 - nu), 1.0 - 2.0 * nu)[free]


class PlateElasticity3D(PlateElasticity):
    """3-D thermo-elasticity, reactions and unilateral contact (the 2-D solve/contact logic).

    Args:
        W: vector P1 space (3 components).
        V: the scalar temperature space, collapsed from ``W.sub(0)``.
        v_to_w: map from V dofs to the x-dofs of W.
        facet_tags: tags of :mod:`fe_frog.models.plate3d.mesh`.
        wall_measure: ∫ v_i ds over the walls (a V vector).
        aspect: A = H/L.
        width: Wa = W/L.
        nu: Poisson's ratio.
        ends, sides: ``"free"`` or ``"constrained"``.
        contact: ``"bilateral"`` or ``"unilateral"``.
        solver: ``"mumps"`` or ``"cg-gamg"``.
        rtol: iterative tolerance.
        contact_tol: relative tolerance of the active-set rule.
        prefix: PETSc options prefix.
    """

    plane = "3d"

    def __init__(
        self, W: fem.FunctionSpace, V: fem.FunctionSpace, v_to_w: np.ndarray, facet_tags,
        wall_measure: PETSc.Vec, *, aspect: float, width: float, nu: float, ends: str = "free",
        sides: str = "free", contact: str = "bilateral", solver: str = "mumps",
        rtol: float = 1e-10, contact_tol: float = 1e-9, prefix: str = "fe_frog_elast3d_",
        switch_after: int | None = None,
    ) -> None:  # fmt: skip
        if switch_after is not None and solver != "cg-gamg":
            raise ValueError("switch_after: the switch goes from cg-gamg to mumps")
        self.switch_after = switch_after
        self.height = float(aspect)
        self.width = float(width)
        self.sides = sides
        # the shared initializer divides the wall force by 2·aspect: here the wall area Wa·A
        self._init_common(
            W, V, v_to_w, facet_tags, wall_measure, aspect=self.height * self.width, nu=nu,
            ends=ends, contact=contact, solver=solver, rtol=rtol, contact_tol=contact_tol,
            prefix=prefix,
        )  # fmt: skip
        fdim = W.mesh.topology.dim - 1
        xv = V.tabulate_dof_coordinates()
        self.y = xv[self.wall, 1].copy()
        self.z = xv[self.wall, 2].copy()
        # rollers and pins
        fixed = []
        for face_pair, comp, tags in ((sides, 1, (FRONT, BACK)), (ends, 2, (BOTTOM, TOP))):
            if face_pair == "constrained":
                for tag in tags:
                    d = fem.locate_dofs_topological(W.sub(comp), fdim, facet_tags.find(tag))
                    fixed.append(d[d < self._n_owned])
        self.modes = self._exact_modes()  #: names of the zero-energy modes
        pinned = []  # the direct solver's pins of the null space (the iterative one projects)
        if solver not in ITERATIVE or switch_after is not None:
            pins = []
            if sides == "free":
                pins.append((1, (-1.0, 0.0, 0.0)))
            if ends == "free":
                pins.append((2, (-1.0, 0.0, 0.0)))
            if sides == "free" and ends == "free":
                pins.append((1, (-1.0, 0.0, self.height)))
            for comp, pt in pins:
                Vc, _ = W.sub(comp).collapse()
                d = fem.locate_dofs_geometrical(
                    (W.sub(comp), Vc),
                    lambda x, pt=pt: np.isclose(x[0], pt[0]) & np.isclose(x[1], pt[1])
                    & np.isclose(x[2], pt[2]),
                )[0]  # fmt: skip
                pinned.append(d[d < self._n_owned])

        def rows(parts):
            if not parts:
                return np.zeros(0, np.int32)
            return np.unique(np.concatenate(parts)).astype(np.int32)

        self._fixed_direct = rows(fixed + pinned)  # pinned is empty unless MUMPS may solve
        self._fixed = self._fixed_direct if solver not in ITERATIVE else rows(fixed)
        self._gauge = self._mode_space() if self.modes else None
        self._nullspace = self._gauge if solver in ITERATIVE else None
        self._near = self._rigid_modes() if solver == "cg-gamg" else None
        self._init_state()

    def _structure(self, kind: str):
        """With the ``auto`` switch, a MUMPS operator pins the null space (no projection)."""
        if kind in ITERATIVE:
            return self._fixed, self._nullspace
        return self._fixed_direct, None

    # ------------------------------------------------------------------ friction shear
    _end_tags = (BOTTOM, TOP)

    @property
    def _height(self) -> float:
        return self.height

    def enable_shear(self, point: str, facet_tags) -> None:
        """Friction shear −F P(y, z) e_z on both walls in slip (the 2-D iteration, in 3-D).

        The drive (total 2 Wa A m0 h_F) enters as a uniform traction on the ``bottom`` end
        face z = 0 (pushing) or the ``top`` one z = A (pulling), or ``distributed`` as a
        uniform body force; the d'Alembert force −(m0 h_F − F p̄) per unit volume balances
        the resultant along z exactly (Σ R_i = 2 Wa A p̄ on the mesh). With free sides and
        ends the rotation about x (the wall normal) is free too: a pressure map that is not
        symmetric in y gives the wall shear a moment about x, which is balanced by the
        d'Alembert force of the body's angular acceleration, the body force
        α (0, −(z − A/2), y − Wa/2) with α = −M_x/J (:meth:`_balance_shear`). So the load
        is orthogonal to every free rigid mode and the pins carry no reaction.
        """
        super().enable_shear(point, facet_tags)
        self._shear_rot = None
        if "rotation about x" in self.modes:
            w = ufl.TestFunction(self.W)
            x = ufl.SpatialCoordinate(self.W.mesh)
            rot = ufl.as_vector((0.0, -(x[2] - 0.5 * self.height), x[1] - 0.5 * self.width))
            dx = ufl.dx(domain=self.W.mesh)
            vec = fem.petsc.assemble_vector(fem.form(ufl.inner(rot, w) * dx))
            vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
            (mode,) = self._mode_vectors(["rotation about x"])
            self._shear_vecs["rot"] = vec
            self._shear_vecs["rot_mode"] = mode
            self._shear_rot = (vec, mode, vec.dot(mode))  # J = ∫ |rot|² (rot is in the space)

    def _balance_shear(self, load: PETSc.Vec) -> None:
        """Remove the moment about x of the tangential load (free sides and ends)."""
        if self._shear_rot is not None:
            vec, mode, J = self._shear_rot
            load.axpy(-load.dot(mode) / J, vec)

    def _gauge_rows(self) -> np.ndarray:
        """u_x pins of a box off both walls (empty active set) at corners of the left wall.

        Off the walls nothing holds u_x: the translation in x, the rotation about y (ends
        free: u_z = −x moves the ends) and the rotation about z (sides free) cost no
        energy. u_x is pinned at (−1, 0, 0), and at (−1, 0, A) (ends free) and
        (−1, Wa, 0) (sides free): with the pins of the null space this is a minimal set
        (no force: the thermal load is self-equilibrated), and :meth:`_centre` then puts
        the box in the middle of the slot.
        """
        left = self.sgn > 0.0
        y, z = self.y[left], self.z[left]
        corners = [(0.0, 0.0)]
        if self.ends == "free":
            corners.append((0.0, self.height))
        if self.sides == "free":
            corners.append((self.width, 0.0))
        pick = np.zeros(y.size, dtype=bool)
        for yc, zc in corners:
            pick |= np.isclose(y, yc) & np.isclose(z, zc)
        return self.wall_x[left][pick]

    def _centre(self, u: PETSc.Vec) -> None:
        """Centre a box off both walls: ∫ u_x dΩ = 0 and no mean rotation about y or z.

        Each free mode w (the x-translation; the rotation about y with free ends, about z
        with free sides) is removed in L2, u ← u − (∫ w·u / ∫ w·w) w. The modes are
        L2-orthogonal on the box and exact in the P1/Q1 space, so this is the L2
        projection; the gaps come out symmetric, as in 2-D.
        """
        if self._rigid is None:
            msh = self.W.mesh
            one = ufl.TestFunction(self.W)
            x = ufl.SpatialCoordinate(msh)
            yc, zc = 0.5 * self.width, 0.5 * self.height
            fields = [("translation x", ufl.as_vector((1.0, 0.0, 0.0)))]
            if self.ends == "free":
                fields.append(("rotation about y", ufl.as_vector((x[2] - zc, 0.0, -x[0]))))
            if self.sides == "free":
                fields.append(("rotation about z", ufl.as_vector((-(x[1] - yc), x[0], 0.0))))
            dx = ufl.dx(domain=msh)
            tests, nodal = [], self._mode_vectors([name for name, _ in fields])
            for _, w in fields:
                vec = fem.petsc.assemble_vector(fem.form(ufl.inner(w, one) * dx))
                vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
                norm = self.comm.allreduce(fem.assemble_scalar(fem.form(ufl.inner(w, w) * dx)))
                vec.scale(1.0 / norm)
                tests.append(vec)
            self._rigid = (tests, nodal)
        for vec, wn in zip(*self._rigid, strict=True):
            u.axpy(-vec.dot(u), wn)

    # ------------------------------------------------------------------ null space
    def _exact_modes(self) -> list[str]:
        modes = []
        if self.sides == "free":
            modes.append("translation y")
        if self.ends == "free":
            modes.append("translation z")
        if self.sides == "free" and self.ends == "free":
            modes.append("rotation about x")
        return modes

    def _mode_vectors(self, names: list[str]) -> list[PETSc.Vec]:
        x = self.W.tabulate_dof_coordinates()[: self._n_owned // 3]
        yc, zc = 0.5 * self.width, 0.5 * self.height
        out = []
        for name in names:
            v = self.A_full.createVecRight()
            v.set(0.0)
            a = v.array
            if name == "translation x":
                a[0::3] = 1.0
            elif name == "translation y":
                a[1::3] = 1.0
            elif name == "translation z":
                a[2::3] = 1.0
            elif name == "rotation about x":
                a[1::3] = -(x[:, 2] - zc)
                a[2::3] = x[:, 1] - yc
            elif name == "rotation about y":
                a[0::3] = x[:, 2] - zc
                a[2::3] = -x[:, 0]
            elif name == "rotation about z":
                a[0::3] = -(x[:, 1] - yc)
                a[1::3] = x[:, 0]
            out.append(v)
        return out

    def _mode_space(self) -> PETSc.NullSpace:
        vecs = self._mode_vectors(self.modes)
        ns = orthonormal_nullspace(vecs)
        for v in vecs:
            v.destroy()
        return ns

    def _rigid_modes(self) -> PETSc.NullSpace:
        names = ["translation x", "translation y", "translation z",
                 "rotation about x", "rotation about y", "rotation about z"]  # fmt: skip
        vecs = self._mode_vectors(names)
        ns = orthonormal_nullspace(vecs)
        for v in vecs:
            v.destroy()
        return ns

    # ------------------------------------------------------------------ fields
    def displacement(self, theta: PETSc.Vec) -> fem.Function:
        """u for θ (current active set) as a Function, in the gauge u ⟂ zero-energy modes."""
        u, _ = self.solve(theta, self.u.x.petsc_vec)
        if self._gauge is not None:
            self._gauge.remove(u)
        self.u.x.scatter_forward()
        return self.u

    def stress_expression(self, u: fem.Function, theta: fem.Function) -> ufl.core.expr.Expr:
        """s = ν' tr(e) I + κ e − θ I (3 × 3)."""
        e = ufl.sym(ufl.grad(u))
        one = ufl.Identity(3)
        return self.lam * ufl.tr(e) * one + 2.0 * self.mu * e - theta * one

    def syy_expression(self, u, theta):  # noqa: D102
        return self.stress_expression(u, theta)[1, 1]
