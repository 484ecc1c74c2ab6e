"""MPI equivalence and bit-identical restart.

In-process tests run under any communicator: under ``mpirun -n 2`` they compare the
distributed run against a COMM_SELF run on each rank. The CLI tests start their own
``mpirun -n 2`` jobs (marked serial).
"""

from __future__ import annotations

import json

from mpi4py import MPI

import numpy as np
import pytest
from conftest import run_cli

from fe_frog.config.scene import Scene
from fe_frog.engine.checkpoint import load_checkpoint, save_checkpoint
from fe_frog.models.fe.problem import FrogSlider1D
from fe_frog.output.series import load_run

SHORT = [("tau_end", 12.0), ("outputs", ["series"]), ("cells", 24)]


def _history(comm, scene):
    pb = FrogSlider1D(comm, scene)
    rows = [(i.tau, i.z, i.zdot, i.p, i.theta_wall) for i in pb.evolve()]
    events = pb.counters.events
    pb.destroy()
    return np.array(rows), events


@pytest.mark.mpi
@pytest.mark.parametrize(
    "extra",
    [[("pressure", "reaction")], [("friction", "set-valued"), ("scheme", "sdirk2"),
                                   ("adaptive", True)]],
)  # fmt: skip
def test_distributed_equals_serial(comm, extra):
    scene = Scene.default([*SHORT, *extra])
    dist, ev_d = _history(comm, scene)
    ser, ev_s = _history(MPI.COMM_SELF, scene)
    assert dist.shape == ser.shape and ev_d == ev_s  # same steps, same events
    scale = np.abs(ser).max(axis=0)
    assert np.max(np.abs(dist - ser) / scale) < 1e-8  # round-off of the parallel LU: relative 1e-8
    # every rank took the same decisions: identical histories on all ranks
    all_hist = comm.allgather(dist)
    assert all(np.array_equal(all_hist[0], h) for h in all_hist)


@pytest.mark.mpi
def test_restart_is_bit_identical(comm, shared_tmp):
    scene = Scene.default([*SHORT, ("friction", "set-valued"), ("scheme", "bdf2")])
    ck = shared_tmp / "ck.npz"
    pb = FrogSlider1D(comm, scene)
    full = []
    for info in pb.evolve():
        full.append((info.tau, info.z, info.zdot, info.p, info.theta_wall))
        if info.milestone and abs(info.tau - 6.0) < 1e-12:
            save_checkpoint(pb, ck, series_rows=len(full))
    pb.destroy()
    full = np.array(full)
    pb2 = FrogSlider1D(comm, scene)
    meta = load_checkpoint(pb2, ck)
    assert meta["tau"] == 6.0 and meta["exact_dofs"]
    rest = np.array([(i.tau, i.z, i.zdot, i.p, i.theta_wall) for i in pb2.evolve()])
    pb2.destroy()
    tail = full[full[:, 0] > 6.0 + 1e-12]
    assert rest.shape == tail.shape
    assert np.array_equal(rest, tail)


@pytest.mark.serial
def test_cli_two_ranks_equal_serial_default_scene(tmp_path):
    """`mpirun -n 2 fe-frog run` reproduces the serial default scene (tau in [0, 40])."""
    a, b = tmp_path / "serial", tmp_path / "mpi"
    r1 = run_cli("run", "--out", str(a), "--no-progress", "--set", "series_dtau=0")
    r2 = run_cli("run", "--out", str(b), "--no-progress", "--set", "series_dtau=0", np=2)
    assert r1.returncode == 0, r1.stderr
    assert r2.returncode == 0, r2.stderr
    ra, rb = load_run(a), load_run(b)
    for k in ("zdot", "p", "theta_wall", "z"):
        x, y = ra.series[k], rb.series[k]
        assert x.shape == y.shape
        assert np.max(np.abs(x - y)) / np.max(np.abs(x)) < 1e-8, k
    da, db = ra.summary["diagnostics"], rb.summary["diagnostics"]
    assert da["regime"] == db["regime"] == "stick-slip"
    assert db["period"] == pytest.approx(da["period"], rel=1e-8)
    assert rb.summary["provenance"]["mpi_size"] == 2


@pytest.mark.serial
@pytest.mark.parametrize("np_restart", [1, 2])
def test_cli_restart_into_same_directory(tmp_path, np_restart):
    """Run to tau = 5, restart to 10 in place: equals one run to 10 (CSV and fields).

    With the same rank count the fields are appended to fields.xdmf; with another the
    restart writes a new segment (a mesh partition is baked into an XDMF file).
    """
    a, b = tmp_path / "a", tmp_path / "b"
    assert run_cli("run", "--out", str(a), "--no-progress", "--set", "tau_end=5").returncode == 0
    r = run_cli("run", "--restart", str(a / "checkpoint.npz"), "--out", str(a), "--no-progress",
                "--set", "tau_end=10", np=np_restart)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert run_cli("run", "--out", str(b), "--no-progress", "--set", "tau_end=10").returncode == 0
    ra, rb = load_run(a), load_run(b)
    for k in ("tau", "zdot", "p", "theta_wall", "z"):
        assert ra.series[k].shape == rb.series[k].shape
        if np_restart == 1:  # same partition, same operations: bitwise
            assert np.array_equal(ra.series[k], rb.series[k]), k
        else:
            assert np.max(np.abs(ra.series[k] - rb.series[k])) <= 1e-9 * np.abs(rb.series[k]).max()
    tb, _, vb = rb.fields("theta")
    summary = json.loads((a / "summary.json").read_text())
    assert summary["restarted_from"].endswith("checkpoint.npz")
    ta, _, va = ra.fields("theta")
    if np_restart == 1:
        assert summary["files"]["fields"] == "fields.xdmf"
        assert np.array_equal(ta, tb) and np.max(np.abs(va - vb)) < 1e-12
    else:
        seg = summary["files"]["fields"]
        assert seg == "fields_from_tau_5.xdmf" and (a / seg).is_file()
        assert np.array_equal(ta, tb[tb <= 5.0])  # the first segment is untouched


@pytest.mark.mpi
def test_state_object_continues_a_run(comm):
    """Coupler.state() holds everything: set_state(st) replays the run bit for bit."""
    scene = Scene.default([*SHORT, ("friction", "set-valued"), ("scheme", "bdf2"),
                           ("tau_end", 8.0)])  # fmt: skip
    pb = FrogSlider1D(comm, scene)
    it = pb.evolve()
    for info in it:
        if info.milestone and abs(info.tau - 3.0) < 1e-12:
            break
    st = pb.state()
    first = np.array([(i.tau, i.z, i.zdot, i.p, i.energy_residual) for i in it])
    assert pb.tau == 8.0 and st.tau == 3.0
    pb.set_state(st)
    again = np.array([(i.tau, i.z, i.zdot, i.p, i.energy_residual) for i in pb.evolve()])
    pb.destroy()
    assert np.array_equal(first, again)
    assert st.counters.steps < pb.counters.steps  # the State held its own copy
