"""What the run's figures show, whichever backend draws them: title, stick and open spans.

:func:`title_of` is a figure's title line; :func:`timeseries_masks` the time histories'
shading flags and :func:`spans` their τ ranges. Used by :mod:`fe_frog.output.plotting_pil`
and :mod:`fe_frog.output.plotting_mpl` alike. NumPy only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["spans", "timeseries_masks", "title_of"]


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


def spans(tau, mask) -> tuple[np.ndarray, np.ndarray]:
    """The τ ranges [start, end] of the runs of consecutive samples where ``mask`` holds."""
    s = np.asarray(mask, bool)
    tau = np.asarray(tau, float)
    if not s.any():
        return np.array([]), np.array([])
    edges = np.flatnonzero(np.diff(s.astype(int)))
    starts = [0] if s[0] else []
    starts += [i + 1 for i in edges if not s[i]]
    ends = [i for i in edges if s[i]] + ([s.size - 1] if s[-1] else [])
    return tau[starts], tau[ends]


def timeseries_masks(series: dict, summary: dict) -> tuple[np.ndarray, np.ndarray | None]:
    """The time histories' shading: (stick or creep, contact open) flags of the samples.

    Stick is the series' stick flag, or where set-valued friction gives none, creep
    (|ż| <= eps0 in contact). The contact is open (light blue) from a sample flagged
    open to the next sample: a contact loss or closure is itself a sample, so the
    shading starts and ends at the located events. None: no contact column.
    """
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
    return shade, off
