"""DOLFINx's 1-D FE operators taken into band form: the build of :class:`BandedOperators`.

:func:`assemble` builds the DOLFINx model (:class:`~fe_frog.models.fe.problem.FEThermal`:
mesh, space, forms from the JIT cache, assembly) and takes, once, the entries of the PETSc
matrices M (consistent) and Kt = K + Bi B and the vectors ∫φ_i (the lumped mass and the
heat integral), b (the wall load and the wall sum θ(−1) + θ(1)), b_R (the right face
alone), θ0 and the pressure weights s with p = s·Θ: the wall reaction of
:class:`~fe_frog.fem.elasticity.Elasticity` written as one functional of θ
(s = Cᵀ Z A⁻¹ w_a − w_c, one elasticity solve; it equals eq. (9), ½∫θ dx, to round-off),
or ½∫φ_i for ``pressure = "eq9"``. The dofs are sorted along x (DOLFINx numbers P2 dofs,
and the dofs of several ranks, in another order); every rank gets the whole system.

With fields, and up to :data:`~fe_frog.models.fe.operators.MAX_DOFS` dofs, it also takes
the field maps: the columns of the linear maps Θ → (θ and u at the vertices, σ_xx = u_x −
θ per cell) that :class:`~fe_frog.output.fields.FieldWriter` computes with DOLFINx
(``update_fields``, P1/DG0 interpolation), one unit Θ at a time, with the contact held
and open. Collective.
"""

from __future__ import annotations

import numpy as np

from fe_frog.fem.mesh import LEFT, RIGHT
from fe_frog.models.fe.operators import MAX_DOFS, BandedOperators
from fe_frog.models.fe.problem import FEThermal

__all__ = ["Extraction", "assemble"]


def assemble(comm, scene, fields: bool):
    """(BandedOperators, the FEThermal they came from, the :class:`Extraction`) (collective)."""
    fe = FEThermal(comm, scene, fields=fields)
    ex = Extraction(comm, fe)
    return ex.operators(scene, fields), fe, ex


class Extraction:
    """The sorted order of a DOLFINx 1-D space and the operators in it (collective)."""

    def __init__(self, comm, fe: FEThermal) -> None:
        self.comm, self.fe = comm, fe
        im = fe.V.dofmap.index_map
        self._lo, self._n_own = int(im.local_range[0]), int(im.size_local)
        n = int(im.size_global)
        x = self._global(fe.V.tabulate_dof_coordinates()[: self._n_own, 0])
        order = np.argsort(x, kind="stable")  # sorted position -> PETSc index
        self.pos = np.empty(n, dtype=np.int64)
        self.pos[order] = np.arange(n)  # PETSc index -> sorted position
        self.own = self.pos[self._lo : self._lo + self._n_own]  # owned dofs' positions
        self.x, self.n = x[order], n

    def operators(self, scene, fields: bool) -> BandedOperators:
        """Everything :class:`BandedFEThermal` runs on, in the sorted order."""
        fe = self.fe
        heat = fe.heat
        lumped = heat.M is None
        trip = [self._triplets(heat.Kt)] + ([] if lumped else [self._triplets(heat.M)])
        kb = max(1, max(int(np.max(np.abs(r - c))) for r, c, _ in trip))
        mv = self.vector(heat.mvec)
        sv = self._reaction_weights() if fe.pressure_mode == "reaction" else 0.5 * mv
        pvec = fe.vector()
        fe.set_initial(pvec)
        theta0 = self.vector(pvec)
        pvec.destroy()
        ops = BandedOperators(
            n=self.n, kb=kb, lumped=lumped, x=self.x, Kb=self._band(*trip[0], kb),
            Mb=None if lumped else self._band(*trip[1], kb),
            vec=np.ascontiguousarray(np.concatenate([mv, self.vector(heat.b), sv])),
            bR=np.ascontiguousarray(self.vector(heat.b_right())), theta0=theta0,
            Kb_gap=self._gap_operator(scene, kb), describe=fe.describe(),
        )  # fmt: skip
        if fields and self.n <= MAX_DOFS:
            ops.maps = self._field_maps()
        return ops

    # ------------------------------------------------------------- gathering
    def _global(self, own: np.ndarray, lo: int | None = None) -> np.ndarray:
        """The whole vector (PETSc order) from every rank's owned part (collective)."""
        own = np.array(own, dtype=float)
        lo = self._lo if lo is None else lo
        parts = [(lo, own)] if self.comm.size == 1 else self.comm.allgather((lo, own))
        out = np.empty(sum(p.size for _, p in parts))
        for start, p in parts:
            out[start : start + p.size] = p
        return out

    def vector(self, vec) -> np.ndarray:
        """A PETSc vector of V in the sorted order (collective)."""
        g = self._global(vec.getArray(readonly=True)[: self._n_own])
        out = np.empty_like(g)
        out[self.pos] = g
        return out

    def _triplets(self, A):
        """(rows, cols, values) of an assembled matrix, sorted positions (collective)."""
        r0, r1 = A.getOwnershipRange()
        indptr, cols, vals = A.getValuesCSR()
        rows = np.repeat(np.arange(r0, r1), np.diff(indptr))
        parts = self.comm.allgather((rows, np.asarray(cols, dtype=np.int64), vals.copy()))
        rows, cols, vals = (np.concatenate([p[k] for p in parts]) for k in range(3))
        return self.pos[rows], self.pos[cols], vals

    def _band(self, rows, cols, vals, kb: int) -> np.ndarray:
        """Band storage: out[i, j − i + kb] = A_ij (flattened, C order)."""
        out = np.zeros((self.n, 2 * kb + 1))
        out[rows, cols - rows + kb] = vals
        return np.ascontiguousarray(out.ravel())

    # ------------------------------------------------------------- operators
    def _gap_operator(self, scene, kb: int) -> np.ndarray | None:
        """K + Bi_gap B as DOLFINx assembles it (FEThermal.stage_hom_open), if it differs.

        Assembled when the contact can open with another Biot number.
        """
        v = scene.values
        Bi, Bi_gap = float(scene.groups["Bi"]), v["Bi_gap"]
        if v["contact"] != "unilateral" or Bi_gap is None or float(Bi_gap) == Bi:
            return None
        from fe_frog.fem.heat import Heat

        fe = self.fe
        heat = Heat(fe.V, fe._ds, float(Bi_gap), mass=v["mass"], prefix="fe_frog_heat_gap_")
        rows, cols, vals = self._triplets(heat.Kt)
        heat.destroy()
        if np.max(np.abs(rows - cols)) > kb:
            raise AssertionError("the gap operator's band is wider than the contact one's")
        return self._band(rows, cols, vals, kb)

    def _reaction_weights(self) -> np.ndarray:
        """s with s·θ = Elasticity(θ), the mean wall reaction: Cᵀ Z A⁻¹ w_a − w_c.

        p = ½(R_left − R_right), R = a·u − c·θ, u = A⁻¹ Z C θ (Z: the wall rows zeroed), so
        p = w_a·A⁻¹ Z C θ − w_c·θ with w = ½(left − right); A is symmetric.
        """
        el = self.fe.elasticity
        (a_l, c_l), (a_r, c_r) = el._react[LEFT], el._react[RIGHT]
        wa, wc, y, s = (a_l.duplicate() for _ in range(4))
        wa.waxpy(-1.0, a_r, a_l)
        wa.scale(0.5)
        wc.waxpy(-1.0, c_r, c_l)
        wc.scale(0.5)
        el.ksp.solve(wa, y)
        y.array[el._bc_owned] = 0.0
        el.C.multTranspose(y, s)
        s.axpy(-1.0, wc)
        out = self.vector(s)
        for v in (wa, wc, y, s):
            v.destroy()
        return out

    def _field_maps(self) -> dict:
        """The field writer's linear maps of Θ, column by column (collective).

        Column j is what ``update_fields`` and the P1/DG0 interpolation of
        :class:`~fe_frog.output.fields.FieldWriter` give for the unit Θ = e_j.
        """
        from fe_frog.fem._dolfinx import fem

        fe, n = self.fe, self.n
        V1 = fem.functionspace(fe.msh, ("Lagrange", 1))
        W0 = fem.functionspace(fe.msh, ("DG", 0))
        ft, fu, fs = fem.Function(V1), fem.Function(V1), fem.Function(W0)
        pvec = fe.vector()
        u = fe.update_fields(pvec)["u"]
        sigma = fem.Expression(u.dx(0) - fe.theta, W0.element.interpolation_points)

        def owned(f):
            im = f.function_space.dofmap.index_map
            return f.x.array[: im.size_local], int(im.local_range[0])

        xv = self._global(*owned_coords(V1))
        xc = self._global(*owned_coords(W0))
        ov, oc = np.argsort(xv, kind="stable"), np.argsort(xc, kind="stable")
        maps = {"xv": xv[ov], "xc": xc[oc]}
        for tag, free in (("", False), ("_free", True)):
            Ft, Fu, Fs = np.empty((ov.size, n)), np.empty((ov.size, n)), np.empty((oc.size, n))
            for j in range(n):
                e = np.zeros(n)
                e[j] = 1.0
                pvec.array[: self._n_own] = e[self.own]
                f = fe.update_fields(pvec, free=free)
                ft.interpolate(f["theta"])
                fu.interpolate(f["u"])
                fs.interpolate(sigma)
                Ft[:, j] = self._global(*owned(ft))[ov]
                Fu[:, j] = self._global(*owned(fu))[ov]
                Fs[:, j] = self._global(*owned(fs))[oc]
            maps.update({"Fu" + tag: Fu, "Fs" + tag: Fs})
            maps["Ft"] = Ft  # the same either way (θ does not depend on the contact)
        pvec.destroy()
        return maps


def owned_coords(V) -> tuple[np.ndarray, int]:
    """The x of ``V``'s owned dofs and the first one's global index."""
    im = V.dofmap.index_map
    return V.tabulate_dof_coordinates()[: im.size_local, 0], int(im.local_range[0])
