"""Convergence rates from many non-nested meshes: v(h) = v* + C h^q (NumPy only).

For a non-smooth problem (a unilateral contact set that jumps as its boundary crosses node
lines) the error of a mesh quantity oscillates about a power law, and three nested levels
do not give a rate (docs/plate3d.md §5). These helpers fit a whole family of meshes:

* :func:`fit_power`: least squares on every point with v*, C and q free (variable
  projection: for each q the best v*, C are linear; q minimizes the residual).
* :func:`range_rate`: q from the range of v within bands of h (a factor 2 each): the
  oscillation's amplitude shrinks like h^q too, and a range needs no v*; then v* at that q.
* :func:`fine_limit`: v* from the finest band, with a bar from that rate.
* :func:`envelope_rate`: the slope of log|v − v*| against log h through the largest
  error of each band (the upper envelope, the peaks of the oscillation), v* given.
* :func:`fit_rows`: those bars for columns of benchmark rows.
* :func:`bootstrap`: both fits on resampled meshes (pairs drawn with replacement), with
  percentile intervals, and the leave-one-out spread of the free fit.

No DOLFINx: the benchmarks call these on their rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "PowerFit",
    "RateBars",
    "bootstrap",
    "envelope_rate",
    "fine_limit",
    "fit_power",
    "fit_rows",
    "range_rate",
    "rate_report",
]

Q_RANGE = (0.2, 5.0)


@dataclass(frozen=True)
class PowerFit:
    """The fit v(h) ≈ v_star + C h^q.

    ``rms`` is the residual's root mean square; ``at_bound`` is set when the best q is an
    end of the searched range (no interior minimum: no rate).
    """

    v_star: float
    C: float
    q: float
    rms: float
    at_bound: bool


def _check(h, v) -> tuple[np.ndarray, np.ndarray]:
    h = np.asarray(h, dtype=float)
    v = np.asarray(v, dtype=float)
    if h.shape != v.shape or h.ndim != 1:
        raise ValueError("rate_fit: h and v must be 1-D arrays of one length")
    if np.any(h <= 0.0) or not np.all(np.isfinite(v)):
        raise ValueError("rate_fit: h > 0 and finite v required")
    if np.unique(h).size < 4:
        raise ValueError("rate_fit: at least 4 distinct h are needed for v*, C and q")
    return h, v


def _lsq(h, v, q):
    """The best (v*, C) for each q of ``q`` (an array) and the residual sums of squares.

    The closed-form regression of v on x = (h/max h)^q.
    """
    q = np.atleast_1d(np.asarray(q, dtype=float))
    s = h / h.max()
    x = s[None, :] ** q[:, None]
    xm, vm = x.mean(axis=1), v.mean()
    dx = x - xm[:, None]
    sxx = np.einsum("ij,ij->i", dx, dx)
    sxv = dx @ (v - vm)
    slope = np.where(sxx > 0.0, sxv / np.where(sxx > 0.0, sxx, 1.0), 0.0)
    rss = np.maximum(np.sum((v - vm) ** 2) - slope * sxv, 0.0)
    return vm - slope * xm, slope / h.max() ** q, rss


def fit_power(h, v, q_range: tuple[float, float] = Q_RANGE) -> PowerFit:
    """Least squares of v = v* + C h^q over every point, v*, C, q free.

    q is scanned on a fine grid over ``q_range``, then refined by golden sections around
    the best grid point. ``at_bound`` is set when the minimum sits at an end of the range.
    """
    h, v = _check(h, v)
    lo, hi = q_range
    grid = np.linspace(lo, hi, 481)
    i = int(np.argmin(_lsq(h, v, grid)[2]))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    g = 0.5 * (np.sqrt(5.0) - 1.0)
    for _ in range(60):  # golden sections on (a, b)
        c, d = b - g * (b - a), a + g * (b - a)
        rc, rd = _lsq(h, v, np.array([c, d]))[2]
        if rc < rd:
            b = d
        else:
            a = c
    q = 0.5 * (a + b)
    vs, C, s = (float(a[0]) for a in _lsq(h, v, q))
    at_bound = bool(i == 0 or i == grid.size - 1)
    return PowerFit(float(vs), float(C), float(q), float(np.sqrt(s / h.size)), at_bound)


def _bins(h, per: float) -> list[np.ndarray]:
    """Indices of the meshes in each band of h, coarsest first.

    Band k holds h ∈ (max h/per^(k+1), max h/per^k]; bands with fewer than 2 meshes are
    left out.
    """
    k = np.floor(np.log(h.max() / h) / np.log(per) + 1e-9).astype(int)
    return [np.flatnonzero(k == b) for b in np.unique(k) if np.sum(k == b) >= 2]


def _slope(hb, yb) -> float:
    """The log-log slope of the positive yb against hb (NaN with fewer than 3 points)."""
    hb, yb = np.asarray(hb), np.asarray(yb)
    ok = yb > 0.0
    if np.unique(hb[ok]).size < 3:
        return float("nan")
    return float(np.polyfit(np.log(hb[ok]), np.log(yb[ok]), 1)[0])


def range_rate(h, v, per: float = 2.0) -> tuple[float, float]:
    """q from the spread of v within bands of h, and v* for that q; no v* needed for q.

    The meshes are grouped in bands of a factor ``per`` in h; in each band the range
    max v − min v (the oscillation's amplitude plus the trend across the band, both ∝ h^q
    under v = v* + h^q (C + oscillation)) is taken at the band's geometric-mean h, and q is
    the log-log slope through the bands (at least 3 with 2 meshes or more, else NaN).
    v* is the least-squares v* of v = v* + C h^q at that q.
    """
    h, v = np.asarray(h, dtype=float), np.asarray(v, dtype=float)
    bands = _bins(h, per)
    q = _slope([np.exp(np.log(h[i]).mean()) for i in bands], [np.ptp(v[i]) for i in bands])
    vs = float(_lsq(h, v, q)[0][0]) if np.isfinite(q) else float("nan")
    return q, vs


def envelope_rate(h, v, v_star: float, per: float = 2.0) -> float:
    """The slope q of the upper envelope of log|v − v*| against log h.

    The envelope: in each band of a factor ``per`` in h (as :func:`range_rate`), the
    largest |v − v*|, at the band's largest h; q is the log-log slope through the bands
    (NaN with fewer than 3).
    """
    h, v = np.asarray(h, dtype=float), np.asarray(v, dtype=float)
    e = np.abs(v - v_star)
    bands = _bins(h, per)
    return _slope([h[i][np.argmax(e[i])] for i in bands], [e[i].max() for i in bands])


def fine_limit(h, v, q: float, per: float = 2.0) -> tuple[float, float]:
    """v* from the finest band of h and a bar for it, given the band rate q.

    The midpoint of the finest band's values (as :func:`range_rate` bands them), and
    A/2 + A/(per^q − 1), A the band's range: half the band's spread plus the geometric
    tail of the ranges of the finer bands not computed (each per^−q times the last). NaN
    without a band or with q <= 0.
    """
    h, v = np.asarray(h, dtype=float), np.asarray(v, dtype=float)
    bands = _bins(h, per)
    if not bands or not np.isfinite(q) or q <= 0.0:
        return float("nan"), float("nan")
    f = v[bands[-1]]
    a = float(np.ptp(f))
    return float(0.5 * (f.max() + f.min())), 0.5 * a + a / (per**q - 1.0)


@dataclass(frozen=True)
class RateBars:
    """Three rate estimates with bars.

    ``fit``: the free fit on all meshes; ``q_range``, ``v_star_range``: :func:`range_rate`;
    ``q_env``: :func:`envelope_rate` about ``v_star_range``. The ``*_ci`` are the 2.5-97.5 %
    bootstrap percentiles of each (every estimate redone on each sample);
    ``at_bound_share`` the share of samples whose free q hit the searched range's end;
    ``q_loo``, ``v_star_loo`` the leave-one-out range of the free fit; ``v_star_fine``
    and its bar :func:`fine_limit` at ``q_range`` (no bootstrap).
    """

    fit: PowerFit
    q_range: float
    v_star_range: float
    q_env: float
    q_ci: tuple[float, float]
    v_star_ci: tuple[float, float]
    q_range_ci: tuple[float, float]
    v_star_range_ci: tuple[float, float]
    q_env_ci: tuple[float, float]
    at_bound_share: float
    q_loo: tuple[float, float]
    v_star_loo: tuple[float, float]
    samples: int
    v_star_fine: float = float("nan")
    v_star_fine_bar: float = float("nan")


def _estimates(h, v, q_range, per):
    f = fit_power(h, v, q_range)
    qr, vr = range_rate(h, v, per)
    qe = envelope_rate(h, v, vr, per) if np.isfinite(vr) else float("nan")
    return f, qr, vr, qe


def bootstrap(h, v, samples: int = 1000, seed: int = 0,
              q_range: tuple[float, float] = Q_RANGE, per: float = 2.0) -> RateBars:  # fmt: skip
    """:func:`fit_power`, :func:`range_rate`, :func:`envelope_rate` with bootstrap bars.

    Each sample draws len(h) meshes with replacement (samples with fewer than 4 distinct h
    are redrawn, at most 50 × ``samples`` draws in all: ``RateBars.samples`` is the count
    kept); the intervals are the 2.5 and 97.5 percentiles of the finite values. The
    leave-one-out range is NaN when dropping a mesh leaves fewer than 4 distinct h.
    """
    h, v = _check(h, v)
    fit, qr, vr, qe = _estimates(h, v, q_range, per)
    rng = np.random.default_rng(seed)
    est, draws = [], 0
    while len(est) < samples and draws < 50 * samples:
        draws += 1
        i = rng.integers(0, h.size, h.size)
        if np.unique(h[i]).size >= 4:
            est.append(_estimates(h[i], v[i], q_range, per))
    loo = [fit_power(np.delete(h, j), np.delete(v, j), q_range) for j in range(h.size)
           if np.unique(np.delete(h, j)).size >= 4]  # fmt: skip

    def ci(a):
        a = np.asarray(a, dtype=float)
        a = a[np.isfinite(a)]
        return (float(np.percentile(a, 2.5)), float(np.percentile(a, 97.5))) if a.size else (
            float("nan"), float("nan"))  # fmt: skip

    def span(a):
        return (float(min(a)), float(max(a))) if a else (float("nan"), float("nan"))

    return RateBars(
        fit, qr, vr, qe, ci([e[0].q for e in est]), ci([e[0].v_star for e in est]),
        ci([e[1] for e in est]), ci([e[2] for e in est]), ci([e[3] for e in est]),
        sum(e[0].at_bound for e in est) / max(len(est), 1),
        span([f.q for f in loo]), span([f.v_star for f in loo]), len(est),
        *fine_limit(h, v, qr, per),
    )  # fmt: skip


def rate_report(name: str, b: RateBars) -> dict:
    """A flat record of :class:`RateBars` for tables and JSON."""
    f = b.fit
    return {"quantity": name, "v_star": f.v_star, "C": f.C, "q": f.q, "rms": f.rms,
            "q_at_bound": f.at_bound, "q_ci_lo": b.q_ci[0], "q_ci_hi": b.q_ci[1],
            "v_star_ci_lo": b.v_star_ci[0], "v_star_ci_hi": b.v_star_ci[1],
            "q_range": b.q_range, "q_range_ci_lo": b.q_range_ci[0],
            "q_range_ci_hi": b.q_range_ci[1], "v_star_range": b.v_star_range,
            "v_star_range_ci_lo": b.v_star_range_ci[0],
            "v_star_range_ci_hi": b.v_star_range_ci[1],
            "q_env": b.q_env, "q_env_ci_lo": b.q_env_ci[0], "q_env_ci_hi": b.q_env_ci[1],
            "bound_share": b.at_bound_share, "q_loo_lo": b.q_loo[0], "q_loo_hi": b.q_loo[1],
            "v_star_loo_lo": b.v_star_loo[0], "v_star_loo_hi": b.v_star_loo[1],
            "v_star_fine": b.v_star_fine, "v_star_fine_bar": b.v_star_fine_bar,
            "samples": b.samples}  # fmt: skip


def fit_rows(rows: list[dict], h_key: str, keys: list[str], samples: int = 1000,
             seed: int = 0, per: float | None = None) -> list[dict]:  # fmt: skip
    """:func:`rate_report` of :func:`bootstrap` for each ``keys`` column of ``rows``.

    Against ``rows[i][h_key]``; rows with a non-finite value are left out, a column with
    fewer than 4 distinct h gets no record. The bands of :func:`range_rate` span a factor
    ``per`` in h; by default min(2, (max h/min h)^(1/4)), so that there are about 4.
    """
    out = []
    for key in keys:
        pts = [
            (r[h_key], r[key])
            for r in rows
            if np.isfinite(r.get(key, np.nan)) and np.isfinite(r.get(h_key, np.nan))
        ]
        if len({h for h, _ in pts}) < 4:
            continue
        h, v = (np.array(a, dtype=float) for a in zip(*pts, strict=True))
        band = per if per is not None else min(2.0, (h.max() / h.min()) ** 0.25)
        rec = rate_report(key, bootstrap(h, v, samples, seed, per=band))
        out.append(rec | {"meshes": len(pts), "per": band})
    return out
