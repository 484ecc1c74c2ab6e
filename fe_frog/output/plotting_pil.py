"""The run's figures drawn with Pillow (``output.plotter = "pillow"``, the default).

The same three figures as :mod:`fe_frog.output.plotting_mpl` (curves, shading, legend
entries, the stationary star, the colour by τ) on :mod:`fe_frog.output.raster`: NumPy
and Pillow only, so a run's plots cost neither Matplotlib's import (0.8 s) nor its
drawing. :mod:`fe_frog.output.plotting` chooses the backend. Rank 0 only. No DOLFINx.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fe_frog.output.figure_data import spans, timeseries_masks, title_of
from fe_frog.output.raster import Figure

__all__ = ["DPI", "plot_fields", "plot_phase", "plot_timeseries", "warm_up"]

#: the figures' resolution (as the Matplotlib figures')
DPI = 110


def warm_up() -> None:
    """Draw a small figure of every kind of item into memory.

    The worker does, while the run solves: fonts, colour maps, Pillow's PNG plug-in and
    the drawing code paths are then loaded, and the run's first figure draws as fast as
    the next.
    """
    import io

    from fe_frog.output.raster import font

    fig = Figure((2.0, 1.5), dpi=DPI)
    for px in {round(size * k * fig.pt) for size in (7, 8, 10, 12) for k in (1, fig.scale)}:
        font(px).getbbox("θ ż τ")
    ax, right = fig.subplots(1, 2, sharex=True)
    x = np.linspace(0.0, 1.0, 8)
    ax.bands([0.2], [0.4])
    ax.plot(x, x, label="θ ż")
    ax.plot(x, 1 - x, ls="--")
    fig.colorbar(ax.colored_line(x, x * x, x), ax, label="τ")
    ax.marker(0.5, 0.5, label="star")
    ax.legend("best")
    ax.grid()
    ax.secondary_top(2.0, "t [s]")
    ax.set_ylabel("ż")
    fig.colorbar(right.image(x, x, np.outer(x, x), cmap="inferno"), right, label="θ")
    fig.suptitle("warm-up")
    fig.render().save(io.BytesIO(), format="PNG", compress_level=1)


def _bands(ax, tau, mask, color) -> None:
    if mask is not None and np.any(mask):
        ax.bands(*spans(tau, mask), color=color)


def plot_timeseries(series: dict, summary: dict, path: Path) -> Path:
    """ż, friction and drive, p and θ(±1) against τ, stick (grey) and open contact shaded."""
    tau = np.asarray(series["tau"], float)
    shade, off = timeseries_masks(series, summary)
    fig = Figure((10, 9), dpi=DPI)
    axes = fig.subplots(4, 1, left=0.08, right=0.97, top=0.9, bottom=0.06, hspace=0.22,
                        sharex=True)  # fmt: skip
    panels = [
        ("velocity ż", [("zdot", "C0", 1.2, "-", None)]),
        ("force", [("friction_force", "C3", 1.2, "-", "friction ε1 F(ż) p"),
                   ("applied_force", "k", 1.0, "--", "drive ε1 m0 h_F")]),
        ("pressure p", [("p", "C2", 1.2, "-", None)]),
        ("wall temperature θ(±1)", [("theta_wall", "C1", 1.2, "-", None)]),
    ]  # fmt: skip
    for ax, (ylabel, curves) in zip(axes, panels, strict=True):
        _bands(ax, tau, off, "#dceefb")
        _bands(ax, tau, shade, "0.9")
        for key, color, lw, ls, label in curves:
            ax.plot(tau, series[key], color=color, lw=lw, ls=ls, label=label)
        ax.set_ylabel(ylabel)
        ax.grid()
    axes[1].legend("upper right", size=8)
    axes[-1].set_xlabel("τ = t / t*")
    st = summary.get("scales", {}).get("t_star")
    if st:
        axes[0].secondary_top(st, "t [s]", size=7)
    legend = "grey: stick" + (", blue: contact open" if off is not None and off.any() else "")
    fig.suptitle(title_of(summary) + f"   ({legend})", 10)
    return fig.save(path)


def plot_phase(series: dict, summary: dict, path: Path) -> Path:
    """Phase portrait ż against p, coloured by τ; the stationary state if known."""
    tau = np.asarray(series["tau"], float)
    zd, p = np.asarray(series["zdot"], float), np.asarray(series["p"], float)
    fig = Figure((11, 4.6), dpi=DPI)
    ax, right = fig.subplots(1, 2, left=0.065, right=0.98, top=0.88, bottom=0.12, wspace=0.22)
    ax.plot(p, zd, color="0.6", lw=0.3)
    m = ax.colored_line(p, zd, tau, cmap="viridis", lw=1.6)
    fig.colorbar(m, ax, label="τ")
    for s in summary.get("stationary") or []:
        ax.marker(s["p_st"], s["v_st"], color="r", size=12, label=f"stationary ({s['verdict']})")
    if summary.get("stationary"):
        ax.legend("best", size=8)
    ax.set_xlabel("pressure p")
    ax.set_ylabel("velocity ż")
    ax.set_title("phase portrait")
    ax.grid()
    t0 = summary.get("diagnostics", {}).get("tail", [tau[0]])[0]
    tail = tau >= t0
    right.plot(np.asarray(series["theta_wall"], float)[tail], p[tail], color="C1", lw=1.2)
    right.set_xlabel("wall temperature θ(±1)")
    right.set_ylabel("pressure p")
    right.set_title("tail of the run: p against θ(±1)")
    right.grid()
    fig.suptitle(title_of(summary), 10)
    return fig.save(path)


def plot_fields(times: np.ndarray, x: np.ndarray, theta: np.ndarray, summary: dict, path):
    """θ(x, τ) as a space-time map, with profiles at a few times."""
    fig = Figure((11, 4.4), dpi=DPI)
    ax, right = fig.subplots(1, 2, left=0.065, right=0.98, top=0.88, bottom=0.12, wspace=0.22)
    theta = np.asarray(theta, float)
    m = ax.image(times, x, theta.T, cmap="inferno")
    fig.colorbar(m, ax, label="θ")
    ax.set_xlabel("τ")
    ax.set_ylabel("x")
    ax.set_title("temperature θ(x, τ)")
    picks = np.unique(np.linspace(0, times.size - 1, min(6, times.size)).astype(int))
    for k, i in enumerate(picks):
        right.plot(x, theta[i], color=f"C{k % 10}", lw=1.5, label=f"τ = {times[i]:.3g}")
    right.set_xlabel("x")
    right.set_ylabel("θ")
    right.legend("best", size=8)
    right.grid()
    right.set_title("profiles")
    fig.suptitle(title_of(summary), 10)
    return Path(fig.save(path))
