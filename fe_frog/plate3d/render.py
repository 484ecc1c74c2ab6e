"""``fields_3d.png``: θ and −σ_xx of a 3-D run, drawn off-screen with pyvista from fields.h5.

Reads the mesh and one output time of the XDMF heavy data (h5py, no DOLFINx) and draws
two views of the box deformed by the displacement (magnified so the largest one is 5 % of
L), cut open at mid-width (y = W/2) so the section shows: the temperature θ and the normal
stress −σ_xx/P* (the wall pressure where it meets x = ±1). Hexahedra (8 nodes) and
tetrahedra (4 nodes) are drawn; DOLFINx's XDMF writer stores the cells in VTK order.
:func:`render_fields_safe` is the run's entry point: the picture is optional, so a failure
(no pyvista, no OpenGL) is reported as a warning and the run goes on.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

__all__ = ["read_box_fields", "render_fields", "render_fields_safe"]

_VTK_CELL = {4: 10, 8: 12}  # nodes per cell -> VTK_TETRA, VTK_HEXAHEDRON
_WARP_FRACTION = 0.05


def read_box_fields(h5_path: Path, tau: float | None = None) -> dict:
    """Mesh, θ, u and s_xx at the output time nearest ``tau`` (None: the last)."""
    import h5py

    from fe_frog.plate2d.render import _time_key

    with h5py.File(h5_path, "r") as f:
        geo = np.asarray(f["Mesh/mesh/geometry"][:, :3])
        top = np.asarray(f["Mesh/mesh/topology"][:])
        if top.ndim != 2 or top.shape[1] not in _VTK_CELL:
            raise ValueError(f"{h5_path}: expected linear tetrahedra or hexahedra")
        keys = sorted(f["Function/theta"].keys(), key=_time_key)
        if not keys:
            raise ValueError(f"{h5_path}: no output times")
        key = keys[-1] if tau is None else min(keys, key=lambda k: abs(_time_key(k) - tau))
        return {
            "points": geo, "cells": top, "tau": _time_key(key),
            "theta": np.asarray(f[f"Function/theta/{key}"][:, 0]),
            "u": np.asarray(f[f"Function/u/{key}"][:, :3]),
            "s_xx": np.asarray(f[f"Function/s_xx/{key}"][:, 0]),
        }  # fmt: skip


def render_fields(run_dir: str | Path, path: str | Path | None = None, *, h5: str = "fields.h5",
                  tau: float | None = None, title: str = "") -> Path:  # fmt: skip
    """Draw θ and −σ_xx on the deformed box, cut at mid-width, into ``fields_3d.png``."""
    import pyvista as pv
    import vtk

    pv.OFF_SCREEN = True
    vtk.vtkLogger.SetStderrVerbosity(vtk.vtkLogger.VERBOSITY_ERROR)
    run_dir = Path(run_dir)
    path = Path(path) if path is not None else run_dir / "fields_3d.png"
    d = read_box_fields(run_dir / h5, tau)
    pts, u = d["points"], d["u"]
    umax = float(np.max(np.abs(u))) if u.size else 0.0
    scale = _WARP_FRACTION / umax if umax > 0.0 else 0.0
    ncell, nodes = d["cells"].shape
    cells = np.hstack([np.full((ncell, 1), nodes), d["cells"]]).astype(np.int64)
    grid = pv.UnstructuredGrid(cells.ravel(), np.full(ncell, _VTK_CELL[nodes], np.uint8),
                               pts + scale * u)  # fmt: skip
    grid.point_data["theta"] = d["theta"]
    grid.cell_data["-s_xx"] = -d["s_xx"]
    ymid = 0.5 * (pts[:, 1].min() + pts[:, 1].max())
    cut = grid.clip(normal="y", origin=(0.0, ymid, 0.0), invert=False)
    plotter = pv.Plotter(off_screen=True, shape=(1, 2), window_size=(1100, 520))
    panels = (("theta", "temperature theta", "inferno"),
              ("-s_xx", "-sigma_xx / P* (per cell)", "viridis"))  # fmt: skip
    for col, (name, label, cmap) in enumerate(panels):
        plotter.subplot(0, col)
        plotter.add_mesh(cut.copy(), scalars=name, cmap=cmap, lighting=False,
                         scalar_bar_args={"title": label, "vertical": False, "position_x": 0.2,
                                          "position_y": 0.04, "width": 0.6,
                                          "title_font_size": 12})  # fmt: skip
        plotter.add_text(f"{label} at tau = {d['tau']:g}, cut at y = W/2", font_size=9)
        plotter.view_isometric()
    if title:
        plotter.subplot(0, 0)
        plotter.add_text(title, position="lower_left", font_size=7)
    plotter.screenshot(str(path))
    plotter.close()
    return path


def render_fields_safe(run_dir, *, h5: str = "fields.h5", tau: float | None = None,
                       title: str = "") -> Path | None:  # fmt: skip
    """:func:`render_fields`, or None with a warning on stderr when drawing fails."""
    try:
        return render_fields(run_dir, h5=h5, tau=tau, title=title)
    except Exception as exc:  # optional picture: never fail a finished run for it
        print(f"warning: fields_3d.png not drawn ({type(exc).__name__}: {exc})", file=sys.stderr)
        return None
