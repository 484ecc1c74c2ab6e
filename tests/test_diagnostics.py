"""Regime detection on synthetic signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from fe_frog.analysis.diagnostics import RATE_TOL, crossings, diagnose

TAU = np.linspace(0.0, 60.0, 24001)


def test_crossings_interpolate():
    t = np.linspace(0, 10, 101)
    up = crossings(t, np.sin(2 * np.pi * t / 2.5), 0.0)
    assert np.allclose(np.diff(up), 2.5, atol=1e-3)


def test_steady_sliding():
    v = 27.8 + 5.0 * np.exp(-TAU) * np.cos(3 * TAU)
    d = diagnose(TAU, v, 2.45 + 0 * v, 2.45 + 0 * v)
    assert d["regime"] == "steady sliding"


def test_rest_is_creep():
    v = 5e-5 * (1 + 0.1 * np.sin(TAU))  # regularized "stick" creeps at ~1e-5 (paper notes §8)
    assert diagnose(TAU, v, 1 + 0 * v, 1 + 0 * v, eps0=1e-4)["regime"] == "rest"


@pytest.mark.parametrize(("rate", "regime"), [(-0.118, "decaying oscillation"),
                                              (0.14, "growing oscillation"),
                                              (0.0, "periodic oscillation")])
def test_oscillations(rate, regime):
    v = 27.8 + 5.0 * np.exp(rate * TAU) * np.sin(1.06 * TAU)
    d = diagnose(TAU, v, 2.45 + 0 * v, 2.45 + 0 * v)
    assert d["regime"] == regime
    assert d["period"] == pytest.approx(2 * np.pi / 1.06, rel=1e-3)
    if rate:
        assert d["amplitude_rate"] == pytest.approx(rate, rel=0.05)
    else:
        assert abs(d["amplitude_rate"]) < RATE_TOL


def test_stick_slip_durations():
    T, stick = 4.5, 1.5
    phase = np.mod(TAU, T)
    v = np.where(phase < stick, 2e-5, 50 * np.sin(np.pi * (phase - stick) / (T - stick)))
    d = diagnose(TAU, v, 2 + 0 * v, 2 + 0 * v, eps0=1e-4)
    assert d["regime"] == "stick-slip"
    assert d["period"] == pytest.approx(T, rel=1e-3)
    assert np.allclose(d["stick_durations"], stick, atol=0.01)
    assert np.allclose(d["slip_durations"], T - stick, atol=0.01)


def test_too_short_is_undetermined():
    t = np.linspace(0, 3, 301)
    assert diagnose(t, np.sin(t), t, t)["regime"] == "undetermined"


# --------------------------------------------------------------------------- the helpers
def _stick_intervals_by_definition(t, zdot, stick, eps0):
    """stick_intervals as its docstring defines it, one interval at a time."""
    s = np.asarray(stick, bool) if stick is not None else np.abs(zdot) <= eps0
    y = np.abs(zdot) - eps0
    out, i = [], 0
    while i < s.size:
        if not s[i]:
            i += 1
            continue
        i0, i1 = i, i + 1
        while i1 < s.size and s[i1]:
            i1 += 1
        end = None if i1 == s.size else i1
        if stick is not None:
            a, b = t[i0], t[end] if end is not None else t[-1]
        else:

            def cross(k):
                den = y[k + 1] - y[k]
                frac = -y[k] / den if den != 0.0 else 0.5
                return t[k] + min(max(frac, 0.0), 1.0) * (t[k + 1] - t[k])

            a = t[i0] if i0 == 0 else cross(i0 - 1)
            b = cross(end - 1) if end is not None else t[-1]
        out.append((float(a), float(b)))
        i = i1
    return out


@pytest.mark.parametrize("flags", [False, True])
def test_stick_intervals_and_overlaps_are_their_definitions(flags):
    """The bisection and the vectorized ends give the one-at-a-time numbers exactly."""
    from fe_frog.analysis.diagnostics import _overlap, stick_intervals

    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.01, 0.02, 4000))
    zdot = np.where(rng.uniform(size=t.size) < 0.3, 0.0, 1.0) * rng.uniform(0, 2, t.size)
    zdot[:3] = 0.0  # a stick from the first sample
    stick = zdot == 0.0 if flags else None
    got = stick_intervals(t, zdot, stick, eps0=1e-4)
    assert got == _stick_intervals_by_definition(t, zdot, stick, 1e-4)
    assert len(got) > 100
    for a, b in rng.uniform(t[0], t[-1], (200, 2)):
        a, b = min(a, b), max(a, b)
        direct = float(sum(max(0.0, min(b, y) - max(a, x)) for x, y in got))
        assert _overlap(got, a, b) == direct


def test_cycle_starts_are_the_first_crossing_of_each_rise():
    """Every rise at once gives what crossings() of each rise gives, exactly; flat stretches
    (zero slopes, as a set-valued stick makes) take the sign of the slope before them."""
    import itertools

    from fe_frog.analysis.diagnostics import _extrema, cycle_starts

    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.005, 0.015, 6000))
    v = np.maximum(np.sin(1.3 * t) + 0.01 * rng.standard_normal(t.size), 0.2)  # plateaus
    v[:40] = 0.2  # a flat start
    floor = 1e-4 * (v.max() - v.min())
    ext = _extrema(v, floor)
    d = np.diff(v)
    sgn = np.sign(d)
    nz = np.flatnonzero(sgn)
    filled = sgn[nz[np.searchsorted(nz, np.arange(sgn.size), side="right").clip(1) - 1]]
    turn = np.flatnonzero(filled[1:] != filled[:-1]) + 1
    assert {i for i, _ in ext} <= set(turn.tolist())
    expect = []
    for (i, ki), (j, kj) in itertools.pairwise(ext):
        if ki == -1 and kj == 1:
            seg = crossings(t[i : j + 1], v[i : j + 1], 0.5 * (v[i] + v[j]))
            if seg.size:
                expect.append(seg[0])
    assert len(expect) > 50
    assert cycle_starts(t, v, floor).tolist() == expect
