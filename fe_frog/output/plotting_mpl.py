"""The run's figures drawn with Matplotlib (``output.plotter = "matplotlib"``).

Today's figures, for publication quality: on :class:`matplotlib.figure.Figure` objects
with their own Agg canvas (:func:`new_figure`), never through
pyplot, so a user's backend stays as it was. :mod:`fe_frog.output.plotting` chooses
between this module and :mod:`fe_frog.output.plotting_pil`. Rank 0 only. No DOLFINx.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fe_frog.output.figure_data import spans, timeseries_masks, title_of

__all__ = ["new_figure", "plot_fields", "plot_phase", "plot_timeseries"]


def new_figure(**kwargs):
    """A Matplotlib Figure (keyword arguments as ``Figure``) on an Agg canvas.

    It belongs to no pyplot state and no global backend: ``fig.savefig`` renders with
    Agg, and the figure is freed with its last reference (nothing to close).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _stick_spans(ax, tau, stick, color="0.9"):
    if stick is None or not np.any(stick):
        return
    # one collection of full-height bands (x in data, y in axes units), as axvspan would
    # draw each, without a patch and a limits update per span
    from matplotlib.collections import PolyCollection

    verts = [[(a, 0.0), (a, 1.0), (b, 1.0), (b, 0.0)] for a, b in zip(*spans(tau, stick),
                                                                      strict=True)]  # fmt: skip
    bands = PolyCollection(verts, facecolors=color, edgecolors="none", linewidths=0,
                           transform=ax.get_xaxis_transform())  # fmt: skip
    ax.add_collection(bands, autolim=False)


def plot_timeseries(series: dict, summary: dict, path: Path) -> Path:
    """ż, friction and drive, p and θ(±1) against τ, stick (grey) and open contact shaded.

    The shading is :func:`fe_frog.output.plotting.timeseries_masks`'.
    """
    tau = series["tau"]
    shade, off = timeseries_masks(series, summary)
    fig = new_figure(figsize=(10, 9))
    # fixed margins: a constrained layout costs 40 % of the drawing time of these figures
    fig.subplots_adjust(left=0.08, right=0.97, top=0.9, bottom=0.06, hspace=0.22)
    axes = fig.subplots(4, 1, sharex=True)
    for a in axes:
        _stick_spans(a, tau, off, color="#dceefb")
    panels = (("zdot", "C0", "velocity ż"), (None, None, "force"), ("p", "C2", "pressure p"),
              ("theta_wall", "C1", "wall temperature θ(±1)"))  # fmt: skip
    for ax, (key, color, ylabel) in zip(axes, panels, strict=True):
        _stick_spans(ax, tau, shade)
        if key is not None:
            ax.plot(tau, series[key], color=color, lw=1.2)
        else:  # the forces: friction against the drive
            ax.plot(tau, series["friction_force"], color="C3", lw=1.2,
                    label="friction ε1 F(ż) p")  # fmt: skip
            ax.plot(tau, series["applied_force"], color="k", lw=1.0, ls="--",
                    label="drive ε1 m0 h_F")  # fmt: skip
            ax.legend(loc="upper right", fontsize=8)
        ax.set_ylabel(ylabel)
    axes[3].set_xlabel("τ = t / t*")
    st = summary.get("scales", {}).get("t_star")
    if st:
        sec = axes[0].secondary_xaxis("top", functions=(lambda x: x * st, lambda x: x / st))
        sec.set_xlabel("t [s]", fontsize=8)
        sec.tick_params(labelsize=7)
    legend = "grey: stick" + (", blue: contact open" if off is not None and off.any() else "")
    fig.suptitle(title_of(summary) + f"   ({legend})", fontsize=10)
    for a in axes:
        a.grid(alpha=0.3)
    _save(fig, path)
    return Path(path)


def plot_phase(series: dict, summary: dict, path: Path) -> Path:
    """Phase portrait ż against p, coloured by τ; the stationary state if known."""
    tau, zd, p = series["tau"], series["zdot"], series["p"]
    fig = new_figure(figsize=(11, 4.6))
    fig.subplots_adjust(left=0.06, right=0.98, top=0.88, bottom=0.12, wspace=0.22)
    axes = fig.subplots(1, 2)
    ax = axes[0]
    sc = ax.scatter(p, zd, c=tau, s=2, cmap="viridis", rasterized=True)
    ax.plot(p, zd, color="0.6", lw=0.3)
    fig.colorbar(sc, ax=ax, label="τ")
    st = summary.get("stationary")
    if st:
        for s in st:
            ax.plot(s["p_st"], s["v_st"], "r*", ms=12, label=f"stationary ({s['verdict']})")
        ax.legend(fontsize=8)
    ax.set_xlabel("pressure p")
    ax.set_ylabel("velocity ż")
    ax.set_title("phase portrait")
    ax.grid(alpha=0.3)
    ax = axes[1]
    d = summary.get("diagnostics", {})
    t0 = d.get("tail", [tau[0]])[0]
    m = tau >= t0
    ax.plot(series["theta_wall"][m], p[m], color="C1", lw=1.0)
    ax.set_xlabel("wall temperature θ(±1)")
    ax.set_ylabel("pressure p")
    ax.set_title("tail of the run: p against θ(±1)")
    ax.grid(alpha=0.3)
    fig.suptitle(title_of(summary), fontsize=10)
    _save(fig, path)
    return Path(path)


def _save(fig, path) -> None:
    """Save the PNG at 110 dpi with zlib level 1.

    Against the default level 6 that saved 0.01-0.03 s of a 0.15 s ``savefig`` of the time
    histories, for a file 14 % larger.
    """
    fig.savefig(path, dpi=110, pil_kwargs={"compress_level": 1})


def plot_fields(times: np.ndarray, x: np.ndarray, theta: np.ndarray, summary: dict, path):
    """θ(x, τ) as a space-time map, with profiles at a few times."""
    fig = new_figure(figsize=(11, 4.4))
    fig.subplots_adjust(left=0.06, right=0.98, top=0.88, bottom=0.12, wspace=0.22)
    axes = fig.subplots(1, 2)
    ax = axes[0]
    mesh = ax.pcolormesh(times, x, theta.T, shading="auto", cmap="inferno")
    fig.colorbar(mesh, ax=ax, label="θ")
    ax.set_xlabel("τ")
    ax.set_ylabel("x")
    ax.set_title("temperature θ(x, τ)")
    ax = axes[1]
    picks = np.unique(np.linspace(0, times.size - 1, min(6, times.size)).astype(int))
    for i in picks:
        ax.plot(x, theta[i], label=f"τ = {times[i]:.3g}")
    ax.set_xlabel("x")
    ax.set_ylabel("θ")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title("profiles")
    fig.suptitle(title_of(summary), fontsize=10)
    _save(fig, path)
    return Path(path)
