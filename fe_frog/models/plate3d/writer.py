"""Output of the 3-D plate: XDMF fields for ParaView and the wall pressure map in CSV/PNG.

``fields.xdmf``: θ, T_K, u, U_m (vectors) and per cell the stresses s_xx, s_yy, s_zz, s_yz,
s_xz, s_xy (non-dimensional, by P*) and σ_xx in Pa. ``profiles.csv`` (rank 0): one row
per wall node and output time, columns ``tau, wall, y, z, P, gap, theta`` (y = Y/L,
z = Z/L, P by P*, gap by U*). ``profiles.png``: the right wall's P(y, z) at the last output
time and P(z) along the mid-width line at the output times.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fe_frog.fem._dolfinx import fem
from fe_frog.output.fields import XdmfSeries

__all__ = ["BoxFieldWriter", "plot_wall_maps"]

_HEADER = ["tau", "wall", "y", "z", "P", "gap", "theta"]
_COMPONENTS = {"s_xx": (0, 0), "s_yy": (1, 1), "s_zz": (2, 2), "s_yz": (1, 2), "s_xz": (0, 2),
               "s_xy": (0, 1)}  # fmt: skip


class BoxFieldWriter(XdmfSeries):
    """Fields (XDMF) and wall pressure maps (CSV, PNG) of a :class:`FrogSlider3D` run."""

    def __init__(self, problem, path: Path, *, append: bool = False) -> None:
        super().__init__(problem, path, append=append)
        D0 = self._plate_functions(_COMPONENTS)
        fields = problem.update_fields()
        s = problem.fe.el.stress_expression(fields["u"], fields["theta"])
        pts = D0.element.interpolation_points
        self._expr = {k: fem.Expression(s[i, j], pts) for k, (i, j) in _COMPONENTS.items()}
        self._open_profiles(_HEADER, append)

    def write(self, tau: float) -> None:
        """Write fields and wall maps at time τ (collective)."""
        self._write_plate(tau)

    def close(self) -> None:
        """Close the files; rank 0 draws ``profiles.png``."""
        super().close()
        maps = self._close_profiles()
        if maps:
            fe = self.problem.fe
            sc = self.problem.scene
            title = (f"plate3d W/L = {fe.width:g}, H/L = {fe.aspect:g}, "
                     f"sides {sc['sides'] or 'free'}, ends {sc['ends']}, "
                     f"{sc['contact']}")  # fmt: skip
            plot_wall_maps(maps, self.path.with_name("profiles.png"), title=title)


def plot_wall_maps(maps: list[tuple[float, dict]], path: Path, *, title: str = "",
                   max_curves: int = 8) -> Path:  # fmt: skip
    """The right wall's P(y, z) at the last time and P(z) at mid-width (rank 0 only)."""
    from matplotlib import colormaps

    from fe_frog.output.plotting import new_figure

    fig = new_figure(figsize=(11, 4.5))
    axes = fig.subplots(1, 2)
    tau, prof = maps[-1]
    w = prof["right"]
    tc = axes[0].tricontourf(w["y"], w["z"], w["P"], levels=20, cmap="viridis")
    fig.colorbar(tc, ax=axes[0], label="P(y, z) / P*")
    axes[0].set_aspect("equal")
    axes[0].set_xlabel("y = Y/L (width)")
    axes[0].set_ylabel("z = Z/L (sliding)")
    axes[0].set_title(f"right wall pressure at τ = {tau:g}", fontsize=9)
    pick = np.unique(np.linspace(0, len(maps) - 1, min(max_curves, len(maps))).astype(int))
    cmap = colormaps["viridis"]
    for k, i in enumerate(pick):
        tau_i, p = maps[i]
        w = p["right"]
        dist = np.abs(w["y"] - 0.5 * (w["y"].min() + w["y"].max()))
        sel = dist <= dist.min() + 0.02 * np.ptp(w["y"])  # the nodes nearest mid-width
        order = np.argsort(w["z"][sel])
        axes[1].plot(w["P"][sel][order], w["z"][sel][order],
                     color=cmap(k / max(1, len(pick) - 1)), label=f"τ = {tau_i:g}")  # fmt: skip
    axes[1].axvline(0.0, color="k", lw=0.5)
    axes[1].set_xlabel("P(z) / P* at mid-width (nearest nodes)")
    axes[1].set_ylabel("z = Z/L")
    axes[1].legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return Path(path)
