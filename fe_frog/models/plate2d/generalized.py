"""Generalized plane strain of the plate cross-section (``plane = "generalized"``).

The plate is wide and free across its width y: instead of ε_yy = 0 (plane strain,
:mod:`fe_frog.models.plate2d.elasticity2d`) the out-of-plane strain is the affine field

    e_yy = e0 + e1 ζ,   ζ = z − A/2,

(bending about z would move the walls, u_x = 0 there), with zero resultant force and
moment across the width:

    N = ∫ s_yy dΩ = 0,   M = ∫ s_yy ζ dΩ = 0.

Bending about x is free only with free ends: the rollers u_z = 0 of constrained ends hold
it (a curvature e1 puts −e1 y²/2 into u_z), so ``ends = "constrained"`` has e1 = 0 and
only N = 0 (the moment is carried by the ends). Both are the mid-width limit of the 3-D
plate with free sides (checked against :mod:`fe_frog.models.plate3d` at W/L = 20).

In the units of the 2-D model (stresses by P*, strains by α T0 (1 + ν)/(1 − ν),
ν' = ν/(1 − ν), κ = 1 − ν'), 3-D Hooke's law with e_yy gives

    s = ν' (tr e + e_yy) I + κ e − θ I   (in-plane),   s_yy = ν' tr e + e_yy − θ,

so e_yy enters the in-plane problem as the thermal load θ → θ − ν' e_yy. **Superposition:**
the in-plane operator is unchanged; with u[f] the plane-strain solution for the load f,

    u = u[θ] − ν' e0 u[1] − ν' e1 u[ζ],

and likewise the reactions and wall states (linear for a fixed active set). u[1] and u[ζ]
are solved once per operator (contact set), then each solve costs the plane-strain solve
plus four dot products and a 2 × 2 system for (e0, e1):

    e0 ∫1 + e1 ∫ζ − ν'² (e0 a[1] + e1 a[ζ]) = ∫θ − ν' a[θ],     a[f] = u[f]·C 1 = ∫ div u[f],
    e0 ∫ζ + e1 ∫ζ² − ν'² (e0 b[1] + e1 b[ζ]) = ∫θζ − ν' b[θ],   b[f] = u[f]·C ζ = ∫ div u[f] ζ.

1 and ζ are in the P1 space, so this is the exact discrete generalized plane strain.
Identities (test functions (x + 1)/2 e_x and z e_z, docs/plate3d.md): with bilateral
walls p̄ = (1 − 2ν) θ̄ for free ends and p̄ = κ θ̄ for constrained ends, for every θ; at
uniform θ with free ends P ≡ (1 − 2ν) θ on every wall node.
"""

from __future__ import annotations

import numpy as np

from fe_frog.fem._dolfinx import PETSc, fem, ufl
from fe_frog.models.plate2d.elasticity2d import PlateElasticity, WallState

__all__ = ["GeneralizedPlateElasticity"]


class _Basis:
    """u[1], u[ζ], their wall states and the 2 × 2 matrix of one operator (contact set)."""

    __slots__ = ("G", "states", "u")

    def __init__(self, u, states, G):
        self.u, self.states, self.G = u, states, G


class GeneralizedPlateElasticity(PlateElasticity):
    """:class:`PlateElasticity` with the out-of-plane strain e0 + e1 (z − A/2) (same args)."""

    plane = "generalized"

    def __init__(self, W, V, v_to_w, facet_tags, wall_measure, **kw) -> None:
        super().__init__(W, V, v_to_w, facet_tags, wall_measure, **kw)
        A = self.aspect
        self._one = fem.Function(V)
        self._one.x.array[:] = 1.0
        self._zeta = fem.Function(V)
        self._zeta.interpolate(lambda x: x[1] - 0.5 * A)
        one, zeta = self._one.x.petsc_vec, self._zeta.x.petsc_vec
        # loads C 1, C ζ (also the functionals ∫ div u, ∫ div u ζ)
        self._f1 = self.A_full.createVecLeft()
        self._fz = self.A_full.createVecLeft()
        self.C.mult(one, self._f1)
        self.C.mult(zeta, self._fz)
        # ∫ φ_i and ∫ ζ φ_i: exact integrals ∫θ, ∫θζ of a P1 field
        v = ufl.TestFunction(V)
        x = ufl.SpatialCoordinate(V.mesh)
        dx = ufl.dx(domain=V.mesh)
        self._w1 = fem.petsc.assemble_vector(fem.form(v * dx))
        self._wz = fem.petsc.assemble_vector(fem.form((x[1] - 0.5 * A) * v * dx))
        for w in (self._w1, self._wz):
            w.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        self._I = np.array([[self._w1.dot(one), self._w1.dot(zeta)],
                            [self._wz.dot(one), self._wz.dot(zeta)]])  # fmt: skip
        self._bases: dict = {}
        #: bending about x is free only with free ends (rollers u_z = 0 on the ends of a wide
        #: plate hold the curvature e_yy ∝ z: u_z would contain −e1 y²/2 there)
        self.bending = self.ends == "free"
        self.e = (0.0, 0.0)  #: (e0, e1) of the last solve
        #: a prescribed resultant moment M = ∫ s_yy ζ dΩ (0: the free, infinitely wide plate).
        #: With the friction shear the mid-width of a finite plate with free sides carries the
        #: edge couple of its side zones (docs/thermal-contact.md §6); for checks and studies.
        self.moment = 0.0
        self.eyy = fem.Function(V, name="e_yy")  #: e_yy of the last displacement()

    # ------------------------------------------------------------------ basis
    def _basis(self) -> _Basis:
        key = self._key()
        b = self._bases.get(key)
        if b is not None:
            return b
        for k in [k for k in self._bases if k not in self._ops]:  # evicted operators
            for u in self._bases.pop(k).u:
                u.destroy()
        us, states = [], []
        for load in (self._one, self._zeta):
            u = self.A_full.createVecRight()
            u.set(0.0)
            _, st = PlateElasticity._solve(self, load.x.petsc_vec, u)  # thermal load only
            us.append(u)
            states.append(st)
        a = [u.dot(self._f1) for u in us]
        bz = [u.dot(self._fz) for u in us]
        nup2 = self.lam**2
        G = self._I - nup2 * np.array([[a[0], a[1]], [bz[0], bz[1]]])
        b = _Basis(us, states, G)
        self._bases[key] = b
        return b

    # ------------------------------------------------------------------ solves
    def _solve(self, theta: PETSc.Vec, u: PETSc.Vec | None = None,
               load: PETSc.Vec | None = None) -> tuple[PETSc.Vec, WallState]:  # fmt: skip
        """u and the wall state of θ (and a tangential ``load``) with N = M = 0.

        The friction shear's iteration (:meth:`PlateElasticity.solve`) calls this for each
        lagged wall shear, so the shear it updates from is the generalized solution's and
        the resultant conditions are met with the shear in place: the shear's axial strain
        e_zz enters s_yy through ν' tr e, so it changes (e0, e1) (it bends the plate about
        x with an end drive); u[1], u[ζ] carry no tangential load (it is in u[θ, load]).
        """
        basis = self._basis()
        u, st = super()._solve(theta, u, load)
        nup = self.lam
        rhs = np.array([self._w1.dot(theta) - nup * u.dot(self._f1),
                        self._wz.dot(theta) - nup * u.dot(self._fz) + self.moment])  # fmt: skip
        if self.bending:
            e0, e1 = np.linalg.solve(basis.G, rhs)
        else:
            e0, e1 = rhs[0] / basis.G[0, 0], 0.0
        self.e = (float(e0), float(e1))
        u.axpy(-nup * e0, basis.u[0])
        u.axpy(-nup * e1, basis.u[1])
        st = st.combine(-nup * e0, basis.states[0]).combine(-nup * e1, basis.states[1])
        return u, st

    def resultants(self, theta: PETSc.Vec, u: PETSc.Vec) -> tuple[float, float]:
        """(N, M) = (∫ s_yy, ∫ s_yy ζ) of a solution (N ≈ 0; M ≈ 0 with free ends)."""
        e0, e1 = self.e
        nup = self.lam
        n = nup * u.dot(self._f1) + e0 * self._I[0, 0] + e1 * self._I[0, 1] - self._w1.dot(theta)
        m = nup * u.dot(self._fz) + e0 * self._I[1, 0] + e1 * self._I[1, 1] - self._wz.dot(theta)
        return float(n), float(m)

    # ------------------------------------------------------------------ fields
    def displacement(self, theta: PETSc.Vec) -> fem.Function:  # noqa: D102
        u = super().displacement(theta)
        e0, e1 = self.e
        self.eyy.x.array[:] = e0 + e1 * self._zeta.x.array
        return u

    def stress_expression(self, u, theta):
        """s = ν'(tr e + e_yy) I + κ e − θ I (in-plane; e_yy of the last displacement())."""
        return super().stress_expression(u, theta) + self.lam * self.eyy * ufl.Identity(2)

    def syy_expression(self, u, theta):
        """s_yy = ν' tr e + e_yy − θ."""
        return super().syy_expression(u, theta) + self.eyy

    def destroy(self) -> None:  # noqa: D102
        for b in self._bases.values():
            for u in b.u:
                u.destroy()
        self._bases.clear()
        for w in (self._f1, self._fz, self._w1, self._wz):
            w.destroy()
        super().destroy()

