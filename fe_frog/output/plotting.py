"""Figures of a run: time histories (as the paper's Figs. 6-7), phase portrait, θ(x, τ).

Drawn on :class:`matplotlib.figure.Figure` objects with their own Agg canvas
(:func:`new_figure`), never through pyplot: importing or calling this module leaves the
user's backend (a notebook's inline or widget backend, say) as it was. Rank 0 only.
No DOLFINx.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["decimate", "new_figure", "plot_fields", "plot_jobs", "plot_phase", "plot_run",
           "plot_timeseries", "title_of"]  # fmt: skip


def new_figure(**kwargs) -> Figure:
    """A Figure (keyword arguments as :class:`~matplotlib.figure.Figure`) on an Agg canvas.

    It belongs to no pyplot state and no global backend: ``fig.savefig`` renders with
    Agg, and the figure is freed with its last reference (nothing to close).
    """
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def title_of(summary: dict) -> str:
    """A one-line plot title: the groups, the regime and the period of a run summary."""
    g = summary.get("groups", {})
    d = summary.get("diagnostics", {})
    parts = [f"{k} = {g[k]:.4g}" for k in ("eps1", "Bi", "m0", "gamma") if k in g]
    reg = d.get("regime")
    if reg:
        parts.append(reg)
    if d.get("period"):
        parts.append(f"T = {d['period']:.4g}")
    return ",  ".join(parts)


def _stick_spans(ax, tau, stick, color="0.9"):
    if stick is None or not np.any(stick):
        return
    s = np.asarray(stick, bool)
    edges = np.flatnonzero(np.diff(s.astype(int)))
    starts = [0] if s[0] else []
    starts += [i + 1 for i in edges if not s[i]]
    ends = [i for i in edges if s[i]] + ([s.size - 1] if s[-1] else [])
    # one collection of full-height bands (x in data, y in axes units), as axvspan would
    # draw each, without a patch and a limits update per span
    from matplotlib.collections import PolyCollection

    verts = [[(tau[a], 0.0), (tau[a], 1.0), (tau[b], 1.0), (tau[b], 0.0)]
             for a, b in zip(starts, ends, strict=False)]  # fmt: skip
    bands = PolyCollection(verts, facecolors=color, edgecolors="none", linewidths=0,
                           transform=ax.get_xaxis_transform())  # fmt: skip
    ax.add_collection(bands, autolim=False)


def plot_timeseries(series: dict, summary: dict, path: Path) -> Path:
    """ż, friction and drive, p and θ(±1) against τ, stick (grey) and open contact shaded.

    The contact is open (light blue) from a sample flagged open to the next sample: a
    contact loss or closure is itself a sample, so the shading starts and ends at the
    located events.
    """
    tau = series["tau"]
    stick = series.get("stick")
    stick = stick > 0.5 if stick is not None else None
    contact = series.get("contact")
    off = None if contact is None else np.asarray(contact) < 0.5
    eps0 = summary.get("scene", {}).get("friction", {}).get("eps0", 1e-4)
    creep = np.abs(series["zdot"]) <= eps0
    if off is not None:
        creep &= ~off
    shade = creep if stick is None or not np.any(stick) else stick
    if off is not None and np.any(off):  # open from an open sample to the next one
        off = off | np.r_[False, off[:-1]]
    fig = new_figure(figsize=(10, 9))
    # fixed margins: a constrained layout costs 40 % of the drawing time of these figures
    fig.subplots_adjust(left=0.08, right=0.97, top=0.9, bottom=0.06, hspace=0.22)
    axes = fig.subplots(4, 1, sharex=True)
    for a in axes:
        _stick_spans(a, tau, off, color="#dceefb")
    ax = axes[0]
    _stick_spans(ax, tau, shade)
    ax.plot(tau, series["zdot"], color="C0", lw=1.2)
    ax.set_ylabel("velocity ż")
    ax = axes[1]
    _stick_spans(ax, tau, shade)
    ax.plot(tau, series["friction_force"], color="C3", lw=1.2, label="friction ε1 F(ż) p")
    ax.plot(tau, series["applied_force"], color="k", lw=1.0, ls="--", label="drive ε1 m0 h_F")
    ax.set_ylabel("force")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[2]
    _stick_spans(ax, tau, shade)
    ax.plot(tau, series["p"], color="C2", lw=1.2)
    ax.set_ylabel("pressure p")
    ax = axes[3]
    _stick_spans(ax, tau, shade)
    ax.plot(tau, series["theta_wall"], color="C1", lw=1.2)
    ax.set_ylabel("wall temperature θ(±1)")
    ax.set_xlabel("τ = t / t*")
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


def decimate(series: dict, n_max: int = 3000) -> dict:
    """At most about ``n_max`` samples for drawing, keeping every bin's min and max.

    Each bin of consecutive samples contributes its first sample and the samples where
    ż, p, θ(±1) and the friction force reach their minimum and maximum, so spikes (the
    friction peak at the end of a slip) and extremes survive.
    """
    n = len(series["tau"])
    if n <= n_max:
        return series
    k = max(1, (6 * n) // n_max)
    idx = {0, n - 1}
    for key in ("zdot", "p", "theta_wall", "friction_force"):
        y = np.asarray(series[key])
        m = (n // k) * k
        blocks = y[:m].reshape(-1, k)
        base = np.arange(0, m, k)
        idx.update((base + blocks.argmin(axis=1)).tolist())
        idx.update((base + blocks.argmax(axis=1)).tolist())
        idx.update(range(m, n))
    idx.update(range(0, n, k))
    keep = np.array(sorted(idx))
    return {key: np.asarray(val)[keep] for key, val in series.items()}


def plot_jobs(run_dir: Path, series: dict, summary: dict) -> list:
    """The PNGs of a run directory as jobs: (path, a function that draws it) each."""
    run_dir = Path(run_dir)
    series = decimate(series)
    jobs = [
        (run_dir / "timeseries.png", lambda p: plot_timeseries(series, summary, p)),
        (run_dir / "phase.png", lambda p: plot_phase(series, summary, p)),
    ]
    if (run_dir / "fields.h5").is_file():

        def fields_png(path):
            from fe_frog.output.series import Run

            times, x, th = Run(run_dir, series, summary).fields("theta")
            return plot_fields(times, x, th, summary, path) if times.size >= 2 else None

        jobs.append((run_dir / "fields.png", fields_png))
    return jobs


def _drawn(jobs) -> list[Path]:
    return [path for path, draw in jobs if draw(path) is not None]


#: a forked child's exit codes: drawn, and nothing to draw (a job that returned None)
_DRAWN, _NOTHING = 0, 3


def plot_run(run_dir: Path, series: dict, summary: dict, *, fork: bool = False) -> list[Path]:
    """All PNGs of a run directory; returns their paths.

    ``fork``: draw every figure but the last in a forked child process of its own while
    this one draws the last (POSIX; the figures are independent files, about 0.25 s of
    Matplotlib rendering each). The post-processing worker (:mod:`fe_frog.postprocess`)
    does: the run waits for its plots then, so its core is free. A figure whose child
    fails is drawn again here, so an error is raised as without ``fork``.
    """
    import fe_frog.output.forking as forking

    jobs = plot_jobs(run_dir, series, summary)
    if not fork or len(jobs) < 2 or not forking.can_fork():
        return _drawn(jobs)
    children = [(job, forking.start(lambda job=job: _DRAWN if _drawn([job]) else _NOTHING))
                for job in jobs[:-1]]  # fmt: skip
    last = jobs[-1]
    out = {last[0]: bool(_drawn([last]))}
    for job, pid in children:
        code = forking.exit_code(pid)
        out[job[0]] = bool(_drawn([job])) if code not in (_DRAWN, _NOTHING) else code == _DRAWN
    return [path for path, _ in jobs if out[path]]
