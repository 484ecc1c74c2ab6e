"""The 3-D plate frog-slider (``model = "plate3d"``): the plate backend on a box.

:class:`Plate3DThermal` is :class:`~fe_frog.models.plate2d.model.PlateThermal` (the frozen flux
shape, the stage re-solves, the unilateral active set, the cached unit responses -- the
whole coupling structure) on the box x ∈ (−1, 1), y ∈ (0, Wa), z ∈ (0, A) with the 3-D
elasticity of :mod:`fe_frog.models.plate3d.elasticity3d`:

1. heat: (M + c Kt) Θ = M r + c Bi h_T b + c κ f_P with the local frictional flux
   κ P(y, z) on both walls (lumped, as in 2-D: the heat put in is κ times the reaction);
2. elasticity: u and the wall pressure map P(y, z) from the reactions;
3. pressure: p̄ = (1/(Wa A)) ∫ P dy dz drives the body (14) (the total friction force
   per unit wall area).

Functionals are per unit wall area, so they compare with the 1-D model directly:
``integral`` = (1/(Wa A)) ∫ θ dΩ, ``wall_sum`` = (1/(Wa A)) ∫ (θ(−1, y, z) + θ(1, y, z)) dy dz.
"""

from __future__ import annotations

import numpy as np

from fe_frog.config.scene import Scene
from fe_frog.core.grading import structured_lines
from fe_frog.core.solver_costs import heat_rule_why
from fe_frog.fem._dolfinx import MPI
from fe_frog.models.plate2d.mesh import gmsh_cached
from fe_frog.models.plate2d.model import FrogSlider2D, PlateThermal, plate_aspect
from fe_frog.models.plate2d.solvers import elastic_solver_kind
from fe_frog.models.plate3d.elasticity3d import PlateElasticity3D, kappa3
from fe_frog.models.plate3d.mesh import BoxMeshSpec, structured_box, tensor_box

__all__ = ["FrogSlider3D", "Plate3DThermal", "box_mesh", "box_spec", "plate_width"]

#: W/L when neither ``W`` nor ``width_aspect`` is given.
DEFAULT_WIDTH_ASPECT = 4.0


def plate_width(scene: Scene) -> float:
    """Wa = W/L of the scene (``W`` in metres, or ``width_aspect``, default 4)."""
    v = scene.values
    if v["W"] is not None:
        return v["W"] / scene.params.L
    return float(v["width_aspect"]) if v["width_aspect"] is not None else DEFAULT_WIDTH_ASPECT


def box_spec(scene: Scene) -> BoxMeshSpec:
    """The gmsh box spec of a scene's [plate] keys (its cache key: ``fe-frog mesh``)."""
    v = scene.values
    return BoxMeshSpec(plate_aspect(scene), plate_width(scene), v["mesh_h"],
                       v["mesh_h_corner"], v["mesh_h_wall"])  # fmt: skip


def box_mesh(comm: MPI.Comm, scene: Scene):
    """The box mesh and facet tags the scene asks for (collective).

    Structured: ``cells`` across the thickness, ``mesh_ny`` across the width and
    ``mesh_nz`` along the height (default: the cell size of the thickness); with
    ``mesh_edge_zone`` > 0, y and z toward free faces on the graded lines of
    :func:`fe_frog.core.grading.structured_lines` (hexahedra, :func:`tensor_box`).
    gmsh: tetrahedra, ``mesh_h`` in the bulk, ``mesh_h_corner`` at the wall edges,
    ``mesh_h_wall`` on the walls, read from the mesh cache when ``fe-frog mesh`` wrote it.
    """
    v = scene.values
    A, Wa = plate_aspect(scene), plate_width(scene)
    if v["plate_mesh"] == "structured" and v["mesh_edge_zone"] > 0.0:
        lines = structured_lines(v, "plate3d", A, Wa)  # graded toward the free faces
        return tensor_box(comm, lines["x"], lines["y"], lines["z"])
    if v["plate_mesh"] == "structured":
        nx = v["cells"]
        ny = v["mesh_ny"] if v["mesh_ny"] is not None else max(1, round(nx * Wa / 2.0))
        nz = v["mesh_nz"] if v["mesh_nz"] is not None else max(1, round(nx * A / 2.0))
        return structured_box(comm, A, Wa, nx, ny, nz, cell=v["mesh_cell"] or "hexahedron")
    return gmsh_cached(comm, box_spec(scene))


class Plate3DThermal(PlateThermal):
    """Heat, 3-D elasticity and the wall pressure map of the box (``model = "plate3d"``)."""

    model_name = "plate3d"

    def __init__(self, comm: MPI.Comm, scene: Scene, *, fields: bool) -> None:
        self.width = plate_width(scene)
        super().__init__(comm, scene, fields=fields)
        self.area = self.aspect * self.width

    def _make_mesh(self, comm, scene):
        return box_mesh(comm, scene)

    def _make_elasticity(self, v_to_w):
        v = self.scene.values
        #: the solver rule's choice (kind, switch, why), for describe()
        steps = None  # a bilateral box keeps one operator: its fixed steps bound the solves
        if v["contact"] == "bilateral" and not v["adaptive"]:
            steps = int(float(v["tau_end"]) / float(v["dt"]))
        self.solver_choice = choice = elastic_solver_kind(
            v["elastic_solver"], self.elastic_dofs, 3, self.msh.comm.size, steps
        )
        return PlateElasticity3D(
            self.W, self.V, v_to_w, self.facet_tags, self.heat.b, aspect=self.aspect,
            width=self.width, nu=self.scene.params.nu1, ends=v["ends"],
            sides=v["sides"] or "free", contact=v["contact"],
            solver=choice.kind, switch_after=choice.switch_after,
            rtol=v["ksp_rtol"], contact_tol=v["contact_tol"],
        )  # fmt: skip

    @property
    def elastic_dofs(self) -> int:
        """Global number of elastic dofs (3 per node)."""
        return int(3 * self.W.dofmap.index_map.size_global)

    # ------------------------------------------------------------- functionals
    @property
    def wall_measure(self) -> float:  # noqa: D102
        return self.aspect * self.width

    def wall_sum(self, theta) -> float:  # noqa: D102
        return self.heat.b.dot(theta) / (self.aspect * self.width)

    def integral(self, theta) -> float:  # noqa: D102
        return self.heat.mvec.dot(theta) / (self.aspect * self.width)

    def gap_exchange_heat(self, theta, hT: float) -> float:
        """The open nodes' exchange beyond Bi's, per unit wall area (0 with all in contact)."""
        if not self.gap_exchange:
            return 0.0
        return self.heat.gap_exchange(theta, hT) / (self.aspect * self.width)

    # ------------------------------------------------------------- outputs
    #: :meth:`wall_profile` gives P(y, z), gap, θ on both walls, sorted by (y, z)
    wall_coords = ("y", "z")

    @staticmethod
    def _wall_order(yz: np.ndarray) -> np.ndarray:
        return np.lexsort((np.round(yz[:, 1], 9), np.round(yz[:, 0], 9)))  # round-off ties

    def describe(self) -> dict:  # noqa: D102
        d = super().describe()
        v = self.scene.values
        d.pop("plane", None)
        d.update({
            "name": self.model_name,
            "dofs_elastic": self.elastic_dofs,
            "cells": int(self.msh.topology.index_map(3).size_global),
            "width_aspect": self.width,
            "sides": v["sides"] or "free",
            "kappa_bilateral": kappa3(self.scene.params.nu1, v["sides"] or "free", v["ends"]),
            "null_space": list(self.el.modes),
            "elastic_solver_rule": {
                "why": self.solver_choice.why,
                "switch_after": self.solver_choice.switch_after,
                "operators_switched_to_mumps": self.el.switched,
            },
            **({"heat_solver_rule": {
                "why": heat_rule_why(),
                "operators": dict(self.heat.kinds),
                "sigma_range": [min(self.heat.sigmas), max(self.heat.sigmas)]
                if self.heat.sigmas else None,
            }} if self.heat.solver_kind == "auto" else {}),
            "mesh_cell": self.msh.topology.cell_type.name,
            "computed": ["heat (3-D FE)", "3-D elasticity every stage (reactions)"],
        })  # fmt: skip
        if v["contact"] == "bilateral":
            k = d["kappa_bilateral"]
            g = self.scene.groups
            d["equivalent_1d"] = {
                "eps1": k * g["eps1"], "gamma": k * g["gamma"], "m0": g["m0"] / k, "Bi": g["Bi"],
                "p_factor": k,
                "why": "bilateral frictionless walls: p̄ = κ θ̄ for every θ (docs/plate3d.md §3), "
                       "so the global dynamics are the 1-D model's with P* -> κ P* (exact on "
                       "tensor meshes, a discretization error otherwise)",
            }  # fmt: skip
        return d


class FrogSlider3D(FrogSlider2D):
    """The 3-D plate frog-slider: the coupler on :class:`Plate3DThermal`."""

    backend = Plate3DThermal

    @property
    def field_writer(self):
        """The writer class of this model's fields (XDMF + wall pressure maps)."""
        from fe_frog.models.plate3d.writer import BoxFieldWriter

        return BoxFieldWriter

    @staticmethod
    def render_fields(run_dir, *, h5: str = "fields.h5", tau: float | None = None,
                      title: str = ""):  # fmt: skip
        """fields_3d.png (pyvista, off-screen), or None when it cannot be drawn."""
        from fe_frog.models.plate3d.render import render_fields_safe

        return render_fields_safe(run_dir, h5=h5, tau=tau, title=title)
