"""The 1-D finite-element frog-slider: the FE heat/pressure backend on the coupler.

:class:`FEThermal` implements steps 1-3 of every stage (see :mod:`fe_frog.engine.coupler`) on a
DOLFINx interval mesh x ∈ (-1, 1): the heat equation (13) with the Robin flux (15),
(17) (:mod:`fe_frog.fem.heat`), and the contact pressure as the wall reaction of the
quasi-static elasticity (2), (8) (:mod:`fe_frog.fem.elasticity`), or from eq. (9) when
the scene needs no fields. :class:`FrogSlider1D` is the coupler on that backend.
"""

from __future__ import annotations

from fe_frog.config.scene import Scene
from fe_frog.fem._dolfinx import MPI, PETSc, fem, ufl
from fe_frog.fem.elasticity import Elasticity, MeanPressure
from fe_frog.fem.heat import Heat
from fe_frog.fem.linalg import OperatorCache
from fe_frog.fem.mesh import interval
from fe_frog.models.fe.petsc_backend import FEModel, PETScThermal

__all__ = ["FEThermal", "FrogSlider1D"]


class FEThermal(PETScThermal):
    """Heat, elasticity and pressure on a 1-D Lagrange space (PETSc vectors).

    Args:
        comm: communicator.
        scene: the scene (cells, degree, mass, Bi, θ0, pressure).
        fields: whether fields are output (then ``pressure = "auto"`` means reaction).
    """

    model_name = "fe"

    def __init__(self, comm: MPI.Comm, scene: Scene, *, fields: bool) -> None:
        v = scene.values
        self.comm = comm
        self.scene = scene
        self.msh, self.facet_tags = interval(comm, v["cells"])
        self.V = fem.functionspace(self.msh, ("Lagrange", v["degree"]))
        ds = ufl.Measure("ds", domain=self.msh, subdomain_data=self.facet_tags)
        self.heat = Heat(self.V, ds, scene.groups["Bi"], mass=v["mass"])
        self._ds = ds
        self._heat_gap: Heat | None = None  # the operator with Bi_gap, built when the gap opens
        mode = v["pressure"]
        if mode == "auto":
            mode = "reaction" if fields else "eq9"
        self.pressure_mode = mode
        self.fields = fields
        self.elasticity = Elasticity(self.V, self.facet_tags) if mode == "reaction" else None
        self._pressure = self.elasticity if mode == "reaction" else MeanPressure(self.heat.mvec)
        self._units = OperatorCache(self._build_unit, lambda _u: None)
        self._keep = True
        self.theta = fem.Function(self.V, name="theta")
        self._init_work()

    # ------------------------------------------------------------- stages
    def stage_hom(self, c, r, q, out, *, keep) -> None:  # noqa: D102
        self.heat.solve_stage(c, r, q, out, keep=keep)

    def stage_hom_open(self, c, r, q, out, *, keep) -> None:
        """The stage while the contact is open: (M + c (K + Bi_gap B)) Θ = M r + c q b.

        The FE model takes the gap's Biot number into its own operator (built and
        factorized on first use, cached per c like the contact one), which is exact for
        any θ, also one that is not even in x.
        """
        if self._heat_gap is None:
            v = self.scene.values
            self._heat_gap = Heat(self.V, self._ds, v["Bi_gap"], mass=v["mass"],
                                  prefix="fe_frog_heat_gap_")  # fmt: skip
        self._heat_gap.solve_stage(c, r, q, out, keep=keep)

    def _build_unit(self, c: float) -> tuple[PETSc.Vec, float, float]:
        unit = self.heat.unit(c, keep=self._keep)
        return unit, self._pressure(unit), self.heat.wall_sum(unit)

    def unit(self, c, *, keep):  # noqa: D102
        self._keep = keep
        return self._units(c, keep=keep)

    def pressure(self, theta) -> float:  # noqa: D102
        return self._pressure(theta)

    #: the two faces apart (walls that differ, ``wall_right``): see :meth:`unit_right`
    faces = True

    def unit_right(self, c, *, keep):
        """(Θ_R, p(Θ_R), Θ_R(+1)) for a unit flux at x = +1 alone (cached per c).

        With :meth:`unit`'s Θ_unit (both faces), the left face's response is Θ_unit − Θ_R.
        """
        self._keep = keep
        unit = self.heat.unit_right(c, keep=keep)
        return unit, self._pressure(unit), self.heat.b_right().dot(unit)

    def wall_right(self, theta) -> float:
        """θ(+1) (collective); θ(−1) = :meth:`wall_sum` − this."""
        return self.heat.b_right().dot(theta)

    def wall_sum(self, theta) -> float:  # noqa: D102
        return self.heat.wall_sum(theta)

    def integral(self, theta) -> float:  # noqa: D102
        return self.heat.integral(theta)

    # ------------------------------------------------------------- fields
    def update_fields(self, theta: PETSc.Vec, *, free: bool = False) -> dict[str, fem.Function]:
        """θ and u of a state as Functions (collective; at output times only).

        ``free``: the contact is open, so u is the free thermal expansion, centred
        (u_x = θ, σ_xx = 0, u(−1) = −u(1)). It differs from the held plate's u by p x,
        with p that plate's wall reaction (u_x − θ = −p there), which P1/P2 represent
        exactly.
        """
        theta.copy(self.theta.x.petsc_vec)
        self.theta.x.scatter_forward()
        if self.elasticity is None:
            self.elasticity = Elasticity(self.V, self.facet_tags)
        el = self.elasticity
        el.solve(theta)
        if free:
            r_left, r_right = el.reactions(el.u.x.petsc_vec, theta)
            x = self.V.tabulate_dof_coordinates()[: self.V.dofmap.index_map.size_local, 0]
            n = x.size
            el.u.x.array[:n] += 0.5 * (r_left - r_right) * x
        el.u.x.scatter_forward()
        return {"theta": self.theta, "u": el.u}

    def operators_built(self) -> int:  # noqa: D102
        gap = self._heat_gap.operators_built if self._heat_gap is not None else 0
        return self.heat.operators_built + gap

    def describe(self) -> dict:  # noqa: D102
        computed, skipped = ["heat (FE)"], []
        if self.pressure_mode == "reaction":
            computed.append("elasticity every stage (reaction pressure)")
        else:
            skipped.append("elasticity in the time loop: p from eq. (9)")
            if self.fields:
                computed.append("elasticity at output times (fields)")
        if not self.fields:
            skipped.append("fields (the scene outputs series only)")
        return {
            "name": self.model_name,
            "pressure": self.pressure_mode,
            "dofs": int(self.V.dofmap.index_map.size_global),
            "cells": self.scene["cells"],
            "degree": self.scene["degree"],
            "mass": self.scene["mass"],
            "computed": computed,
            "skipped": skipped,
        }

    def destroy(self) -> None:  # noqa: D102
        super().destroy()
        self._units.clear()
        self.heat.destroy()
        if self._heat_gap is not None:
            self._heat_gap.destroy()
        if self.elasticity is not None:
            self.elasticity.destroy()


class FrogSlider1D(FEModel):
    """The 1-D FE frog-slider (eqs. (13)-(17), (2), (8), (9), (14)) on :class:`FEThermal`."""

    backend = FEThermal

    @property
    def pressure_mode(self) -> str:
        """``reaction`` or ``eq9``."""
        return self.fe.pressure_mode

    @property
    def elasticity(self) -> Elasticity | None:
        """The elasticity problem, if built."""
        return self.fe.elasticity
