"""Node lines of structured meshes refined toward their ends (lengths by L; NumPy only).

* :func:`graded_nodes`: equal cells with the end cells split geometrically (ratio 2), the
  edge and corner study of docs/plate3d.md §5.
* :func:`edge_nodes`: cells ``h_edge`` within ``zone`` of s = 0, then doubling per cell up
  to ``h_max`` (the converged studies of docs/plate3d.md §6).
* :func:`wall_nodes`: :func:`edge_nodes` from both walls x = ∓1.
* :func:`face_nodes`: :func:`edge_nodes` from both ends of (0, length), mirrored about the
  middle: the whole box on the §6 quarter's nodes (the scene keys ``mesh_edge_zone``,
  ``mesh_edge_h``, ``mesh_edge_hmax``, docs/plate3d.md §1).
* :func:`zone_nodes`: equal cells h_zone on (0, zone), fixed bulk cells beyond: a
  non-nested family in h_zone at fixed bulk (the unilateral rates of docs/plate3d.md §5).
* :func:`structured_lines`: the node lines of a scene's structured plate mesh.

The plate meshes (fe_frog/models/plate2d/mesh.py, plate3d/mesh.py) place their lattice
points on these lines; the scene's checks and the in-plane sizing count their nodes here,
without DOLFINx.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = [
    "edge_h",
    "edge_nodes",
    "face_nodes",
    "graded_nodes",
    "structured_lines",
    "wall_nodes",
    "zone_nodes",
]


def graded_nodes(
    a: float, b: float, n: int, layers: int = 0, ends: str = "both", *, zone: float = 0.0,
    refine: int = 0,
) -> np.ndarray:  # fmt: skip
    """Nodes of (a, b): ``n`` equal cells, refined toward the end(s) named by ``ends``.

    ``ends`` = ``"both"``, ``"a"`` or ``"b"``. The cells lying within ``zone`` of such an
    end are bisected ``refine`` times (h/2^refine there; nested under n → 2n when zone is a
    whole number of cells h), then the cell at the end is split in
    half ``layers`` times more: the last cells are h', h'/2, ..., h'/2^layers toward the
    end (h' the end cell's size), a geometric mesh with ratio 2. Bisecting every cell of
    the result (``n`` → 2n, the rest the same) gives the nested refinement.
    """
    if n < 1 or layers < 0 or refine < 0 or zone < 0.0 or ends not in ("both", "a", "b"):
        raise ValueError(f"graded_nodes: n >= 1, layers, refine, zone >= 0, ends in both|a|b "
                         f"(got {n}, {layers}, {refine}, {zone}, {ends!r})")  # fmt: skip
    h = (b - a) / n
    t = a + h * np.arange(n + 1)
    which = [e for e in ("a", "b") if ends in (e, "both")]

    def near(x):
        d = np.full(np.shape(x), np.inf)
        if "a" in which:
            d = np.minimum(d, x - a)
        if "b" in which:
            d = np.minimum(d, b - x)
        return d

    for _ in range(refine):  # the cells lying within zone of an end (nested if zone/h is whole)
        mid = 0.5 * (t[1:] + t[:-1])
        inside = near(mid) + 0.5 * np.diff(t) <= zone * (1.0 + 1e-12)
        t = np.sort(np.concatenate([t, mid[inside]]))
    parts = [t]
    if "a" in which:
        parts.append(a + (t[1] - a) * 0.5 ** np.arange(layers, 0, -1))
    if "b" in which:
        parts.append(b - (b - t[-2]) * 0.5 ** np.arange(layers, 0, -1))
    return np.unique(np.concatenate(parts))


def edge_nodes(
    length: float, h_edge: float, zone: float, h_max: float, ratio: float = 2.0
) -> np.ndarray:
    """Nodes of (0, length), fine at s = 0 (a free edge) and coarse away from it.

    Cells of size ``h_edge`` up to s = ``zone`` (rounded to whole cells), then cells growing
    by ``ratio`` per cell up to ``h_max``, then cells of about ``h_max``; the cells beyond
    the zone are scaled to end at ``length`` (none shorter than ``h_edge``). Halving
    ``h_edge`` at a fixed zone refines the zone and keeps the far cells (the tier study of
    docs/plate3d.md §6, where the solution far from the edges depends on x only).
    """
    if not (length > 0.0 and h_edge > 0.0 and zone >= 0.0 and h_max >= h_edge and ratio >= 1.0):
        raise ValueError(
            f"edge_nodes: length, h_edge > 0, zone >= 0, h_max >= h_edge, ratio >= 1 "
            f"(got {length}, {h_edge}, {zone}, {h_max}, {ratio})"
        )
    nz = max(1, round(zone / h_edge))
    if nz * h_edge >= length * (1.0 - 1e-12):
        return np.linspace(0.0, length, max(1, round(length / h_edge)) + 1)
    z = nz * h_edge
    sizes, h = [], h_edge
    while z + sum(sizes) < length:
        h = min(h * ratio, h_max)
        sizes.append(h)
    rest = np.asarray(sizes)
    scale = (length - z) / rest.sum()
    if rest.size > 1 and rest[-1] * scale < h_edge:  # a sliver at the end: drop a cell
        rest = rest[:-1]
        scale = (length - z) / rest.sum()
    far = z + np.cumsum(rest * scale)
    far[-1] = length
    return np.concatenate([np.linspace(0.0, z, nz + 1), far])


def wall_nodes(h_edge: float, zone: float, h_max: float, ratio: float = 2.0) -> np.ndarray:
    """x-nodes of (−1, 1) fine at both walls: :func:`edge_nodes` of (0, 1) from each wall."""
    s = edge_nodes(1.0, h_edge, zone, h_max, ratio)
    return np.concatenate([-1.0 + s, (1.0 - s[::-1])[1:]])


def face_nodes(length: float, h_edge: float, zone: float, h_max: float = 1.0) -> np.ndarray:
    """Nodes of (0, length) fine at both ends: :func:`edge_nodes` of the half, mirrored.

    The half (0, length/2) gets ``edge_nodes(length / 2, h_edge, zone, max(h_max, h_edge))``
    (the far cells never finer than the zone's, as the §6 studies build them), the other
    half its mirror image: exactly the nodes of the whole box built from the §6 quarter
    (benchmarks/plate3d_tier_converged.py ``box_mesh(..., full=True)``).
    """
    s = edge_nodes(0.5 * length, h_edge, zone, max(h_max, h_edge))
    return np.concatenate([s, (length - s[::-1])[1:]])


def zone_nodes(length: float, zone: float, h_zone: float, h_bulk: float) -> np.ndarray:
    """Nodes of (0, length): equal cells h_zone on (0, zone), fixed cells beyond.

    m = round(zone/h_zone) equal cells on (0, zone), then max(1, round((length −
    zone)/h_bulk)) equal cells on (zone, length). The zone's end and the bulk nodes do not
    depend on ``h_zone``: varying it (not only by halvings: the cell is zone/m for any
    whole m) changes the cells at s = 0 alone.
    """
    if not (0.0 < zone < length and 0.0 < h_zone <= zone and h_bulk > 0.0):
        raise ValueError(f"zone_nodes: 0 < zone < length, 0 < h_zone <= zone, h_bulk > 0 "
                         f"(got {length}, {zone}, {h_zone}, {h_bulk})")  # fmt: skip
    m = max(1, round(zone / h_zone))
    k = max(1, round((length - zone) / h_bulk))
    return np.concatenate([np.linspace(0.0, zone, m + 1), np.linspace(zone, length, k + 1)[1:]])


def edge_h(v: Mapping) -> float:
    """The graded zone's cell size of scene values: ``mesh_edge_h``, default 2/``cells``.

    The default is the thickness's cell size (the 1-D layer's P1 spacing on (-1, 1)), as
    ``mesh_ny`` and ``mesh_nz`` default to it.
    """
    h = v.get("mesh_edge_h")
    return float(h) if h is not None else 2.0 / int(v["cells"])


def structured_lines(v: Mapping, model: str, aspect: float, width: float | None = None
                     ) -> dict[str, np.ndarray]:  # fmt: skip
    """The node lines x, z (plate3d also y) of a structured plate mesh from scene values.

    x: ``cells`` equal cells on (-1, 1) (the 1-D layer's nodes). z on (0, aspect) and y on
    (0, width): ``mesh_nz``, ``mesh_ny`` equal cells (default: the thickness's cell size),
    or, with ``mesh_edge_zone`` > 0 and the faces of that direction free (``ends``,
    ``sides``), :func:`face_nodes` with ``mesh_edge_h`` (:func:`edge_h`), ``mesh_edge_zone``,
    ``mesh_edge_hmax``. ``v`` is a scene's values (validated).
    """
    nx = int(v["cells"])
    graded = float(v.get("mesh_edge_zone") or 0.0) > 0.0

    def line(length: float, n, free: bool) -> np.ndarray:
        if graded and free:
            return face_nodes(length, edge_h(v), v["mesh_edge_zone"], v["mesh_edge_hmax"])
        n = n if n is not None else max(1, round(nx * length / 2.0))
        return np.linspace(0.0, length, n + 1)

    out = {"x": np.linspace(-1.0, 1.0, nx + 1),
           "z": line(aspect, v["mesh_nz"], v["ends"] == "free")}  # fmt: skip
    if model == "plate3d":
        out["y"] = line(width, v["mesh_ny"], (v["sides"] or "free") == "free")
    return out
