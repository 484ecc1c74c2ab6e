"""Figures of a run: time histories (as the paper's Figs. 6-7), phase portrait, θ(x, τ).

Two backends draw the same three PNGs, chosen by the scene key ``output.plotter``
(:func:`plotter_of`): "pillow" (the default, :mod:`fe_frog.output.plotting_pil` on
:mod:`fe_frog.output.raster`: NumPy and Pillow, no Matplotlib import, a few times faster)
and "matplotlib" (:mod:`fe_frog.output.plotting_mpl`, for publication quality). This
module imports neither backend until a figure is drawn. Matplotlib figures are drawn on
their own Agg canvas (:func:`new_figure`), never through pyplot: a user's backend (a
notebook's inline or widget backend, say) stays as it was. Rank 0 only. No DOLFINx.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fe_frog.output.figure_data import spans, timeseries_masks, title_of

__all__ = ["PLOTTERS", "decimate", "new_figure", "plot_fields", "plot_jobs", "plot_phase",
           "plot_run", "plot_timeseries", "plotter_of", "spans", "timeseries_masks",
           "title_of"]  # fmt: skip

#: the values of the scene key ``output.plotter``; the first is the default
PLOTTERS = ("pillow", "matplotlib")


def new_figure(**kwargs):
    """A Matplotlib Figure on an Agg canvas of its own (:func:`.plotting_mpl.new_figure`)."""
    from fe_frog.output.plotting_mpl import new_figure

    return new_figure(**kwargs)


def plotter_of(summary: dict, plotter: str | None = None) -> str:
    """The backend to draw with.

    ``plotter`` if given, else the summary's scene key ``output.plotter``, else "pillow".
    """
    if plotter is None:
        plotter = summary.get("scene", {}).get("output", {}).get("plotter", PLOTTERS[0])
    if plotter not in PLOTTERS:
        from fe_frog.core.parameters import ParameterError

        raise ParameterError(f"plotter = {plotter!r} is not allowed; choose one of "
                             f"{list(PLOTTERS)}")  # fmt: skip
    return plotter


def _backend(summary: dict, plotter: str | None):
    if plotter_of(summary, plotter) == "matplotlib":
        import fe_frog.output.plotting_mpl as backend
    else:
        import fe_frog.output.plotting_pil as backend
    return backend


def plot_timeseries(series: dict, summary: dict, path: Path, *, plotter=None) -> Path:
    """ż, friction and drive, p and θ(±1) against τ; stick and open contact shaded.

    Stick grey, open contact light blue (:func:`timeseries_masks`); ``plotter`` as
    :func:`plotter_of`.
    """
    return _backend(summary, plotter).plot_timeseries(series, summary, path)


def plot_phase(series: dict, summary: dict, path: Path, *, plotter=None) -> Path:
    """Phase portrait ż against p, coloured by τ, the stationary state if known.

    Beside it the tail's p against θ(±1).
    """
    return _backend(summary, plotter).plot_phase(series, summary, path)


def plot_fields(times: np.ndarray, x: np.ndarray, theta: np.ndarray, summary: dict, path,
                *, plotter=None):  # fmt: skip
    """θ(x, τ) as a space-time map, with profiles at a few times."""
    return _backend(summary, plotter).plot_fields(times, x, theta, summary, path)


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


def plot_jobs(run_dir: Path, series: dict, summary: dict, *, plotter=None,
              fields=None) -> list:  # fmt: skip
    """The PNGs of a run directory as jobs: (path, a function that draws it) each.

    ``fields``: θ(x, τ) of the run's ``fields.h5`` as (times, x, θ[time, node]), as
    :meth:`~fe_frog.output.series.Run.fields` reads it (the field writer keeps it: no
    h5py, no read); None: read from the file.
    """
    run_dir = Path(run_dir)
    plotter = plotter_of(summary, plotter)
    series = decimate(series)
    jobs = [
        (run_dir / "timeseries.png",
         lambda p: plot_timeseries(series, summary, p, plotter=plotter)),
        (run_dir / "phase.png", lambda p: plot_phase(series, summary, p, plotter=plotter)),
    ]
    if (run_dir / "fields.h5").is_file():

        def fields_png(path):
            from fe_frog.output.series import Run

            times, x, th = fields or Run(run_dir, series, summary).fields("theta")
            if times.size < 2:
                return None
            return plot_fields(times, x, th, summary, path, plotter=plotter)

        jobs.append((run_dir / "fields.png", fields_png))
    return jobs


def _drawn(jobs) -> list[Path]:
    return [path for path, draw in jobs if draw(path) is not None]


#: a forked child's exit codes: drawn, and nothing to draw (a job that returned None)
_DRAWN, _NOTHING = 0, 3


def plot_run(run_dir: Path, series: dict, summary: dict, *, fork: bool = False,
             plotter: str | None = None, fields=None) -> list[Path]:
    """All PNGs of a run directory; returns their paths.

    ``fork``: draw every figure but the last in a forked child process of its own while
    this one draws the last (POSIX; the figures are independent files, about 0.25 s of
    Matplotlib rendering each, 0.05-0.1 s with Pillow). The post-processing worker
    (:mod:`fe_frog.postprocess`) does: the run waits for its plots then, so its core is
    free. A figure whose child fails is drawn again here, so an error is raised as without
    ``fork``. ``plotter``: the backend, as :func:`plotter_of`; ``fields`` as
    :func:`plot_jobs`.
    """
    import fe_frog.output.forking as forking

    jobs = plot_jobs(run_dir, series, summary, plotter=plotter, fields=fields)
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
