"""Interruption: SIGINT leaves valid, flushed files and a checkpoint up
to the last output step, exits 130, and ``--restart`` continues to the uninterrupted
result. Serially and under ``mpirun -n 2`` (hydra forwards SIGINT to every rank; the
ranks agree on the flag, so none is left waiting). Spawns processes: marked serial.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import VENV_BIN, run_cli

from fe_frog.core.parameters import ParameterError
from fe_frog.engine.checkpoint import read_checkpoint
from fe_frog.output.series import SERIES_COLUMNS, load_run

pytestmark = pytest.mark.serial

SCENE = ["--set", "cells=16", "--set", "output_dtau=0.5", "--set", 'friction="set-valued"',
         "--set", 'scheme="sdirk2"', "--set", "adaptive=true", "--set", "plots=false"]  # fmt: skip


def _env():
    base = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    return {**base, "OMP_NUM_THREADS": "1"}


def _checkpoint_tau(path):
    try:
        return read_checkpoint(path)["tau"]
    except (ParameterError, OSError, KeyError):
        return -1.0


def _interrupt(out, np_, after_tau=3.0, timeout=120.0):
    """Start a long run, SIGINT it once its checkpoint passed ``after_tau``."""
    exe = [str(VENV_BIN / "fe-frog")]
    if np_ > 1:
        exe = [str(VENV_BIN / "mpirun"), "-n", str(np_), *exe]
    cmd = [*exe, "run", "--out", str(out), "--no-progress", "--set", "tau_end=1000", *SCENE]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env())  # fmt: skip
    t0 = time.monotonic()
    try:
        while _checkpoint_tau(out / "checkpoint.npz") < after_tau:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() - t0 < timeout, "no checkpoint in time"
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)  # no hang: every rank stops
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, stdout, stderr


@pytest.mark.parametrize("np_", [1, 2])
def test_sigint_leaves_valid_files_and_restart_continues(tmp_path, np_):
    h5py = pytest.importorskip("h5py")
    out = tmp_path / "run"
    code, _, stderr = _interrupt(out, np_)
    assert code == 130, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["message"].startswith("SIGINT")
    assert not list(out.glob("*.tmp*"))  # no half-written temporary left behind
    # the CSV: complete rows only, every value parses and is finite, τ increasing
    with (out / "timeseries.csv").open(newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == [name for name, _ in SERIES_COLUMNS]
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    assert data.shape[1] == len(SERIES_COLUMNS) and np.all(np.isfinite(data))
    assert np.all(np.diff(data[:, 0]) > 0)
    # the checkpoint: the last output step, with the rows written up to it
    ck = read_checkpoint(out / "checkpoint.npz")
    tau_ck = ck["tau"]
    assert math.isclose(tau_ck / 0.5, round(tau_ck / 0.5), abs_tol=1e-9) and tau_ck >= 3.0
    assert tau_ck <= data[-1, 0] and ck["series_rows"] <= data.shape[0]
    assert data[ck["series_rows"] - 1, 0] == tau_ck
    # the fields: XDMF parses, the HDF5 heavy data is readable and finite, last time = ck
    times = sorted({float(t.get("Value")) for t in ET.parse(out / "fields.xdmf").iter("Time")})
    assert times[0] == 0.0 and times[-1] == pytest.approx(tau_ck, abs=1e-12)
    with h5py.File(out / "fields.h5", "r") as f:
        steps = f["Function/theta"]
        assert len(steps) == len(times)
        assert all(np.all(np.isfinite(steps[k][()])) for k in steps)
    # restart into the same directory, to a new end time: equals one run to that time
    tau_end = tau_ck + 2.0
    r = run_cli("run", "--restart", str(out / "checkpoint.npz"), "--out", str(out),
                "--no-progress", "--set", f"tau_end={tau_end}", np=np_, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    ref = tmp_path / "ref"
    r = run_cli("run", "--out", str(ref), "--no-progress", "--set", f"tau_end={tau_end}",
                *SCENE, np=np_, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    a, b = load_run(out), load_run(ref)
    assert a.summary["status"] == "completed" and a.summary["restarted_from"]
    for k in ("tau", "z", "zdot", "p", "theta_wall", "stick", "energy_residual"):
        assert a.series[k].shape == b.series[k].shape, k
        assert np.array_equal(a.series[k], b.series[k]), k  # same ranks: bit for bit
    assert a.summary["stepping"]["steps"] == b.summary["stepping"]["steps"]
    assert a.summary["stepping"]["events"] == b.summary["stepping"]["events"]
    ta, _, va = a.fields("theta")
    tb, _, vb = b.fields("theta")
    assert np.array_equal(ta, tb) and np.array_equal(va, vb)


def test_interrupt_right_after_start_leaves_a_restartable_checkpoint(tmp_path):
    """The τ = 0 output step has a checkpoint too: an interrupt at once is restartable."""
    out = tmp_path / "run"
    code, _, stderr = _interrupt(out, 1, after_tau=0.0)
    assert code == 130, stderr
    r = run_cli("run", "--restart", str(out / "checkpoint.npz"), "--out", str(out),
                "--no-progress", "--set", "tau_end=1", timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"


# ------------------------------------------------------------ an error on one rank only
_ONE_RANK_FAILS = """
import sys
from mpi4py import MPI
import fe_frog.run as run
from fe_frog.config.scene import Scene

make_model = run.make_model

def failing_on_rank_1(comm, scene):
    model = make_model(comm, scene)
    if comm.rank == 1:
        raise RuntimeError("injected failure on rank 1")
    return model  # rank 0 goes on into the collectives of the run

run.make_model = failing_on_rank_1
run.run_scene(MPI.COMM_WORLD, Scene.default([("tau_end", 1.0)]), sys.argv[1], progress=False)
print("not reached")
"""


def test_an_error_on_one_rank_ends_the_job_instead_of_hanging(tmp_path):
    """run_scene (the Python API, as used by the demos) under mpirun -n 2: rank 1 raises
    while rank 0 is in a collective; the job ends with the error instead of hanging."""
    import sys

    script = tmp_path / "one_rank_fails.py"
    script.write_text(_ONE_RANK_FAILS)
    cmd = [str(VENV_BIN / "mpirun"), "-n", "2", sys.executable, str(script), str(tmp_path / "o")]
    t0 = time.perf_counter()
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=_env())
    except subprocess.TimeoutExpired:
        pytest.fail("a failure on one rank left the other rank waiting (hang)")
    assert res.returncode != 0
    assert "injected failure on rank 1" in res.stderr
    assert "rank 1 of 2 failed; aborting the job" in res.stderr
    assert "not reached" not in res.stdout
    assert time.perf_counter() - t0 < 120


def test_checkpoints_are_written_when_due_and_the_pending_one_at_close(tmp_path):
    """A checkpoint not yet due is kept, and close() writes it: the last one taken wins."""
    from mpi4py import MPI

    from fe_frog.config.scene import Scene
    from fe_frog.engine.checkpoint import Checkpoints
    from fe_frog.models import make_coupler

    scene = Scene.default([("model", "modal"), ("tau_end", 2.0), ("output_dtau", 0.5)])
    model = make_coupler(MPI.COMM_SELF, scene)
    path = tmp_path / "checkpoint.npz"
    ck = Checkpoints(path)
    ck.EVERY_S = math.inf  # nothing is due after the first write
    ck.save(model, series_rows=1)
    assert ck.writes == 1 and read_checkpoint(path)["tau"] == 0.0
    taus = []
    for info in model.evolve():
        if info.milestone:
            taus.append(info.tau)
            ck.save(model, series_rows=len(taus) + 1)
    assert len(taus) == 4 and ck.writes == 1 and read_checkpoint(path)["tau"] == 0.0
    ck.close()
    meta = read_checkpoint(path)
    assert ck.writes == 2 and meta["tau"] == taus[-1] == 2.0 and meta["series_rows"] == 5
    ck.close()  # nothing pending: no write
    assert ck.writes == 2
