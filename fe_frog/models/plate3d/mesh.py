"""Meshes of the 3-D plate x ∈ (-1, 1), y ∈ (0, Wa), z ∈ (0, A) (lengths by L).

Wa = W/L is the width across the sliding direction, A = H/L the height along it. Facet
tags: :data:`LEFT` (x = -1), :data:`RIGHT` (x = +1) -- the walls, the contact faces --,
:data:`BOTTOM` (z = 0), :data:`TOP` (z = A) -- the ends --, :data:`FRONT` (y = 0),
:data:`BACK` (y = Wa) -- the sides. Every boundary facet of a box lies on one face.

* :func:`structured_box`: ``nx × ny × nz`` equal hexahedra (or tetrahedra, 6 per cube),
  the same x-nodes as the 1-D interval mesh (tensor meshes: the 3-D model then agrees
  with the 1-D one to round-off where the theory says it must, docs/plate3d.md).
* :func:`tensor_box`: hexahedra on given node lines (x, y, z), e.g. from
  :func:`graded_nodes` (uniform cells with the end cells split geometrically: the edge
  and corner study of docs/plate3d.md §5).
* :func:`quarter_tags`: the tags of the quarter y < Wa, z < A of a box symmetric in y
  and z (the faces y = Wa, z = A its symmetry planes, the faces y = 0, z = 0 free).
* :func:`gmsh_box`: tetrahedra from gmsh, graded from ``h_corner`` at the 8 edges of the
  two walls (where the wall meets a free face: the pressure singularities) and
  ``h_wall`` on the walls to ``h`` in the bulk; built on rank 0 and distributed, or read
  from the ``.msh`` cache of the 2-D plate (:class:`BoxMeshSpec`, ``fe-frog mesh``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from fe_frog.core.grading import edge_nodes, graded_nodes, wall_nodes
from fe_frog.core.parameters import ParameterError
from fe_frog.fem._dolfinx import MPI, mesh
from fe_frog.models.plate2d.mesh import gmsh_cached, spec_digest, tag_boundary

__all__ = [
    "BACK",
    "BOTTOM",
    "FREE_BOTTOM",
    "FREE_FRONT",
    "FRONT",
    "LEFT",
    "RIGHT",
    "TOP",
    "BoxMeshSpec",
    "edge_nodes",
    "gmsh_box",
    "graded_nodes",
    "quarter_tags",
    "structured_box",
    "tensor_box",
    "wall_nodes",
]  # fmt: skip

#: Facet tags: walls x = ∓1, ends z = 0, A (as in 2-D), sides y = 0, Wa.
LEFT, RIGHT, BOTTOM, TOP, FRONT, BACK = 1, 2, 3, 4, 5, 6
#: Tags of a quarter box's free faces y = 0, z = 0 (:func:`quarter_tags`): no roller.
FREE_FRONT, FREE_BOTTOM = 7, 8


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


def tensor_box(
    comm: MPI.Comm, xs: np.ndarray, ys: np.ndarray, zs: np.ndarray
) -> tuple[mesh.Mesh, mesh.MeshTags]:
    """Hexahedra on the node lines ``xs`` × ``ys`` × ``zs`` (increasing), with facet tags.

    The box is (xs[0], xs[-1]) × (ys[0], ys[-1]) × (zs[0], zs[-1]); the walls must be
    x = ∓1 (xs[0] = −1, xs[-1] = 1) and the faces y = 0, z = 0. Built as DOLFINx's equal
    box whose lattice points are moved to the given lines (a piecewise linear map in each
    direction, exact on Q1 geometry).
    """
    xs, ys, zs = (np.asarray(v, dtype=float) for v in (xs, ys, zs))
    for name, v in (("xs", xs), ("ys", ys), ("zs", zs)):
        if v.ndim != 1 or v.size < 2 or np.any(np.diff(v) <= 0.0):
            raise ValueError(f"tensor_box: {name} must be increasing with >= 2 nodes")
    if not (xs[0] == -1.0 and xs[-1] == 1.0 and ys[0] == 0.0 and zs[0] == 0.0):
        raise ValueError("tensor_box: the box must be (-1, 1) x (0, Wa) x (0, A)")
    msh = mesh.create_box(
        comm, [np.array([0.0, 0.0, 0.0]), np.array([1.0, 1.0, 1.0])],
        [xs.size - 1, ys.size - 1, zs.size - 1], cell_type=mesh.CellType.hexahedron,
    )  # fmt: skip
    g = msh.geometry.x
    for axis, v in enumerate((xs, ys, zs)):
        g[:, axis] = np.interp(g[:, axis], np.linspace(0.0, 1.0, v.size), v)
    return msh, _tag_box(msh, float(ys[-1]), float(zs[-1]))


def quarter_tags(msh: mesh.Mesh, facet_tags: mesh.MeshTags) -> mesh.MeshTags:
    """The tags of a box as the quarter of one twice as wide and high (symmetric in y, z).

    The faces y = 0 and z = 0 become :data:`FREE_FRONT`, :data:`FREE_BOTTOM` (traction
    free); y = Wa (``BACK``) and z = A (``TOP``) keep their tags, so ``sides = ends =
    "constrained"`` puts the frictionless rollers of the symmetry planes there. For a
    θ(x, y, z) symmetric about y = Wa and z = A, the solution is the whole box's (every
    face free) on its quarter (tests/test_plate3d_edges.py), at a quarter of the cost.
    """
    v = facet_tags.values.copy()
    v[v == FRONT] = FREE_FRONT
    v[v == BOTTOM] = FREE_BOTTOM
    return mesh.meshtags(msh, msh.topology.dim - 1, facet_tags.indices, v)


#: bump when :meth:`BoxMeshSpec.build` changes (invalidates cached files).
_BOX_VERSION = 1


@dataclass(frozen=True)
class BoxMeshSpec:
    """What defines a gmsh box (lengths by L): the cache key covers every field.

    The facet tags and the mesh do not depend on ``sides``, ``ends`` or ``contact`` (the
    rollers are boundary conditions on the tagged faces), so those are not in the key.

    Attributes:
        aspect: A = H/L, the height along the sliding direction.
        width: Wa = W/L, the width across it.
        h: cell size in the bulk.
        h_corner: cell size at the 8 edges of the two walls.
        h_wall: cell size on the walls (default: ``h``).
        grading: distance (by L) over which sizes grow from the edge/wall value to h.
        cell: ``"tetrahedron"`` (the only cell gmsh makes here).
    """

    aspect: float
    width: float
    h: float = 0.25
    h_corner: float = 0.08
    h_wall: float | None = None
    grading: float = 0.5
    cell: str = "tetrahedron"
    #: the mesh's geometric dimension (for :func:`~fe_frog.models.plate2d.mesh.gmsh_mesh`)
    gdim: ClassVar[int] = 3

    def __post_init__(self) -> None:
        for name in ("aspect", "width", "h", "h_corner", "grading"):
            if not getattr(self, name) > 0.0:
                raise ParameterError(f"box mesh: {name} must be > 0, got {getattr(self, name)}")
        if self.h_wall is not None and not self.h_wall > 0.0:
            raise ParameterError(f"box mesh: h_wall must be > 0, got {self.h_wall}")
        if self.cell != "tetrahedron":
            raise ParameterError(f"box mesh: cell = {self.cell!r}; gmsh makes tetrahedron only")

    def key(self) -> str:
        """A file-name key unique to the spec and the generator version."""
        digest = spec_digest(self, _BOX_VERSION)
        return (f"box_A{self.aspect:g}_W{self.width:g}_h{self.h:g}_hc{self.h_corner:g}_"
                f"{self.cell[:3]}_{digest}")  # fmt: skip

    def build(self) -> None:
        """Mesh the box in the (initialized) gmsh session."""
        _build_box(self)


def _build_box(spec: BoxMeshSpec) -> None:
    import gmsh

    aspect, width, h = spec.aspect, spec.width, spec.h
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
        fld.setNumber(t, "DistMax", spec.grading)
        return t

    fields = [threshold(d_e, spec.h_corner)]
    hw = h if spec.h_wall is None else spec.h_wall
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


def gmsh_box(
    comm: MPI.Comm, aspect: float, width: float, *, h: float = 0.25, h_corner: float = 0.08,
    h_wall: float | None = None, grading: float = 0.5, cache_dir: str | Path | None = None,
) -> tuple[mesh.Mesh, mesh.MeshTags]:  # fmt: skip
    """Tetrahedra graded to the wall edges (``h_corner``) and walls (``h_wall``), tagged.

    Read on rank 0 from ``cache_dir`` (default ``$FE_FROG_MESH_CACHE`` or meshes/cache)
    when a valid ``BoxMeshSpec(...).key() + ".msh"`` is there, else meshed (not written).
    """
    spec = BoxMeshSpec(aspect, width, h, h_corner, h_wall, grading)
    return gmsh_cached(comm, spec, cache_dir=cache_dir)
