"""Pictures of the 2-D plate fields, drawn off-screen with pyvista from ``fields.h5``.

``render_fields(run_dir)`` reads the mesh and one output time of a 2-D run's XDMF heavy
data (h5py, no DOLFINx needed) and draws ``fields_2d.png``: the temperature θ and the
normal stress −σ_xx/P* (the wall pressure where it meets x = ±1) on the cross-section,
deformed by the displacement (magnified so the largest one is 5 % of L), at the output
time nearest a chosen τ (the last one by default). It reads the files, so it sees the
whole mesh however many ranks wrote them; call it on one rank only.

Triangles and quadrilaterals are drawn (linear geometry: 3 or 4 nodes per cell). DOLFINx
numbers a quadrilateral's nodes as a tensor product, (0, 0), (0, 1), (1, 0), (1, 1) in the
reference cell, but its XDMF writer stores the topology in XDMF/VTK order, going round the
cell; that order is what ``fields.h5`` holds and what VTK_QUAD expects, so the cells are
passed on as read.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

__all__ = ["read_plate_fields", "render_fields"]

_VTK_CELL = {3: 5, 4: 9}  # nodes per cell -> VTK_TRIANGLE, VTK_QUAD
_WARP_FRACTION = 0.05  # largest drawn displacement, in units of L


def _time_key(k: str) -> float:
    return float(re.sub(r"_", ".", k))


def read_plate_fields(h5_path: Path, tau: float | None = None) -> dict:
    """Mesh and fields of the output time nearest ``tau`` (None: the last) of a 2-D run.

    Returns ``points`` (N, 2), ``cells`` (C, 3) for triangles or (C, 4) for
    quadrilaterals (nodes in order round the cell), ``tau``, and the point data ``theta``,
    ``u`` (N, 2) and the cell data ``s_xx`` at that time.

    Raises:
        ValueError: the mesh is neither linear triangles nor linear quadrilaterals, or the
            file holds no output time.
    """
    import h5py

    with h5py.File(h5_path, "r") as f:
        geo = np.asarray(f["Mesh/mesh/geometry"][:, :2])
        top = np.asarray(f["Mesh/mesh/topology"][:])
        if top.ndim != 2 or top.shape[1] not in _VTK_CELL:
            raise ValueError(
                f"{h5_path}: expected linear triangles or quadrilaterals, "
                f"got {top.shape[1] if top.ndim == 2 else '?'} nodes/cell"
            )
        return _fields_at(f, h5_path, tau, geo, top)


def _fields_at(f, h5_path: Path, tau: float | None, geo: np.ndarray, top: np.ndarray) -> dict:
    """The fields of the open file ``f`` at the output time nearest ``tau`` (2-D and 3-D).

    ``u`` keeps as many components as ``geo`` has coordinates.
    """
    keys = sorted(f["Function/theta"].keys(), key=_time_key)
    if not keys:
        raise ValueError(f"{h5_path}: no output times")
    key = keys[-1] if tau is None else min(keys, key=lambda k: abs(_time_key(k) - tau))
    return {
        "points": geo,
        "cells": top,
        "tau": _time_key(key),
        "theta": np.asarray(f[f"Function/theta/{key}"][:, 0]),
        "u": np.asarray(f[f"Function/u/{key}"][:, : geo.shape[1]]),
        "s_xx": np.asarray(f[f"Function/s_xx/{key}"][:, 0]),
    }


def _pyvista():
    """pyvista, set to draw off-screen (no X-server chatter from VTK)."""
    import pyvista as pv
    import vtk

    pv.OFF_SCREEN = True
    vtk.vtkLogger.SetStderrVerbosity(vtk.vtkLogger.VERBOSITY_ERROR)
    return pv


def _deformed_grid(pv, d: dict, vtk_cell: dict):
    """The mesh of ``d`` deformed by the magnified u, with θ and −s_xx (2-D and 3-D).

    The largest displacement is drawn as 5 % of L; ``theta`` is point data, ``-s_xx`` cell
    data; ``vtk_cell`` maps nodes per cell to the VTK cell type.
    """
    pts, u = d["points"], d["u"]
    umax = float(np.max(np.abs(u))) if u.size else 0.0
    scale = _WARP_FRACTION / umax if umax > 0.0 else 0.0
    xyz = np.zeros((pts.shape[0], 3))
    xyz[:, : pts.shape[1]] = pts + scale * u
    ncell, nodes = d["cells"].shape
    cells = np.hstack([np.full((ncell, 1), nodes), d["cells"]]).astype(np.int64)
    grid = pv.UnstructuredGrid(cells.ravel(), np.full(ncell, vtk_cell[nodes], np.uint8), xyz)
    grid.point_data["theta"] = d["theta"]
    grid.cell_data["-s_xx"] = -d["s_xx"]
    return grid


def render_fields(run_dir: str | Path, path: str | Path | None = None, *, h5: str = "fields.h5",
                  tau: float | None = None, title: str = "") -> Path:  # fmt: skip
    """Draw θ and −σ_xx on the deformed cross-section into ``path`` (default fields_2d.png).

    ``h5``: the heavy-data file in ``run_dir`` (a restarted run writes a new segment).
    """
    pv, path, d, grid = _open_run(run_dir, path, "fields_2d.png", read_plate_fields, h5, tau,
                                  _VTK_CELL)  # fmt: skip
    pts = d["points"]
    aspect = float(np.ptp(pts[:, 1])) / max(float(np.ptp(pts[:, 0])), 1e-300)
    panel_h = int(np.clip(560 * aspect, 420, 900))
    plotter = pv.Plotter(off_screen=True, shape=(1, 2), window_size=(1200, panel_h))

    def view() -> None:
        plotter.view_xy()
        plotter.camera.zoom(1.05)

    return _draw_panels(plotter, grid, path, caption=f"at tau = {d['tau']:g}", font_size=10,
                        view=view, title=title, title_position="upper_right",
                        mesh_kw={"show_edges": False})  # fmt: skip


def _open_run(run_dir, path, default: str, read, h5: str, tau: float | None, vtk_cell: dict):
    """pyvista, the picture's path, the fields and their deformed grid (2-D and 3-D).

    ``read(h5_path, tau)`` reads the fields; the grid is :func:`_deformed_grid`'s.
    """
    pv = _pyvista()
    run_dir = Path(run_dir)
    path = Path(path) if path is not None else run_dir / default
    d = read(run_dir / h5, tau)
    return pv, path, d, _deformed_grid(pv, d, vtk_cell)


def _draw_panels(plotter, grid, path: Path, *, caption: str, font_size: int, view, title: str,
                 title_position: str, mesh_kw: dict) -> Path:  # fmt: skip
    """θ and −σ_xx of ``grid`` side by side on ``plotter`` (1 × 2), saved to ``path``.

    ``caption`` follows each panel's label, ``view()`` sets each panel's camera, ``title``
    (if any) goes into the first panel at ``title_position`` (2-D and 3-D).
    """
    # VTK's default font has no Greek letters: the labels are spelled out.
    panels = (("theta", "temperature theta", "inferno"),
              ("-s_xx", "-sigma_xx / P* (per cell)", "viridis"))  # fmt: skip
    for col, (name, label, cmap) in enumerate(panels):
        plotter.subplot(0, col)
        plotter.add_mesh(grid.copy(), scalars=name, cmap=cmap, **mesh_kw, lighting=False,
                         scalar_bar_args={"title": label, "vertical": False,
                                          "position_x": 0.2, "position_y": 0.04,
                                          "width": 0.6, "title_font_size": 12})  # fmt: skip
        plotter.add_text(f"{label} {caption}", font_size=font_size)
        view()
    if title:
        plotter.subplot(0, 0)
        plotter.add_text(title, position=title_position, font_size=7)
    plotter.screenshot(str(path))
    plotter.close()
    return path
