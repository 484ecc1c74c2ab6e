"""Regime detection, period and amplitudes of a time series. NumPy only.

All thresholds are module constants, stated here once:

* The analysis looks at the *tail*, the last :data:`TAIL_FRACTION` of the run.
* A sample *sticks* when the body is in the set-valued stick mode, or, with the
  regularization (44), when |ż| ≤ ε0: there "stick" is creep at ż ≈ ε0 m0/(2 F0 p)
  ~ 10⁻⁵ (paper notes §8), not zero.
* **rest**: every tail sample sticks.
* **steady sliding**: max ż − min ż ≤ :data:`STEADY_RTOL` · mean ż over the tail.
* **stick-slip**: oscillating, with stick samples in every tail cycle.
* **decaying / growing oscillation**: no stick, and the peak-to-trough amplitude of ż
  changes at a fitted rate below −:data:`RATE_TOL` / above +:data:`RATE_TOL` per unit τ;
  **periodic oscillation** in between (a limit cycle without sticking).
* **undetermined**: fewer than :data:`MIN_CYCLES` complete cycles in the tail.
* **off the walls**: with unilateral contact, no tail sample touches the walls: no
  friction acts and the body moves under the applied force alone (no regime of the
  frictional loop). Samples off the walls never count as sticking, and the fraction of
  the tail spent off the walls is reported (``open_fraction``) whenever it is not zero.

Cycles are found from the alternating extrema of ż (extrema whose swing is below
:data:`NOISE_FRACTION` of the tail range are merged away, which removes the creep
ripple of a regularized stick). Each cycle starts at the upward crossing of the level
midway between a minimum and the next maximum, located by linear interpolation, so
decaying and growing oscillations are timed as accurately as periodic ones. The period
is the mean spacing of those crossings.

With set-valued friction the stick flags change only at located events, and each
event is a sample (the step ends there), so stick intervals, the per-cycle stick and
slip durations and, for stick-slip, the cycle starts (the stick-to-slip instants) are
exact to the event location, not to the sampling. With the regularization the stick
interval ends are the crossings of |ż| = ε0, interpolated linearly. Extreme values are
refined by the vertex of the parabola through the extreme sample and its neighbours.
"""

from __future__ import annotations

import bisect
import itertools

import numpy as np

__all__ = [
    "MIN_CYCLES",
    "RATE_TOL",
    "STEADY_RTOL",
    "TAIL_FRACTION",
    "crossings",
    "cycle_starts",
    "diagnose",
    "stick_intervals",
]

TAIL_FRACTION = 0.4
STEADY_RTOL = 1e-3
RATE_TOL = 2e-3
MIN_CYCLES = 2
NOISE_FRACTION = 1e-4


def crossings(t: np.ndarray, y: np.ndarray, level: float) -> np.ndarray:
    """Times where y crosses ``level`` upwards, by linear interpolation."""
    s = y - level
    idx = np.nonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))[0]
    if idx.size == 0:
        return np.empty(0)
    frac = -s[idx] / (s[idx + 1] - s[idx])
    return t[idx] + frac * (t[idx + 1] - t[idx])


def _extrema(v: np.ndarray, floor: float) -> list[tuple[int, int]]:
    """Alternating extrema (index, +1 max / -1 min) with swings above ``floor``."""
    d = np.diff(v)
    sgn = np.sign(d)
    nz = np.flatnonzero(sgn)
    if nz.size == 0:
        return []
    # a zero slope takes the sign of the last nonzero one before it (the first: after it)
    last = np.maximum.accumulate(np.where(sgn != 0.0, np.arange(sgn.size), -1))
    sgn = sgn[np.where(last < 0, nz[0], last)]
    turn = np.flatnonzero(sgn[1:] != sgn[:-1]) + 1
    ext = [(int(i), 1 if sgn[i - 1] > 0 else -1) for i in turn]
    out: list[tuple[int, int]] = []
    for i, kind in ext:
        if out and out[-1][1] == kind:  # same kind twice: keep the more extreme
            if kind * v[i] > kind * v[out[-1][0]]:
                out[-1] = (i, kind)
            continue
        if out and abs(v[i] - v[out[-1][0]]) < floor:  # a ripple: drop both ends' weaker
            out.pop()
            continue
        out.append((i, kind))
    return out


def cycle_starts(t: np.ndarray, v: np.ndarray, floor: float) -> np.ndarray:
    """Start times of the cycles of v: upward mid-level crossings between min and max.

    The first upward crossing of each rise from a minimum i to the next maximum j, as
    :func:`crossings` of ``v[i : j + 1]`` locates it (the same operations, every rise at
    once).
    """
    ext = _extrema(v, floor)
    rise = [(i, j) for (i, ki), (j, kj) in itertools.pairwise(ext) if ki == -1 and kj == 1]
    if not rise:
        return np.array([])
    i0, j0 = (np.array(c, dtype=np.int64) for c in zip(*rise, strict=True))
    level = 0.5 * (v[i0] + v[j0])
    n = j0 - i0  # the sample pairs (k, k + 1) of each rise
    seg = np.repeat(np.arange(i0.size), n)
    k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + np.repeat(i0, n)
    s0, s1 = v[k] - level[seg], v[k + 1] - level[seg]
    hit = np.flatnonzero((s0 < 0.0) & (s1 >= 0.0))
    first = hit[np.r_[True, seg[hit][1:] != seg[hit][:-1]]] if hit.size else hit
    s0, s1, k = s0[first], s1[first], k[first]
    return t[k] + -s0 / (s1 - s0) * (t[k + 1] - t[k])


def stick_intervals(
    t: np.ndarray, zdot: np.ndarray, stick: np.ndarray | None = None, *, eps0: float = 1e-4
) -> list[tuple[float, float]]:
    """The stick intervals [start, end] of a run.

    With set-valued flags ``stick`` (the body's mode after each sample) an interval runs
    from its first stick sample to the first slip sample after it: both are located
    events. Without flags, sticking is |ż| ≤ eps0 and the ends are interpolated.
    """
    t = np.asarray(t, float)
    if stick is not None:
        s = np.asarray(stick, bool)
    else:
        s = np.abs(np.asarray(zdot, float)) <= eps0
        y = np.abs(np.asarray(zdot, float)) - eps0
    edges = np.flatnonzero(np.diff(s.astype(np.int8)))
    starts = edges[~s[edges]] + 1  # the first stick sample of each interval (ascending)
    if s[0]:
        starts = np.r_[0, starts]
    ends = edges[s[edges]] + 1  # the first slip sample after a stick (ascending)
    if starts.size == 0:
        return []
    k = np.searchsorted(ends, starts, side="right")  # the first end after each start
    closed = k < ends.size
    i1 = ends[np.minimum(k, ends.size - 1)] if ends.size else starts
    if stick is not None:
        a, b = t[starts], np.where(closed, t[i1], t[-1])
    else:  # the ends interpolated
        a, b = t[starts], np.full(starts.size, t[-1])
        later = starts != 0
        a[later] = _cross(t, y, starts[later] - 1)
        b[closed] = _cross(t, y, i1[closed] - 1)
    return list(zip(a.tolist(), b.tolist(), strict=True))


def _cross(t: np.ndarray, y: np.ndarray, i: np.ndarray) -> np.ndarray:
    """Zeros of the lines through (t[i], y[i]) and (t[i+1], y[i+1]), clipped to [t[i], t[i+1]]."""
    den = y[i + 1] - y[i]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(den != 0.0, -y[i] / den, 0.5)
    return t[i] + np.minimum(np.maximum(frac, 0.0), 1.0) * (t[i + 1] - t[i])


def _overlap(intervals: list[tuple[float, float]], a: float, b: float,
             bounds: tuple[list, list] | None = None) -> float:  # fmt: skip
    """Total length of the (ordered, disjoint) intervals inside [a, b].

    Only the intervals that reach into [a, b] are summed (the others add exact zeros).
    ``bounds``: the intervals' starts and ends as two lists, if already made.
    """
    if bounds is None:
        bounds = ([x for x, _ in intervals], [y for _, y in intervals])
    xs, ys = bounds
    lo = bisect.bisect_left(ys, a)  # the first interval with y >= a
    hi = bisect.bisect_left(xs, b)  # the first with x >= b
    return float(sum(max(0.0, min(b, y) - max(a, x)) for x, y in intervals[lo:hi]))


def _extreme(t: np.ndarray, y: np.ndarray, kind: int, kinks: np.ndarray | None = None) -> float:
    """max (kind = 1) or min (-1) of y, refined by a parabola at a strict interior extremum.

    No refinement next to a ``kinks`` sample (a stick/slip event, where p and θ have a
    kink): the extreme sample is then the exact extreme value.
    """
    i = int(np.argmax(kind * y))
    near_kink = kinks is not None and bool(np.any(kinks[max(i - 1, 0) : i + 2]))
    if 0 < i < y.size - 1 and not near_kink and kind * y[i - 1] < kind * y[i] > kind * y[i + 1]:
        x0, x1, x2 = t[i - 1] - t[i], 0.0, t[i + 1] - t[i]
        d0 = (y[i] - y[i - 1]) / (x1 - x0)
        d1 = (y[i + 1] - y[i]) / (x2 - x1)
        a = (d1 - d0) / (x2 - x0)
        if a != 0.0:
            b = d0 - a * (x0 + x1)  # y ≈ y[i] + b x + a x² around the sample
            xv = -b / (2.0 * a)
            if x0 <= xv <= x2:
                return float(y[i] + b * xv + a * xv * xv)
    return float(y[i])


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    if t.size < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def diagnose(
    tau: np.ndarray,
    zdot: np.ndarray,
    p: np.ndarray,
    theta_wall: np.ndarray,
    stick: np.ndarray | None = None,
    *,
    eps0: float = 1e-4,
    tail_fraction: float = TAIL_FRACTION,
    contact: np.ndarray | None = None,
) -> dict:
    """Classify the regime of a run and measure period, amplitudes and stick fractions.

    Args:
        tau: times.
        zdot: velocities.
        p: contact pressures.
        theta_wall: wall temperatures.
        stick: set-valued stick flags (None for regularized friction).
        eps0: regularization width; |ż| ≤ eps0 counts as sticking.
        tail_fraction: the part of the run analysed.
        contact: per sample, True while the plate touches the walls (None: always).

    Returns:
        A JSON-serializable dict: ``regime``, ``period``, amplitudes, ``stick_fraction``,
        per-cycle ``stick_durations``/``slip_durations``, and the thresholds used.
    """
    tau = np.asarray(tau, float)
    zdot = np.asarray(zdot, float)
    p = np.asarray(p, float)
    theta_wall = np.asarray(theta_wall, float)
    out: dict = {
        "thresholds": {
            "tail_fraction": tail_fraction,
            "stick_speed": eps0,
            "steady_rtol": STEADY_RTOL,
            "rate_tol": RATE_TOL,
            "min_cycles": MIN_CYCLES,
        }
    }
    if tau.size < 3:
        out.update(regime="undetermined", reason="fewer than 3 samples")
        return out
    t0 = tau[-1] - tail_fraction * (tau[-1] - tau[0])
    m = tau >= t0
    t, v, pp, th = tau[m], zdot[m], p[m], theta_wall[m]
    sticks = np.abs(v) <= eps0 if stick is None else np.asarray(stick, bool)[m]
    on = np.ones(tau.size, bool) if contact is None else np.asarray(contact, bool)
    if stick is None and not np.all(on):  # off the walls |zdot| <= eps0 is no sticking
        stick = (np.abs(zdot) <= eps0) & on
        sticks = stick[m]
    intervals = stick_intervals(tau, zdot, stick, eps0=eps0)
    out["tail"] = [float(t[0]), float(t[-1])]
    out["stick_fraction"] = _overlap(intervals, t[0], t[-1]) / max(t[-1] - t[0], 1e-300)
    kinks = None if stick is None else np.r_[False, sticks[1:] != sticks[:-1]]
    if not np.all(on):  # contact loss and closure are located events (kinks) too
        on_t = on[m]
        # a flag holds from its sample to the next (a sample at an event has the new one)
        open_d = float(np.sum(np.diff(t)[~on_t[:-1]]))
        out["open_fraction"] = float(open_d / max(t[-1] - t[0], 1e-300))
        ck = np.r_[False, on_t[1:] != on_t[:-1]]
        kinks = ck if kinks is None else kinks | ck
    amp = {
        "zdot_max": _extreme(t, v, 1, kinks),
        "zdot_min": _extreme(t, v, -1, kinks),
        "p_max": _extreme(t, pp, 1, kinks),
        "p_min": _extreme(t, pp, -1, kinks),
        "theta_wall_max": _extreme(t, th, 1, kinks),
        "theta_wall_min": _extreme(t, th, -1, kinks),
    }
    out["amplitudes"] = amp
    out["zdot_mean"] = _trapz(v, t) / max(t[-1] - t[0], 1e-300)
    out["p_mean"] = _trapz(pp, t) / max(t[-1] - t[0], 1e-300)
    if not np.any(on[m]):
        out.update(regime="off the walls", period=None,
                   reason="no contact in the tail: no friction, the drive alone moves the body")
        return out
    if np.all(sticks):
        out.update(regime="rest", period=None)
        return out
    vrange = v.max() - v.min()
    if vrange <= STEADY_RTOL * abs(out["zdot_mean"]):
        out.update(regime="steady sliding", period=None)
        return out
    up = cycle_starts(t, v, NOISE_FRACTION * vrange)
    out["cycle_marker"] = "zdot mid-level crossings"
    if stick is not None:  # set-valued: the located stick-to-slip instants start the cycles
        ends = np.array([b for a, b in intervals if t[0] <= b < t[-1] and b > a])
        if ends.size >= MIN_CYCLES + 1:
            up = ends
            out["cycle_marker"] = "stick-to-slip events"
    if up.size < MIN_CYCLES + 1:
        out.update(
            regime="undetermined",
            period=None,
            reason=f"{max(up.size - 1, 0)} complete cycles in the tail; run longer",
        )
        return out
    periods = np.diff(up)
    out["period"] = float(periods.mean())
    out["period_std"] = float(periods.std())
    out["cycles"] = int(periods.size)
    # per-cycle stick and slip durations, and peak-to-trough amplitudes
    bounds = ([x for x, _ in intervals], [y for _, y in intervals])
    stick_d = [_overlap(intervals, a, b, bounds) for a, b in itertools.pairwise(up.tolist())]
    lo = np.searchsorted(t, up[:-1], "left")  # the samples a <= t <= b of each cycle
    hi = np.searchsorted(t, up[1:], "right")
    if np.all(lo < hi):  # every cycle's max and min at once (the slot after hi unused)
        at = np.column_stack([lo, hi]).ravel()
        ve = np.append(v, 0.0)
        amps = np.maximum.reduceat(ve, at)[::2] - np.minimum.reduceat(ve, at)[::2]
    else:  # an empty cycle: v[lo:hi].max() raises, as it always did
        amps = np.array([float(v[a:b].max() - v[a:b].min()) for a, b in zip(lo, hi, strict=True)])
    t_mid = 0.5 * (up[:-1] + up[1:])
    stick_d = np.array(stick_d)
    out["stick_durations"] = stick_d.tolist()
    out["slip_durations"] = (periods - stick_d).tolist()
    if np.all(stick_d > 0.0):
        out["regime"] = "stick-slip"
        return out
    rate = float(np.polyfit(t_mid, np.log(np.maximum(amps, 1e-300)), 1)[0])
    out["amplitude_rate"] = rate
    if rate < -RATE_TOL:
        out["regime"] = "decaying oscillation"
    elif rate > RATE_TOL:
        out["regime"] = "growing oscillation"
    else:
        out["regime"] = "periodic oscillation"
    return out
