"""The run's post-processing worker forked before MPI, the MPI-free companions, the quick exit.

``fe-frog run`` forks its worker first thing (:func:`fe_frog.postprocess.fork_early`), the
error estimate's companions run on :class:`fe_frog.core.selfcomm.SelfComm` (no mpi4py), and
the console script leaves with ``os._exit`` after a run without PETSc
(:func:`fe_frog.cli.entry`). Each is a speed-up that must not change a file or hide an
error; these tests hold them to that. The cases that need a process without MPI run in a
subprocess (this one has imported mpi4py).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import VENV_BIN, run_cli

from fe_frog.config.scene import Scene
from fe_frog.core.selfcomm import SelfComm

pytestmark = pytest.mark.serial  # subprocesses and forks of their own

SMALL = {"model": "modal", "modes": 6, "dt": 0.01, "tau_end": 6.0, "fields": False,
         "plots": False, "checkpoint": False}  # fmt: skip


def _python(code: str, env: dict | None = None, timeout: float = 300) -> str:
    """Run ``code`` in a fresh interpreter without the MPI launcher's variables; its stdout."""
    base = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    full = {**base, "OMP_NUM_THREADS": "1", **(env or {})}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=timeout, env=full)  # fmt: skip
    assert res.returncode == 0, res.stderr
    return res.stdout


def test_selfcomm_collectives_are_those_of_one_rank():
    c = SelfComm()
    assert (c.rank, c.size, c.Get_rank(), c.Get_size()) == (0, 1, 0, 1)
    obj = {"a": [1.5, 2]}
    assert c.bcast(obj, root=0) is obj and c.allreduce(3.25) == 3.25
    assert c.gather(obj) == [obj] and c.allgather(7) == [7]
    assert c.barrier() is None and c.Barrier() is None
    with pytest.raises(ValueError, match="root = 1"):
        c.bcast(obj, root=1)
    assert not hasattr(c, "Allreduce")  # no real MPI behind it: a solver must fail loudly


def test_a_model_on_selfcomm_is_the_model_on_comm_self():
    """The companions' model: the same series bit for bit as on MPI.COMM_SELF."""
    from mpi4py import MPI

    from fe_frog.analysis.error_estimate import series_of
    from fe_frog.models import make_coupler

    scene = Scene.from_dict({**SMALL, "friction": "set-valued"})
    runs = []
    for comm in (SelfComm(), MPI.COMM_SELF):
        model = make_coupler(comm, scene)
        runs.append(series_of(model, scene["tau_end"]))
        model.destroy()
    a, b = runs
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_the_companions_import_no_mpi():
    out = _python(f"""
import json, sys
from fe_frog.config.scene import Scene
from fe_frog.analysis.error_estimate import run_companions
c = run_companions(Scene.from_dict({SMALL!r}))
bad = [k for k, r in c.items() if isinstance(r, dict) and "error" in r]
print(json.dumps([len(c), bad, "mpi4py" in sys.modules]))
""")
    n, bad, mpi = json.loads(out)
    assert n >= 3 and bad == [] and mpi is False


def test_the_forked_worker_replies_as_the_spawned_one():
    """Companions and stationary states from the early fork equal the spawned worker's."""
    out = _python(f"""
import json
from fe_frog.postprocess import Worker, fork_early
from fe_frog.config.scene import Scene
early = fork_early()
assert early is not None
scene = Scene.from_dict({SMALL!r})

def replies(w):
    c = {{str(k): {{q: v for q, v in r.items() if q != "seconds"}}
          for k, r in w.companions().items()}}
    s = w.stationary()
    where = w.where
    w.close()
    return c, s, where

forked = replies(Worker(scene, companions=True, early=early))
code = early.poll()
spawned = replies(Worker(scene, companions=True))
print(json.dumps({{"same": forked[:2] == spawned[:2], "where": [forked[2], spawned[2]],
                  "code": code, "n": len(forked[0]), "states": len(forked[1] or [])}}))
""")
    r = json.loads(out)
    assert r["same"] and r["code"] == 0, r
    assert r["where"] == ["worker process", "worker process"] and r["n"] >= 3 and r["states"]


def test_no_early_fork_where_it_would_be_unsafe_or_unneeded():
    """Another rank, no worker asked for, MPI already up, or a thread: no fork (None)."""
    code = """
import sys, threading
from fe_frog.postprocess import fork_early
what = sys.argv[1] if len(sys.argv) > 1 else ""
if "{what}" == "mpi":
    import mpi4py.MPI
if "{what}" == "thread":
    ev = threading.Event(); t = threading.Thread(target=ev.wait); t.start()
w = fork_early()
print(w is None)
if "{what}" == "thread":
    ev.set(); t.join()
if w is not None:
    w.stdin.close(); w.wait(5)
"""
    cases = {"rank1": ("", {"PMI_RANK": "1"}), "ompi1": ("", {"OMPI_COMM_WORLD_RANK": "3"}),
             "off": ("", {"FE_FROG_NO_WORKER": "1"}), "mpi": ("mpi", {}),
             "thread": ("thread", {}), "rank0": ("", {"PMI_RANK": "0"}),
             "serial": ("", {})}  # fmt: skip
    got = {name: _python(code.replace("{what}", what), env).strip()
           for name, (what, env) in cases.items()}  # fmt: skip
    assert got == {"rank1": "True", "ompi1": "True", "off": "True", "mpi": "True",
                   "thread": "True", "rank0": "False", "serial": "False"}  # fmt: skip


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids += [int(x) for x in (task / "children").read_text().split()]
        except OSError:
            pass
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_the_forked_worker_ends_with_a_killed_run(tmp_path):
    """SIGKILL of the run (no clean-up at all) leaves no worker behind: it reads EOF."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    cmd = [str(VENV_BIN / "fe-frog"), "run", "--out", str(tmp_path / "r"), "--no-progress",
           "--set", "tau_end=100000", "--set", "model='modal'", "--set", "dt=0.001"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    try:
        t0 = time.monotonic()
        while not (kids := _children(proc.pid)):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() - t0 < 60, "no worker started"
            time.sleep(0.02)
        time.sleep(0.5)  # the run is in its time loop
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        t0 = time.monotonic()
        while any(_alive(k) for k in kids) and time.monotonic() - t0 < 20:
            time.sleep(0.05)
        assert not any(_alive(k) for k in kids), [Path(f"/proc/{k}/cmdline") for k in kids]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_the_console_script_flushes_and_keeps_its_exit_status(tmp_path):
    """The quick exit: stdout reaches a pipe, the files are whole, 0 and 2 stay 0 and 2."""
    h5py = pytest.importorskip("h5py")
    out = tmp_path / "r"
    res = run_cli("run", "--out", str(out), "--no-progress", "--set", "tau_end=3")
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("completed: regime"), res.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timing"]["postprocess"].startswith("worker process")
    with h5py.File(out / "fields.h5", "r") as f:  # closed and complete
        times = sorted(f["Function/theta"])
    assert len(times) >= 2
    assert sorted(p.name for p in out.glob("*.png")) == ["fields.png", "phase.png",
                                                          "timeseries.png"]  # fmt: skip
    bad = run_cli("run", "--out", str(tmp_path / "bad"), "--set", "eps1=-5")
    assert bad.returncode == 2 and "eps1" in bad.stderr, bad.stderr
    assert not (tmp_path / "bad").exists()
