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


def read_box_fields(h5_path: Path, tau: float | None = None) -> dict:
    """Mesh, θ, u and s_xx at the output time nearest ``tau`` (None: the last)."""
    import h5py

    from fe_frog.models.plate2d.render import _fields_at

    with h5py.File(h5_path, "r") as f:
        geo = np.asarray(f["Mesh/mesh/geometry"][:, :3])
        top = np.asarray(f["Mesh/mesh/topology"][:])
        if top.ndim != 2 or top.shape[1] not in _VTK_CELL:
            raise ValueError(f"{h5_path}: expected linear tetrahedra or hexahedra")
        return _fields_at(f, h5_path, tau, geo, top)


def render_fields(run_dir: str | Path, path: str | Path | None = None, *, h5: str = "fields.h5",
                  tau: float | None = None, title: str = "") -> Path:  # fmt: skip
    """Draw θ and −σ_xx on the deformed box, cut at mid-width, into ``fields_3d.png``."""
    from fe_frog.models.plate2d.render import _draw_panels, _open_run

    pv, path, d, grid = _open_run(run_dir, path, "fields_3d.png", read_box_fields, h5, tau,
                                  _VTK_CELL)  # fmt: skip
    pts = d["points"]
    ymid = 0.5 * (pts[:, 1].min() + pts[:, 1].max())
    cut = grid.clip(normal="y", origin=(0.0, ymid, 0.0), invert=False)
    plotter = pv.Plotter(off_screen=True, shape=(1, 2), window_size=(1100, 520))
    return _draw_panels(plotter, cut, path, caption=f"at tau = {d['tau']:g}, cut at y = W/2",
                        font_size=9, view=plotter.view_isometric, title=title,
                        title_position="lower_left", mesh_kw={})  # fmt: skip


def render_fields_safe(run_dir, *, h5: str = "fields.h5", tau: float | None = None,
                       title: str = "") -> Path | None:  # fmt: skip
    """:func:`render_fields`, or None with a warning on stderr when drawing fails."""
    try:
        return render_fields(run_dir, h5=h5, tau=tau, title=title)
    except Exception as exc:  # optional picture: never fail a finished run for it
        print(f"warning: fields_3d.png not drawn ({type(exc).__name__}: {exc})", file=sys.stderr)
        return None
