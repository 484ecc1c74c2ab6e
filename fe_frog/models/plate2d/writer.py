"""Output of the 2-D plate model: XDMF fields for ParaView, wall profiles P(z) in CSV/PNG.

``fields.xdmf``: θ, T_K, u, U_m (vector), and per cell the stresses s_xx, s_zz, s_xz, s_yy
(non-dimensional, by P*) with s_xx in Pa. ``profiles.csv`` (rank 0): one row per wall
node and output time, columns ``tau, wall, z, P, gap, theta`` (non-dimensional; z = Z/L,
P by P*, gap by U* = L α T0 (1 + ν)/(1 − ν)). ``profiles.png``: P(z) at the output times.
Open ``fields.xdmf`` with ParaView's "Xdmf3ReaderT".
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fe_frog.fem._dolfinx import fem
from fe_frog.output.fields import XdmfSeries

__all__ = ["PlateFieldWriter", "plot_profiles"]

_PROFILE_HEADER = ["tau", "wall", "z", "P", "gap", "theta"]


class PlateFieldWriter(XdmfSeries):
    """Fields (XDMF) and wall profiles (CSV, PNG) of a :class:`FrogSlider2D` run.

    Args:
        problem: the 2-D model.
        path: the ``.xdmf`` file; ``profiles.csv``/``.png`` go beside it.
        append: continue existing files (restart into the same directory).
    """

    def __init__(self, problem, path: Path, *, append: bool = False) -> None:
        super().__init__(problem, path, append=append)
        D0 = self._plate_functions(("s_xx", "s_zz", "s_xz", "s_yy"))
        fields = problem.update_fields()
        theta, u = fields["theta"], fields["u"]
        el = problem.fe.el
        s = el.stress_expression(u, theta)
        pts = D0.element.interpolation_points
        self._expr = {
            "s_xx": fem.Expression(s[0, 0], pts),
            "s_zz": fem.Expression(s[1, 1], pts),
            "s_xz": fem.Expression(s[0, 1], pts),
            "s_yy": fem.Expression(el.syy_expression(u, theta), pts),
        }
        self._open_profiles(_PROFILE_HEADER, append)

    def write(self, tau: float) -> None:
        """Write fields and wall profiles at time τ (collective)."""
        self._write_plate(tau)

    def close(self) -> None:
        """Close the files; rank 0 draws ``profiles.png``."""
        super().close()
        profiles = self._close_profiles()
        if profiles:
            plot_profiles(profiles, self.path.with_name("profiles.png"), title=self._title())

    def _title(self) -> str:
        sc = self.problem.scene
        g = sc.groups
        return (
            f"plate2d H/L = {self.problem.fe.aspect:g}, ends {sc['ends']}, {sc['contact']}; "
            f"eps1 = {g['eps1']:g}, Bi = {g['Bi']:g}, m0 = {g['m0']:g}"
        )


def plot_profiles(profiles: list[tuple[float, dict]], path: Path, *, title: str = "",
                  max_curves: int = 8) -> Path:  # fmt: skip
    """P(z)/p̄ on the right wall at up to ``max_curves`` output times (rank 0 only)."""
    from matplotlib import colormaps

    from fe_frog.output.plotting import new_figure

    pick = np.unique(np.linspace(0, len(profiles) - 1, min(max_curves, len(profiles))).astype(int))
    fig = new_figure(figsize=(10, 4.5))
    axes = fig.subplots(1, 2, sharey=True)
    cmap = colormaps["viridis"]
    for k, i in enumerate(pick):
        tau, prof = profiles[i]
        w = prof["right"]
        col = cmap(k / max(1, len(pick) - 1))
        axes[0].plot(w["P"], w["z"], color=col, label=f"τ = {tau:g}")
        axes[1].plot(w["theta"], w["z"], color=col)
    axes[0].set_xlabel("contact pressure P(z) / P*")
    axes[0].set_ylabel("z = Z/L")
    axes[0].axvline(0.0, color="k", lw=0.5)
    axes[1].set_xlabel("wall temperature θ(1, z)")
    axes[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return Path(path)
