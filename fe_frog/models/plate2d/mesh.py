"""Meshes of the plate cross-section x ∈ (-1, 1), z ∈ (0, A), A = H/L (non-dimensional).

Two generators, both with the facet tags :data:`LEFT` (x = -1), :data:`RIGHT` (x = +1),
:data:`BOTTOM` (z = 0) and :data:`TOP` (z = A):

* :func:`gmsh_plate`: unstructured triangles (or recombined quadrilaterals) from gmsh's
  Python API, graded from ``h_corner`` at the four corners of the contact faces and
  ``h_wall`` along them to ``h`` in the bulk. The model is built on rank 0 and
  distributed by :func:`dolfinx.io.gmsh.model_to_mesh`; a ``.msh`` file of the same
  spec in the cache folder (``fe-frog mesh`` writes them) is read instead of meshing.
  The cache (:func:`gmsh_cached`, :func:`write_msh`, :func:`write_mesh_files`) takes any
  spec with ``key()``, ``build()`` and ``gdim``: the 3-D box uses it too.
* :func:`structured_plate`: a tensor grid (quadrilaterals or triangles) with ``nx`` equal
  cells across the thickness, the same x-nodes as the 1-D model's interval mesh; used to
  verify the 2-D model against the 1-D one to solver precision.

The generator lives in the package (the time loop needs it at run time); the script
``meshes/plate.py`` and ``fe-frog mesh`` are its command-line front ends.
"""

from __future__ import annotations

import hashlib
import os
import uuid
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from fe_frog.core.grading import structured_lines
from fe_frog.core.parameters import ParameterError
from fe_frog.fem._dolfinx import MPI, mesh

__all__ = [
    "BOTTOM",
    "LEFT",
    "RIGHT",
    "TOP",
    "PlateMeshSpec",
    "cache_file_ok",
    "default_cache_dir",
    "gmsh_cached",
    "gmsh_mesh",
    "gmsh_plate",
    "plate_aspect",
    "plate_mesh",
    "spec_digest",
    "spec_from_scene",
    "structured_plate",
    "tag_boundary",
    "write_mesh_files",
    "write_msh",
]

#: Facet tags: the walls (contact faces) x = ∓1 and the ends z = 0, z = A.
LEFT, RIGHT, BOTTOM, TOP = 1, 2, 3, 4

# per cell type; bump when the generator changes (invalidates cached files).
# quadrilateral 2: full-quad recombination (1 left triangles: a mixed mesh).
_VERSION = {"triangle": 1, "quadrilateral": 2}


@dataclass(frozen=True)
class PlateMeshSpec:
    """What defines a gmsh plate mesh (all lengths non-dimensional, by L).

    Attributes:
        aspect: A = H/L, the height of the cross-section.
        h: cell size in the bulk.
        h_corner: cell size at the four corners of the contact faces.
        h_wall: cell size along the contact faces (default: ``h``).
        cell: ``"triangle"`` or ``"quadrilateral"`` (gmsh recombination).
        grading: distance (by L) over which sizes grow from the corner/wall value to h.
    """

    aspect: float
    h: float = 0.1
    h_corner: float = 0.02
    h_wall: float | None = None
    cell: str = "triangle"
    grading: float = 0.5
    #: the mesh's geometric dimension (for :func:`gmsh_mesh`)
    gdim: ClassVar[int] = 2

    def __post_init__(self) -> None:
        for name in ("aspect", "h", "h_corner", "grading"):
            if not getattr(self, name) > 0.0:
                raise ParameterError(f"plate mesh: {name} must be > 0, got {getattr(self, name)}")
        if self.h_wall is not None and not self.h_wall > 0.0:
            raise ParameterError(f"plate mesh: h_wall must be > 0, got {self.h_wall}")
        if self.cell not in ("triangle", "quadrilateral"):
            raise ParameterError(f"plate mesh: cell = {self.cell!r}; use triangle, quadrilateral")

    def key(self) -> str:
        """A file-name key unique to the spec and the generator version."""
        digest = spec_digest(self, _VERSION[self.cell])
        return f"plate_A{self.aspect:g}_h{self.h:g}_hc{self.h_corner:g}_{self.cell[:3]}_{digest}"

    def build(self) -> None:
        """Mesh the plate in the (initialized) gmsh session."""
        _build_gmsh_model(self)

    def scaled(self, factor: float) -> PlateMeshSpec:
        """The same grading with every size multiplied by ``factor`` (refinement studies)."""
        hw = None if self.h_wall is None else self.h_wall * factor
        return PlateMeshSpec(
            self.aspect, self.h * factor, self.h_corner * factor, hw, self.cell, self.grading
        )


def spec_digest(spec, version: int) -> str:
    """10 hex digits of the spec's fields and its generator version (the cache key's tail)."""
    text = repr(sorted(asdict(spec).items())) + f"v{version}"
    return hashlib.sha1(text.encode()).hexdigest()[:10]


def default_cache_dir() -> Path | None:
    """``$FE_FROG_MESH_CACHE``, else ``meshes/cache`` of the source tree (if present)."""
    env = os.environ.get("FE_FROG_MESH_CACHE")
    if env:
        return Path(env)
    here = Path(__file__).resolve().parents[3] / "meshes"
    return here / "cache" if here.is_dir() else None


def _build_gmsh_model(spec: PlateMeshSpec) -> None:
    """Build the geometry, size fields and mesh in the (initialized) gmsh session."""
    import gmsh

    A = spec.aspect
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", 1)
    gmsh.model.add("plate")
    occ = gmsh.model.geo
    pts = [occ.addPoint(-1.0, 0.0, 0.0), occ.addPoint(1.0, 0.0, 0.0),
           occ.addPoint(1.0, A, 0.0), occ.addPoint(-1.0, A, 0.0)]  # fmt: skip
    bottom = occ.addLine(pts[0], pts[1])
    right = occ.addLine(pts[1], pts[2])
    top = occ.addLine(pts[2], pts[3])
    left = occ.addLine(pts[3], pts[0])
    loop = occ.addCurveLoop([bottom, right, top, left])
    surf = occ.addPlaneSurface([loop])
    occ.synchronize()
    for tag, curve, name in ((LEFT, left, "left"), (RIGHT, right, "right"),
                             (BOTTOM, bottom, "bottom"), (TOP, top, "top")):  # fmt: skip
        gmsh.model.addPhysicalGroup(1, [curve], tag, name=name)
    gmsh.model.addPhysicalGroup(2, [surf], 1, name="plate")
    fld = gmsh.model.mesh.field
    d_c = fld.add("Distance")
    fld.setNumbers(d_c, "PointsList", pts)
    t_c = fld.add("Threshold")
    fld.setNumber(t_c, "InField", d_c)
    fld.setNumber(t_c, "SizeMin", spec.h_corner)
    fld.setNumber(t_c, "SizeMax", spec.h)
    fld.setNumber(t_c, "DistMin", 0.0)
    fld.setNumber(t_c, "DistMax", spec.grading)
    fields = [t_c]
    hw = spec.h if spec.h_wall is None else spec.h_wall
    if hw < spec.h:
        d_w = fld.add("Distance")
        fld.setNumbers(d_w, "CurvesList", [left, right])
        fld.setNumber(d_w, "Sampling", max(100, int(4 * A / hw)))
        t_w = fld.add("Threshold")
        fld.setNumber(t_w, "InField", d_w)
        fld.setNumber(t_w, "SizeMin", hw)
        fld.setNumber(t_w, "SizeMax", spec.h)
        fld.setNumber(t_w, "DistMin", 0.0)
        fld.setNumber(t_w, "DistMax", spec.grading)
        fields.append(t_w)
    f_min = fld.add("Min")
    fld.setNumbers(f_min, "FieldsList", fields)
    fld.setAsBackgroundMesh(f_min)
    for opt in ("MeshSizeExtendFromBoundary", "MeshSizeFromPoints", "MeshSizeFromCurvature"):
        gmsh.option.setNumber(f"Mesh.{opt}", 0)
    gmsh.option.setNumber("Mesh.Algorithm", 6)  # Frontal-Delaunay
    if spec.cell == "quadrilateral":
        gmsh.option.setNumber("Mesh.RecombineAll", 1)
        # Blossom full-quad: plain Blossom leaves a few triangles, a mixed mesh that
        # dolfinx.io.gmsh.model_to_mesh cannot read as one cell type.
        gmsh.option.setNumber("Mesh.RecombinationAlgorithm", 3)
        gmsh.option.setNumber("Mesh.Algorithm", 8)  # Frontal-Delaunay for quads
    gmsh.model.mesh.generate(2)


def _checksum_path(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _tmp_name(path: Path, suffix: str) -> Path:
    """A private name next to ``path`` (unique per writer; gmsh needs the .msh suffix)."""
    return path.with_name(f".{path.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{suffix}")


def write_msh(spec, path: str | Path) -> Path:
    """Mesh ``spec`` and write it to a binary ``.msh`` file and its checksum (serial).

    Both files are written under private temporary names and moved into place with
    :func:`os.replace`, the ``.msh`` first: a killed or concurrent writer leaves either no
    file, or a ``.msh`` whose checksum file is missing or does not match, which
    :func:`cache_file_ok` rejects; never a half file that is read.
    """
    import gmsh

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp, tmp_sum = _tmp_name(path, ".msh"), _tmp_name(path, ".sha256")
    gmsh.initialize(["-noenv"], readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        spec.build()
        gmsh.option.setNumber("Mesh.Binary", 1)  # exact coordinates (ASCII keeps 16 digits)
        gmsh.write(str(tmp))
        tmp_sum.write_text(f"{_sha256(tmp)}  {path.name}\n")
        os.replace(tmp, path)
        os.replace(tmp_sum, _checksum_path(path))
    finally:
        gmsh.finalize()
        for t in (tmp, tmp_sum):
            t.unlink(missing_ok=True)
    return path


def cache_file_ok(path: str | Path) -> bool:
    """Whether the cached ``.msh`` at ``path`` exists and matches its checksum file.

    A file without its checksum file (an older fe-frog's, or a writer killed between the
    two moves) or with another SHA-256 (truncated, damaged) is not used: a warning names
    it and the caller meshes afresh; ``fe-frog mesh`` replaces it.
    """
    path = Path(path)
    if not path.is_file():
        return False
    side = _checksum_path(path)
    try:
        want = side.read_text().split()[0]
    except (OSError, IndexError):
        why = f"has no checksum file {side.name}"
    else:
        try:
            if _sha256(path) == want:
                return True
            why = f"does not match its checksum {side.name} (truncated or damaged)"
        except OSError as exc:  # removed or unreadable since is_file()
            why = f"cannot be read ({exc})"
    warnings.warn(
        f"mesh cache: {path} {why}; not used, meshing afresh (fe-frog mesh rewrites it)",
        stacklevel=2,
    )
    return False


def gmsh_cached(
    comm: MPI.Comm, spec, *, cache_dir: str | Path | None = None
) -> tuple[mesh.Mesh, mesh.MeshTags]:
    """The gmsh mesh of ``spec``, distributed over ``comm`` (built or read on rank 0).

    Args:
        comm: communicator.
        spec: the mesh definition (``key()``, ``build()``, ``gdim``).
        cache_dir: folder of cached ``.msh`` files; a file ``spec.key() + ".msh"`` there
            that passes :func:`cache_file_ok` is read instead of meshing (default:
            :func:`default_cache_dir`).

    Returns:
        The mesh and its facet tags.
    """
    import gmsh

    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = cache / (spec.key() + ".msh") if cache is not None else None
    use_file = comm.bcast(path is not None and cache_file_ok(path) if comm.rank == 0 else None,
                          root=0)  # fmt: skip

    def build() -> None:
        if use_file:
            gmsh.merge(str(path))
        else:
            spec.build()

    return gmsh_mesh(comm, build, gdim=spec.gdim)


def gmsh_plate(
    comm: MPI.Comm, spec: PlateMeshSpec, *, cache_dir: str | Path | None = None
) -> tuple[mesh.Mesh, mesh.MeshTags]:
    """The gmsh plate mesh, distributed over ``comm``: :func:`gmsh_cached` of ``spec``."""
    return gmsh_cached(comm, spec, cache_dir=cache_dir)


def gmsh_mesh(comm: MPI.Comm, build, *, gdim: int) -> tuple[mesh.Mesh, mesh.MeshTags]:
    """The mesh ``build()`` makes in a gmsh session on rank 0, distributed over ``comm``.

    ``build`` (called on rank 0 only, terminal output off) fills ``gmsh.model`` with the
    meshed, tagged geometry; the 2-D plate and the 3-D box share this.
    """
    import gmsh

    from fe_frog.fem._dolfinx import dolfinx

    if comm.rank == 0:
        gmsh.initialize(["-noenv"], readConfigFiles=False)
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            build()
            data = dolfinx.io.gmsh.model_to_mesh(gmsh.model, comm, 0, gdim=gdim)
        finally:
            gmsh.finalize()
    else:
        data = dolfinx.io.gmsh.model_to_mesh(None, comm, 0, gdim=gdim)
    msh = data.mesh
    msh.topology.create_connectivity(msh.topology.dim - 1, msh.topology.dim)
    return msh, data.facet_tags


def structured_plate(
    comm: MPI.Comm, aspect: float, nx: int, nz: int, *, cell: str = "quadrilateral"
) -> tuple[mesh.Mesh, mesh.MeshTags]:
    """A tensor grid of nx × nz equal cells on (-1, 1) × (0, aspect), with facet tags."""
    ct = mesh.CellType.quadrilateral if cell == "quadrilateral" else mesh.CellType.triangle
    msh = mesh.create_rectangle(
        comm, [np.array([-1.0, 0.0]), np.array([1.0, aspect])], [nx, nz], cell_type=ct
    )
    marks = [
        (LEFT, lambda x: np.isclose(x[0], -1.0)),
        (RIGHT, lambda x: np.isclose(x[0], 1.0)),
        (BOTTOM, lambda x: np.isclose(x[1], 0.0)),
        (TOP, lambda x: np.isclose(x[1], aspect)),
    ]
    # corner facets do not exist in 2-D: every boundary facet lies on one side only
    return msh, tag_boundary(msh, marks)


def tag_boundary(msh: mesh.Mesh, marks) -> mesh.MeshTags:
    """Facet tags of the boundary facets where ``where(x)`` holds, for each (tag, where).

    Every boundary facet must lie on one mark only (the sides of a rectangle or a box).
    """
    fdim = msh.topology.dim - 1
    msh.topology.create_connectivity(fdim, msh.topology.dim)
    idx, val = [], []
    for tag, where in marks:
        f = mesh.locate_entities_boundary(msh, fdim, where)
        idx.append(f)
        val.append(np.full_like(f, tag))
    idx = np.concatenate(idx).astype(np.int32)
    val = np.concatenate(val).astype(np.int32)
    order = np.argsort(idx)
    return mesh.meshtags(msh, fdim, idx[order], val[order])


def spec_from_scene(scene) -> PlateMeshSpec:
    """The gmsh mesh spec of a scene's [plate] keys."""
    v = scene.values
    A = v["H"] / scene.params.L if v["H"] is not None else float(v["aspect"])
    return PlateMeshSpec(
        A, v["mesh_h"], v["mesh_h_corner"], v["mesh_h_wall"], v["mesh_cell"] or "triangle"
    )


def write_mesh_files(spec, folder: str | Path, *, force: bool = False) -> tuple[Path, Path, dict]:
    """Write ``<key>.msh`` (the cache file) and ``<key>.xdmf`` (mesh + facet tags) (serial).

    A cached ``.msh`` that passes :func:`cache_file_ok` is kept (read, not meshed again)
    unless ``force``; ``stats["cached"]`` says which.

    Returns:
        The two paths and a few mesh statistics (cells, vertices, smallest/largest cell).
    """
    folder = Path(folder)
    msh_path = folder / (spec.key() + ".msh")
    cached = not force and cache_file_ok(msh_path)
    if not cached:
        write_msh(spec, msh_path)
    comm = MPI.COMM_SELF
    msh, tags = gmsh_cached(comm, spec, cache_dir=folder)
    from fe_frog.fem._dolfinx import io

    xdmf_path = folder / (spec.key() + ".xdmf")
    tags.name = "facet_tags"
    with io.XDMFFile(comm, str(xdmf_path), "w") as f:
        f.write_mesh(msh)
        f.write_meshtags(tags, msh.geometry)
    tdim = msh.topology.dim
    ncell = msh.topology.index_map(tdim).size_local
    h = msh.h(tdim, np.arange(ncell, dtype=np.int32))
    stats = {
        "cells": int(ncell),
        "vertices": int(msh.topology.index_map(0).size_local),
        "h_min": float(h.min()),
        "h_max": float(h.max()),
        "cached": cached,
    }
    return msh_path, xdmf_path, stats


def plate_aspect(scene) -> float:
    """A = H/L of the scene (``H`` in metres, or ``aspect``)."""
    v = scene.values
    return v["H"] / scene.params.L if v["H"] is not None else float(v["aspect"])


def plate_mesh(comm: MPI.Comm, scene):
    """The plate mesh and facet tags the scene asks for (collective)."""
    v = scene.values
    A = plate_aspect(scene)
    if v["plate_mesh"] == "structured":
        zs = structured_lines(v, "plate2d", A)["z"]  # equal, or graded (mesh_edge_zone > 0)
        msh, tags = structured_plate(comm, A, v["cells"], zs.size - 1,
                                     cell=v["mesh_cell"] or "quadrilateral")  # fmt: skip
        if v["mesh_edge_zone"] > 0.0:  # the lattice's z-lines moved to the graded nodes
            g = msh.geometry.x
            g[:, 1] = np.interp(g[:, 1], np.linspace(0.0, A, zs.size), zs)
        return msh, tags
    return gmsh_cached(comm, spec_from_scene(scene))
