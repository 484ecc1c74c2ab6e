"""Regime detection, period and amplitudes of a time series. NumPy only.

All thresholds are module constants, stated here once:

* The analysis looks at the *tail*, the last :data:`TAIL_FRACTION` of the run.
* A sample *sticks* when the body is in the set-valued stick mode, or, with the
  regularization (44), when |ż| ≤ ε0: there "stick" is creep at ż ≈ ε0 m0/(2 F0 p)
  ~ 10⁻⁵ (ERRATA 8), not zero.
* **rest**: every tail sample sticks.
* **steady sliding**: max ż − min ż ≤ :data:`STEADY_RTOL` · mean ż over the tail.
* **stick-slip**: oscillating, with stick samples in every tail cycle.
* **decaying / growing oscillation**: no stick, and the peak-to-trough amplitude of ż
  changes at a fitted rate below −:data:`RATE_TOL` / above +:data:`RATE_TOL` per unit τ;
  **periodic oscillation** in between (a limit cycle without sticking).
* **undetermined**: fewer than :data:`MIN_CYCLES` complete cycles in the tail.

The period is the mean spacing of upward crossings of ż through the middle of its tail
range, located by linear interpolation between samples.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = [
    "MIN_CYCLES",
    "RATE_TOL",
    "STEADY_RTOL",
    "TAIL_FRACTION",
    "crossings",
    "diagnose",
]

TAIL_FRACTION = 0.4
STEADY_RTOL = 1e-3
RATE_TOL = 2e-3
MIN_CYCLES = 2


def crossings(t: np.ndarray, y: np.ndarray, level: float) -> np.ndarray:
    """Times where y crosses ``level`` upwards, by linear interpolation."""
    s = y - level
    idx = np.nonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))[0]
    if idx.size == 0:
        return np.empty(0)
    frac = -s[idx] / (s[idx + 1] - s[idx])
    return t[idx] + frac * (t[idx + 1] - t[idx])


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
    sticks = np.abs(v) <= eps0
    if stick is not None:
        sticks = sticks | np.asarray(stick, bool)[m]
    out["tail"] = [float(t[0]), float(t[-1])]
    out["stick_fraction"] = _trapz(sticks.astype(float), t) / max(t[-1] - t[0], 1e-300)
    amp = {
        "zdot_max": float(v.max()),
        "zdot_min": float(v.min()),
        "p_max": float(pp.max()),
        "p_min": float(pp.min()),
        "theta_wall_max": float(th.max()),
        "theta_wall_min": float(th.min()),
    }
    out["amplitudes"] = amp
    out["zdot_mean"] = _trapz(v, t) / max(t[-1] - t[0], 1e-300)
    out["p_mean"] = _trapz(pp, t) / max(t[-1] - t[0], 1e-300)
    if np.all(sticks):
        out.update(regime="rest", period=None)
        return out
    vrange = v.max() - v.min()
    if vrange <= STEADY_RTOL * abs(out["zdot_mean"]):
        out.update(regime="steady sliding", period=None)
        return out
    up = crossings(t, v, 0.5 * (v.max() + v.min()))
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
    stick_d, amps, t_mid = [], [], []
    for a, b in itertools.pairwise(up):
        c = (t >= a) & (t <= b)
        stick_d.append(_trapz(sticks[c].astype(float), t[c]))
        amps.append(float(v[c].max() - v[c].min()))
        t_mid.append(0.5 * (a + b))
    stick_d = np.array(stick_d)
    out["stick_durations"] = stick_d.tolist()
    out["slip_durations"] = (periods - stick_d).tolist()
    if np.all(stick_d > 0.0):
        out["regime"] = "stick-slip"
        return out
    amps = np.array(amps)
    rate = float(np.polyfit(np.array(t_mid), np.log(np.maximum(amps, 1e-300)), 1)[0])
    out["amplitude_rate"] = rate
    if rate < -RATE_TOL:
        out["regime"] = "decaying oscillation"
    elif rate > RATE_TOL:
        out["regime"] = "growing oscillation"
    else:
        out["regime"] = "periodic oscillation"
    return out
