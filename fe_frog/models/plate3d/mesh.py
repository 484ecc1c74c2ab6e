"""Meshes of the 3-D plate x ∈ (-1, 1), y ∈ (0, Wa), z ∈ (0, A) (lengths by L).

Wa = W/L is the width across the sliding direction, A = H/L the height along it. Facet
tags: :data:`LEFT` (x = -1), :data:`RIGHT` (x = +1) -- the walls, the contact faces --,
:data:`BOTTOM` (z = 0), :data:`TOP` (z = A) -- the ends --, :data:`FRONT` (y = 0),
:data:`BACK` (y = Wa) -- the sides. Every boundary facet of a box lies on one face.

* :func:`structured_box`: ``nx × ny × nz`` equal hexahedra (or tetrahedra, 6 per cube),
  the same x-nodes as the 1-D interval mesh (tensor meshes: the 3-D model then agrees
  with the 1-D one to round-off where the theory says it must, docs/plate3d.md).
* :func:`gmsh_box`: tetrahedra from gmsh, graded from ``h_corner`` at the 8 edges of the
  two walls (where the wall meets a free face: the pressure singularities) and
  ``h_wall`` on the walls to ``h`` in the bulk; built on rank 0 and distributed.
"""

from __future__ import annotations

import numpy as np

from fe_frog.fem._dolfinx import MPI, mesh
from fe_frog.models.plate2d.mesh import gmsh_mesh, tag_boundary

__all__ = ["BACK", "BOTTOM", "FRONT", "LEFT", "RIGHT", "TOP", "gmsh_box", "structured_box"]

#: Facet tags: walls x = ∓1, ends z = 0, A (as in 2-D), sides y = 0, Wa.
LEFT, RIGHT, BOTTOM, TOP, FRONT, BACK = 1, 2, 3, 4, 5, 6


def _tag_box(msh: mesh.Mesh, width: float, aspect: float) -> mesh.MeshTags:
    marks = [
        (LEFT, lambda x: np.isclose(x[0], -1.0)),
        (RIGHT, lambda x: np.isclose(x[0], 1.0)),
        (BOTTOM, lambda x: np.isclose(x[2], 0.0)),
        (TOP, lambda x: np.isclose(x[2], aspect)),
        (FRONT, lambda x: np.isclose(x[1], 0.0)),
        (BACK, lambda x: np.isclose(x[1], width)),
    ]
    return tag_boundary(msh, marks)  # a boundary facet of a box lies on one face only


def structured_box(
    comm: MPI.Comm, aspect: float, width: float, nx: int, ny: int, nz: int, *,
    cell: str = "hexahedron",
) -> tuple[mesh.Mesh, mesh.MeshTags]:  # fmt: skip
    """nx × ny × nz equal cells on (-1, 1) × (0, width) × (0, aspect), with facet tags."""
    ct = mesh.CellType.hexahedron if cell == "hexahedron" else mesh.CellType.tetrahedron
    msh = mesh.create_box(
        comm, [np.array([-1.0, 0.0, 0.0]), np.array([1.0, width, aspect])], [nx, ny, nz],
        cell_type=ct,
    )  # fmt: skip
    return msh, _tag_box(msh, width, aspect)


def gmsh_box(
    comm: MPI.Comm, aspect: float, width: float, *, h: float = 0.25, h_corner: float = 0.08,
    h_wall: float | None = None, grading: float = 0.5,
) -> tuple[mesh.Mesh, mesh.MeshTags]:  # fmt: skip
    """Tetrahedra graded to the wall edges (``h_corner``) and walls (``h_wall``), tagged."""
    import gmsh

    def build() -> None:
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.model.add("box")
        occ = gmsh.model.occ
        vol = occ.addBox(-1.0, 0.0, 0.0, 2.0, width, aspect)
        occ.synchronize()
        faces = {}
        for _, s in gmsh.model.getBoundary([(3, vol)], oriented=False):
            c = gmsh.model.occ.getCenterOfMass(2, s)
            planes = ((LEFT, 0, -1.0), (RIGHT, 0, 1.0), (FRONT, 1, 0.0),
                      (BACK, 1, width), (BOTTOM, 2, 0.0), (TOP, 2, aspect))  # fmt: skip
            for tag, axis, val in planes:
                if abs(c[axis] - val) < 1e-9:
                    faces[tag] = s
        for tag, s in faces.items():
            gmsh.model.addPhysicalGroup(2, [s], tag)
        gmsh.model.addPhysicalGroup(3, [vol], 1)
        wall_edges = sorted({abs(c) for tag in (LEFT, RIGHT)
                             for _, c in gmsh.model.getBoundary([(2, faces[tag])],
                                                                oriented=False)})  # fmt: skip
        fld = gmsh.model.mesh.field
        d_e = fld.add("Distance")
        fld.setNumbers(d_e, "CurvesList", wall_edges)
        fld.setNumber(d_e, "Sampling", 200)

        def threshold(dist: int, size_min: float) -> int:
            """h grading from ``size_min`` at the distance field ``dist`` = 0 to h."""
            t = fld.add("Threshold")
            fld.setNumber(t, "InField", dist)
            fld.setNumber(t, "SizeMin", size_min)
            fld.setNumber(t, "SizeMax", h)
            fld.setNumber(t, "DistMin", 0.0)
            fld.setNumber(t, "DistMax", grading)
            return t

        fields = [threshold(d_e, h_corner)]
        hw = h if h_wall is None else h_wall
        if hw < h:
            d_w = fld.add("Distance")
            fld.setNumbers(d_w, "SurfacesList", [faces[LEFT], faces[RIGHT]])
            fields.append(threshold(d_w, hw))
        f_min = fld.add("Min")
        fld.setNumbers(f_min, "FieldsList", fields)
        fld.setAsBackgroundMesh(f_min)
        for opt in ("MeshSizeExtendFromBoundary", "MeshSizeFromPoints",
                    "MeshSizeFromCurvature"):  # fmt: skip
            gmsh.option.setNumber(f"Mesh.{opt}", 0)
        gmsh.model.mesh.generate(3)

    return gmsh_mesh(comm, build, gdim=3)
