"""Adaptive SDIRK2 stepping (docs/theory.md §6): the tolerance controls the accuracy,
milestones are hit exactly, steps shrink at switching events and grow in smooth phases,
operators are cached per dt level (no form is compiled while adapting), and the summary
reports steps, rejections and events.

Scene: the paper's case 4 with set-valued friction on 16 cells. In-process runs only,
so the module runs serially and under mpirun -n 2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fe_frog.analysis.diagnostics import diagnose
from fe_frog.config.scene import Scene
from fe_frog.engine.timestepping import SDIRK2
from fe_frog.fem import linalg
from fe_frog.models.fe.problem import FrogSlider1D

BASE = [("outputs", ["series"]), ("fields", False), ("plots", False), ("checkpoint", False),
        ("cells", 16), ("friction", "set-valued"), ("scheme", "sdirk2"), ("adaptive", True)]


def _infos(comm, extra, per_step=None):
    pb = FrogSlider1D(comm, Scene.default([*BASE, *extra]))
    infos = []
    for info in pb.evolve():
        infos.append(info)
        if per_step is not None:
            per_step(pb, info)
    return pb, infos


def _arr(infos, key):
    return np.array([getattr(i, key) for i in infos], dtype=float)


def test_tolerance_controls_the_accuracy(comm):
    """The cycle's period and amplitudes converge at order 1 in rtol.

    The controller keeps the embedded (order 1) local error at the tolerance, so
    dt ~ rtol^(1/2) and the order-2 solution's error ~ dt^2 ~ rtol. Measured slopes of
    the successive differences: 1.07 (period), 1.0-1.2 (amplitudes).
    """
    rtols = np.array([1e-3, 1e-4, 1e-5])
    q = []
    for rtol in rtols:
        pb, infos = _infos(comm, [("tau_end", 18.0), ("rtol", rtol), ("atol", 1e-2 * rtol)])
        pb.destroy()
        d = diagnose(_arr(infos, "tau"), _arr(infos, "zdot"), _arr(infos, "p"),
                     _arr(infos, "theta_wall"), _arr(infos, "stick").astype(bool),
                     tail_fraction=15.0 / 18.0)  # fmt: skip
        assert d["regime"] == "stick-slip"
        q.append([d["period"], d["amplitudes"]["zdot_max"], d["amplitudes"]["p_max"]])
    diffs = np.abs(np.diff(np.array(q), axis=0))
    slopes = np.log10(diffs[0] / diffs[1])  # per decade of rtol
    assert slopes[0] == pytest.approx(1.0, abs=0.25), slopes
    assert np.all(slopes > 0.75), slopes
    # and the error is of the size of the tolerance: |ΔT| / T within a decade of rtol
    assert 0.01 * rtols[1] < diffs[1, 0] / q[-1][0] < 10 * rtols[1]


def test_milestones_are_hit_exactly(comm):
    """Every k * output_dtau is an accepted time level, bit for bit."""
    pb, infos = _infos(comm, [("tau_end", 9.0), ("output_dtau", 0.3)])
    pb.destroy()
    marks = [i.tau for i in infos if i.milestone]
    expect = [min(k * 0.3, 9.0) for k in range(1, 31)]
    assert marks == expect
    assert infos[-1].tau == 9.0


def test_steps_shrink_at_events_and_grow_in_smooth_phases(comm):
    """dt drops by orders of magnitude at each switch and grows back in the stick phase."""
    pb, infos = _infos(comm, [("tau_end", 9.0)])
    pb.destroy()
    tau, dt = _arr(infos, "tau"), _arr(infos, "dt")
    ev = [k for k, i in enumerate(infos) if i.event]
    assert [infos[k].event for k in ev] == ["slip-to-stop", "stick-to-slip"] * 2
    for a, b in zip(ev[0::2], ev[1::2], strict=True):  # stick phases [a, b]
        stick_max = dt[a + 1 : b].max()
        near_stop = dt[max(a - 3, 0) : a + 2].min()  # the steps that land on the stop
        after_start = dt[b + 1 : b + 4].max()  # the first slip steps
        # measured: stop 3.7e-5, stick up to 2.6e-2, slip start 4.1e-4
        assert stick_max > 100 * near_stop
        assert stick_max > 10 * after_start
        # growth inside the smooth stick phase: the largest step comes well after the stop
        assert tau[a + 1 + int(np.argmax(dt[a + 1 : b]))] > tau[a] + 0.1


def test_adapting_compiles_nothing_and_factorizes_each_level_once(comm, monkeypatch):
    """After set-up, no form is compiled; each dt level is factorized at most once.

    Factorizations beyond the ladder levels are one-off step lengths only: event
    location trials, the located event steps and steps shortened to hit a milestone.
    """
    import dolfinx.fem
    import dolfinx.jit

    pb = FrogSlider1D(comm, Scene.default([*BASE, ("tau_end", 9.0)]))
    compiled = []
    real_jit, real_form = dolfinx.jit.ffcx_jit, dolfinx.fem.form
    monkeypatch.setattr(dolfinx.jit, "ffcx_jit", lambda *a, **k: compiled.append("jit")
                        or real_jit(*a, **k))  # fmt: skip
    monkeypatch.setattr(dolfinx.fem, "form", lambda *a, **k: compiled.append("form")
                        or real_form(*a, **k))  # fmt: skip
    builds = []
    real_call = linalg.OperatorCache.__call__

    def call(self, c, *, keep=True):
        n = self.builds
        out = real_call(self, c, keep=keep)
        if self is pb.heat._ops and self.builds > n:
            builds.append((c, keep))
        return out

    monkeypatch.setattr(linalg.OperatorCache, "__call__", call)
    infos = list(pb.evolve())
    c = pb.counters
    assert compiled == []
    kept = [cc for cc, keep in builds if keep]
    assert len(kept) == len(set(kept))  # no level factorized twice (the LRU holds them)
    levels = pb.controller
    for cc in kept:  # kept operators are ladder levels dt_max 2^(-k/4)
        k = -levels.per_octave * math.log2(cc / SDIRK2.gamma / levels.dt_max)
        assert abs(k - round(k)) < 1e-9
    n_milestones = sum(i.milestone for i in infos)
    assert len(builds) == pb.operators_built()
    assert len(builds) - len(kept) <= c.event_trials + c.events + n_milestones + c.rejected
    # the negative control: the counter does see a compilation
    import ufl

    dolfinx.fem.form(ufl.TestFunction(pb.V) * ufl.dx)
    assert compiled
    pb.destroy()


def test_error_estimate_is_second_order_in_dt(comm):
    """The embedded estimate (Shampine-filtered) of a smooth slip step scales as dt^2."""
    pb = FrogSlider1D(comm, Scene.default([*BASE, ("adaptive", False), ("dt", 1e-3),
                                           ("tau_end", 1.0)]))  # fmt: skip
    for _ in pb.evolve():  # τ = 1: mid-slip, smooth
        pass
    assert not pb.mode == 0 and pb.now.zd > 1.0
    pb.adaptive = True
    dts = np.array([2e-3, 1e-3, 5e-4, 2.5e-4])
    errs = [pb._error_norm(pb._trial(dt, pb.mode, keep=False), dt, keep=False) for dt in dts]
    pb.destroy()
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.15)


@pytest.mark.mpi
def test_summary_reports_steps_rejections_events(comm, shared_tmp):
    """run_scene's summary counts what the run did (CSV with a row per step)."""
    from fe_frog.output.series import load_run
    from fe_frog.run import run_scene

    out = shared_tmp / "adaptive"
    scene = Scene.default([*BASE, ("tau_end", 9.0), ("series_dtau", 0.0)])
    summary = run_scene(comm, scene, out, progress=False)
    st = summary["stepping"]
    assert summary["status"] == "completed"
    assert st["adaptive"] is True and st["scheme"] == "sdirk2"
    if comm.rank == 0:
        run = load_run(out)
        stick = run.series["stick"]
        assert st["steps"] == stick.size - 1  # one row per accepted step, plus τ = 0
        flips = int(np.count_nonzero(np.diff(stick)))
        assert st["events"] == flips == st["stick_to_slip"] + st["slip_to_stick"] == 4
    # the first trial, dt = 2e-3 on the Robin jump at τ = 0, is rejected (measured 16)
    assert st["rejected"] >= 1 and st["event_trials"] >= st["events"]
    assert st["operators_built"] >= 1
