"""The PETSc-vector half of a FE :class:`~fe_frog.engine.coupler.Thermal` backend.

Shared by the 1-D model (:class:`fe_frog.models.fe.problem.FEThermal`) and the 2-D plate
(:class:`fe_frog.models.plate2d.model.PlateThermal`): vector algebra, the initial θ0, the
filtered error norm of adaptive stepping, and checkpoint gather/scatter by dof
coordinates (so a restart may use another number of ranks). A subclass sets
``self.comm``, ``self.scene``, ``self.V``, ``self.heat`` (a :class:`fe_frog.fem.heat.Heat`)
and ``self.theta`` (a Function on V), then calls :meth:`_init_work`.
"""

from __future__ import annotations

import numpy as np

from fe_frog.core.expressions import Expression
from fe_frog.engine.coupler import Coupler, Thermal
from fe_frog.fem._dolfinx import MPI, PETSc

__all__ = ["FEModel", "PETScThermal"]


class PETScThermal(Thermal):
    """Vector operations, θ0, error norm and checkpoints on PETSc vectors of ``self.V``."""

    def _init_work(self) -> None:
        self._w1 = self.vector()
        self._w2 = self.vector()

    @property
    def gdim(self) -> int:
        """Coordinates that identify a dof (1 for the interval, 2 for the plate)."""
        return self.V.mesh.geometry.dim

    def vector(self) -> PETSc.Vec:  # noqa: D102
        return self.heat.Kt.createVecRight()

    def set_initial(self, out: PETSc.Vec) -> None:  # noqa: D102
        th0 = self.scene["theta0"]
        if isinstance(th0, str):
            expr = Expression(th0, "x", "theta0")
            self.theta.interpolate(lambda x: expr.array(x[0]))
        else:
            self.theta.x.array[:] = float(th0)
        self.theta.x.petsc_vec.copy(out)

    def combine(self, out: PETSc.Vec, terms) -> None:  # noqa: D102
        a, x = terms[0]
        x.copy(out)
        if a != 1.0:
            out.scale(a)
        for a, x in terms[1:]:
            out.axpy(a, x)

    def axpy(self, out: PETSc.Vec, a: float, x: PETSc.Vec) -> None:  # noqa: D102
        out.axpy(a, x)

    def error_norm(self, e, c, now, new, rtol, atol, *, keep) -> float:  # noqa: D102
        ef, sc = self._w1, self._w2
        self.heat.solve_mass_filtered(c, e, ef, keep=keep)
        sc.setArray(np.maximum(np.abs(now.array_r), np.abs(new.array_r)))
        sc.scale(rtol)
        sc.shift(atol)
        ef.pointwiseDivide(ef, sc)
        return ef.norm(PETSc.NormType.NORM_INFINITY)

    def _owned_coordinates(self) -> np.ndarray:
        n = self.V.dofmap.index_map.size_local
        return self.V.tabulate_dof_coordinates()[:n, : self.gdim]

    def gather(self, theta):  # noqa: D102
        n = self.V.dofmap.index_map.size_local
        xs = self.comm.gather(self._owned_coordinates().copy(), root=0)
        vs = self.comm.gather(theta.array_r[:n].copy(), root=0)
        if self.comm.rank != 0:
            return None
        x, val = np.concatenate(xs), np.concatenate(vs)
        order = np.lexsort(x.T[::-1])  # by the first coordinate, then the next
        return x[order], val[order]

    def scatter(self, x_ck, v_ck, out) -> bool:  # noqa: D102
        from scipy.spatial import cKDTree

        from fe_frog.core.parameters import ParameterError

        x = self._owned_coordinates()
        x_ck = np.asarray(x_ck, dtype=float).reshape(len(v_ck), -1)
        if x_ck.shape[1] != x.shape[1]:
            raise ParameterError(
                f"checkpoint holds {x_ck.shape[1]}-D coordinates; this model is {x.shape[1]}-D"
            )
        dist, idx = cKDTree(x_ck).query(x)
        exact = bool(np.all(dist <= 1e-12))
        out.setArray(v_ck[idx])  # the exact dof, else the nearest checkpoint dof
        return self.comm.allreduce(exact, op=MPI.LAND)

    def destroy(self) -> None:  # noqa: D102
        for w in (self._w1, self._w2):
            w.destroy()


class FEModel(Coupler):
    """A coupler on a FE backend: the class attribute ``backend`` builds it.

    Args:
        comm: MPI communicator.
        scene: the validated scene.
        fields: whether field output is needed (default from ``scene["outputs"]``);
            it decides what the backend computes (e.g. the reaction pressure).
    """

    backend: type[PETScThermal]

    def __init__(self, comm: MPI.Comm, scene, *, fields: bool | None = None) -> None:
        v = scene.values
        if fields is None:
            fields = "fields" in v["outputs"] and v["fields"]
        self.want_fields = fields
        self.fe = self.backend(comm, scene, fields=fields)
        super().__init__(comm, scene, self.fe)
        self.msh, self.V, self.facet_tags = self.fe.msh, self.fe.V, self.fe.facet_tags
        self.heat = self.fe.heat
        self.theta = self.fe.theta

    def update_fields(self) -> dict:
        """θ and u of the current state as Functions (collective; output times only).

        While the contact is open u is the free thermal expansion (σ_xx = 0), centred.
        """
        if self.contact_open:
            return self.fe.update_fields(self.now.theta, free=True)
        return self.fe.update_fields(self.now.theta)
