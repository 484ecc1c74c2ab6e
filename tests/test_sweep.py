"""Sweeps: validation, results equal to single runs, continuation, failures, resume, MPI."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import ROOT, VENV_BIN

from fe_frog.core.parameters import ParameterError
from fe_frog.studies.sweep import load_sweep, read_table, run_sweep, sweep_from_dict

# The cheap, validated model of the sweeps: modal M = 16 (its period at eps1 = 800 is
# checked against the converged one below); dt = 5e-3 keeps the points fast.
FAST = {"dt": 5e-3}

#: Columns that describe where and when a point ran, not what it computed.
RUN_COLUMNS = ("wall_s", "group")


def _spec(**sweep):
    sweep.setdefault("model", "modal")
    sweep.setdefault("set", dict(FAST))
    return sweep_from_dict({"sweep": sweep}, source="test")


def _results(rows):
    return [{k: v for k, v in r.items() if k not in RUN_COLUMNS} for r in rows]


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "sweep, message",
    [
        ({"grid": {"eps1": [400.0]}, "bogus": 1}, "unknown key(s) ['bogus']"),
        ({"grid": {"epsl": [400.0]}}, "unknown scene key 'epsl'"),
        ({"grid": {"eps1": [400.0, -1.0]}}, "point p0001 (eps1=-1.0): eps1 = -1"),
        ({"grid": {"eps1": []}}, "[sweep.grid] eps1: must be a non-empty list"),
        ({"grid": {"eps1": [400.0]}, "points": [{"eps1": 1.0}]}, "exactly one of"),
        ({"grid": {"eps1": [400.0]}, "initial": "continue"}, "along"),
        ({"grid": {"eps1": [400.0]}, "initial": "restart"}, "initial: 'restart'"),
        ({"grid": {"eps1": [400.0]}, "along": "eps1"}, "along: only applies"),
        ({"grid": {"eps1": [400.0]}, "format": "xlsx"}, "format: 'xlsx'"),
        ({"grid": {"eps1": [400.0]}, "settle": {"chunk": -1.0}}, "settle.chunk"),
        ({"grid": {"eps1": [400.0]}, "settle": {"chunks": 1.0}}, "unknown ['chunks']"),
        ({"grid": {"eps1": [400.0]}, "group_size": 0}, "group_size"),
        ({"grid": {"eps1": [400.0]}, "set": {"eps1": 1.0}}, "is also in [sweep.set]"),
        ({"points": [{"eps1": 400.0, "chain": "a"}]}, "chain: needs initial = 'continue'"),
        (
            {"initial": "continue", "points": [{"eps1": 400.0, "cells": 8},
                                               {"eps1": 500.0, "cells": 16}]},
            "chain 'main': point p0001 changes cells",
        ),
        ({"grid": {"model": ["modal"]}, "model": "fe"}, "the model is also given"),
    ],
)
def test_bad_sweeps_are_rejected_naming_the_key(sweep, message):
    if "model" not in sweep and "model" not in sweep.get("grid", {}):
        sweep = {"model": "modal", **sweep}
    with pytest.raises(ParameterError) as exc:
        sweep_from_dict({"sweep": sweep}, source="test")
    assert message in str(exc.value)


def test_sweep_file_needs_one_table(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[scene]\neps1 = 1\n")
    with pytest.raises(ParameterError, match="one table"):
        load_sweep(f)


def test_grid_order_ids_and_chains():
    spec = _spec(initial="continue", along="eps1", directions=["forward", "backward"],
                 grid={"Bi": [4.0, 5.0], "eps1": [400.0, 500.0, 600.0]})  # fmt: skip
    assert [p.id for p in spec.points] == [f"p{i:04d}" for i in range(12)]
    assert spec.names == ["eps1", "Bi"]
    assert len(spec.chains) == 4  # 2 directions x 2 Bi
    fwd = spec.chains["eps1:forward|Bi=4.0"]
    assert [spec.point(i).params["eps1"] for i in fwd] == [400.0, 500.0, 600.0]
    bwd = spec.chains["eps1:backward|Bi=5.0"]
    assert [spec.point(i).params["eps1"] for i in bwd] == [600.0, 500.0, 400.0]
    assert [spec.point(i).prev for i in bwd] == [None, bwd[0], bwd[1]]
    # every point writes only series: the planner may pick a reduced model
    assert all(p.scene["outputs"] == ["series"] and not p.scene["fields"] for p in spec.points)


def test_model_defaults_to_the_planner():
    """Without a model anywhere, points use the planner (its error models ship with the
    package, fe_frog/analysis/data/error_models.json)."""
    data = {"sweep": {"tau_end": 10.0, "grid": {"eps1": [800.0]}}}
    spec = sweep_from_dict(data)
    pt = spec.points[0]
    assert pt.planned is not None
    assert pt.scene["model"] == pt.planned["model"] != "auto"


# --------------------------------------------------------------------------- results
@pytest.mark.mpi
def test_point_equals_a_single_run(comm, shared_tmp):
    """A sweep point from rest gives the diagnostics of `fe-frog run` of its scene, exactly."""
    from mpi4py import MPI

    from fe_frog.run import run_scene

    spec = _spec(tau_end=40.0, grid={"eps1": [400.0, 800.0]})
    res = run_sweep(comm, spec, shared_tmp / "sw", progress=False)
    assert res["completed"] == 2 and res["computed_now"] == 2
    if comm.rank == 0:
        rows = {r["eps1"]: r for r in read_table(res["table"])}
        assert rows[800.0]["regime"] == "stick-slip"
        pt = spec.points[1]
        d = run_scene(MPI.COMM_SELF, pt.scene, shared_tmp / "run", progress=False)["diagnostics"]
        r = rows[800.0]
        assert r["period"] == d["period"]
        assert r["zdot_max"] == d["amplitudes"]["zdot_max"]
        assert r["p_min"] == d["amplitudes"]["p_min"]
        assert r["stick_fraction"] == d["stick_fraction"]
        assert r["model"] == "modal" and r["modes"] == 16
        # the converged stick-slip period at eps1 = 800 (Robin modes extrapolated to dt -> 0,
        # studies.converged_cycle): 16 modes at dt = 5e-3 are measured 1.4e-5 below it
        from fe_frog.studies.verification import converged_cycle

        assert r["period"] == pytest.approx(converged_cycle(800.0)["period"], rel=1e-4)
        assert rows[400.0]["regime"] != "stick-slip"


@pytest.mark.mpi
def test_continuation_equals_a_restart(comm, shared_tmp):
    """A continued point = `fe-frog run --restart` from its predecessor's checkpoint."""
    from mpi4py import MPI

    from fe_frog.run import run_scene

    spec = _spec(initial="continue", tau_end=40.0,
                 points=[{"eps1": 800.0}, {"eps1": 750.0}, {"eps1": 700.0}])  # fmt: skip
    res = run_sweep(comm, spec, shared_tmp / "sw", progress=False)
    assert res["completed"] == 3
    if comm.rank == 0:
        rows = read_table(res["table"])
        assert [r["initial"] for r in rows] == ["rest", "continue", "continue"]
        assert [r["from"] for r in rows] == [None, "p0000", "p0001"]
        assert rows[1]["tau_start"] == rows[0]["tau_end"] == 40.0
        assert rows[2]["tau_end"] == pytest.approx(120.0)
        pts = shared_tmp / "sw" / "points"
        assert not (pts / "p0002.npz").exists()  # the last point has no successor
        sc = spec.points[2].scene.replace(tau_end=rows[2]["tau_end"])
        d = run_scene(MPI.COMM_SELF, sc, shared_tmp / "re", restart=pts / "p0001.npz",
                      progress=False)["diagnostics"]  # fmt: skip
        assert rows[2]["zdot_max"] == d["amplitudes"]["zdot_max"]
        assert rows[2]["p_max"] == d["amplitudes"]["p_max"]
        assert rows[2]["period"] == d["period"]
        assert rows[2]["regime"] == d["regime"] == "stick-slip"


@pytest.mark.mpi
def test_failing_point_is_recorded_and_the_sweep_carries_on(comm, shared_tmp):
    # p0001 asks for steps below dt_min: RunStopped("dt-underflow"), raised on every rank
    bad = {"adaptive": True, "scheme": "sdirk2", "rtol": 1e-12, "atol": 1e-14, "dt_min": 1e-3}
    spec = _spec(initial="continue", tau_end=5.0, points=[
        {"eps1": 800.0, "chain": "a"}, {"eps1": 700.0, "chain": "a"},
        {"eps1": 800.0, "chain": "b", **bad}, {"eps1": 700.0, "chain": "b", **bad},
    ])  # fmt: skip
    res = run_sweep(comm, spec, shared_tmp / "sw", progress=False)
    assert (res["completed"], res["failed"], res["missing"]) == (2, 2, 0)
    if comm.rank == 0:
        rows = read_table(res["table"])
        assert [r["status"] for r in rows] == ["completed", "completed", "failed", "failed"]
        assert "dt-underflow" in rows[2]["error"]
        assert rows[3]["error"] == "not run: predecessor p0002 failed"
    # failed points are not retried by a plain resume, and are with retry_failed
    again = run_sweep(comm, spec, shared_tmp / "sw", resume=True, progress=False)
    assert again["computed_now"] == 0
    retry = run_sweep(comm, spec, shared_tmp / "sw", resume=True, retry_failed=True,
                      progress=False)  # fmt: skip
    assert retry["computed_now"] == 2 and retry["failed"] == 2


@pytest.mark.mpi
def test_resume_computes_only_missing_points(comm, shared_tmp):
    spec = _spec(initial="continue", tau_end=4.0, points=[
        {"eps1": 800.0, "chain": "c"}, {"eps1": 700.0, "chain": "c"},
        {"eps1": 600.0, "chain": "c"}, {"eps1": 500.0}, {"eps1": 400.0},
    ])  # fmt: skip
    out = shared_tmp / "sw"
    first = run_sweep(comm, spec, out, progress=False)
    pts = out / "points"
    if comm.rank == 0:
        table1 = read_table(first["table"])
        before = {p.name: p.read_bytes() for p in pts.glob("*.json")}
        # as if killed: the chain's last two points and one independent point are missing
        for pid in ("p0001", "p0002", "p0004"):
            (pts / f"{pid}.json").unlink()
    comm.barrier()
    res = run_sweep(comm, spec, out, resume=True, progress=False)
    assert res["computed_now"] == 3 and res["completed"] == 5
    if comm.rank == 0:
        for name in ("p0000.json", "p0003.json"):  # untouched
            assert (pts / name).read_bytes() == before[name]
        new = {json.loads((pts / f"{p}.json").read_text())["invocation"] for p in
               ("p0001", "p0002", "p0004")}  # fmt: skip
        assert new == {res["invocation"]}
        assert _results(read_table(res["table"])) == _results(table1)


@pytest.mark.mpi
def test_resume_refuses_another_sweep_and_a_second_run(comm, shared_tmp):
    import fcntl

    out = shared_tmp / "sw"
    spec = _spec(tau_end=2.0, grid={"eps1": [800.0]})
    run_sweep(comm, spec, out, progress=False)
    with pytest.raises(ParameterError, match="use --resume"):
        run_sweep(comm, spec, out, progress=False)
    other = _spec(tau_end=2.0, grid={"eps1": [700.0]})
    with pytest.raises(ParameterError, match="different sweep"):
        run_sweep(comm, other, out, resume=True, progress=False)
    if comm.size == 1:
        with open(out / ".sweep.lock", "w") as f:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX)
            with pytest.raises(ParameterError, match="another fe-frog sweep is running"):
                run_sweep(comm, spec, out, resume=True, progress=False)


@pytest.mark.mpi
def test_parquet_table(comm, shared_tmp):
    pytest.importorskip("pyarrow")
    spec = _spec(tau_end=2.0, format="parquet", grid={"eps1": [800.0, 700.0]})
    res = run_sweep(comm, spec, shared_tmp / "sw", progress=False)
    assert res["table"].endswith(".parquet")
    if comm.rank == 0:
        assert [r["eps1"] for r in read_table(res["table"])] == [800.0, 700.0]


@pytest.mark.mpi
def test_group_of_two_ranks_survives_a_failing_point(comm, shared_tmp):
    """group_size = 2: the FE points run distributed; a failing point does not hang."""
    if comm.size != 2:
        pytest.skip("needs mpirun -n 2")
    bad = {"adaptive": True, "scheme": "sdirk2", "rtol": 1e-12, "atol": 1e-14, "dt": 2e-2,
           "dt_min": 1e-3}  # fmt: skip
    spec = sweep_from_dict({"sweep": {"model": "fe", "tau_end": 3.0, "group_size": 2,
                                      "set": {"cells": 16},
                                      "points": [{"eps1": 800.0, **bad}, {"eps1": 800.0}]}})
    res = run_sweep(comm, spec, shared_tmp / "sw", progress=False)
    assert (res["completed"], res["failed"]) == (1, 1)
    if comm.rank == 0:
        rows = read_table(res["table"])
        assert rows[1]["status"] == "completed" and rows[1]["group"] == 0
        rec = json.loads((shared_tmp / "sw" / "points" / "p0001.json").read_text())
        assert rec["ranks"] == 2


@pytest.mark.mpi
def test_group_size_must_divide_the_ranks(comm, shared_tmp):
    spec = _spec(tau_end=2.0, group_size=comm.size + 1, grid={"eps1": [800.0]})
    with pytest.raises(ParameterError, match="does not divide"):
        run_sweep(comm, spec, shared_tmp / "sw", progress=False)


# --------------------------------------------------------------------------- kill + resume
def _env():
    base = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    return {**base, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}


def _cli(np_: int):
    exe = [str(VENV_BIN / "fe-frog")]
    return [str(VENV_BIN / "mpirun"), "-n", str(np_), *exe] if np_ > 1 else exe


def _descendants(pid: int) -> list[int]:
    """pid and every process below it (from ps)."""
    out = subprocess.run(["ps", "-eo", "pid=,ppid="], capture_output=True, text=True).stdout
    children: dict[int, list[int]] = {}
    for line in out.splitlines():
        c, p = (int(x) for x in line.split())
        children.setdefault(p, []).append(c)
    todo, found = [pid], []
    while todo:
        q = todo.pop()
        found.append(q)
        todo.extend(children.get(q, []))
    return found


def _wait_gone(pids: list[int], timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        alive = []
        for pid in pids:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                continue
            try:
                with open(f"/proc/{pid}/stat") as f:  # a zombie is gone for our purpose
                    if f.read().split(") ")[-1].startswith("Z"):
                        continue
            except FileNotFoundError:
                continue
            alive.append(pid)
        if not alive:
            return
        time.sleep(0.05)
    raise AssertionError(f"processes {alive} survived SIGKILL")


KILL_SWEEP = """
[sweep]
model = "modal"
initial = "continue"
tau_end = 20.0
[sweep.set]
dt = 5e-3
[[sweep.points]]
eps1 = 800.0
chain = "down"
[[sweep.points]]
eps1 = 700.0
chain = "down"
[[sweep.points]]
eps1 = 600.0
chain = "down"
[[sweep.points]]
eps1 = 500.0
chain = "down"
[[sweep.points]]
eps1 = 450.0
chain = "up"
[[sweep.points]]
eps1 = 550.0
chain = "up"
[[sweep.points]]
eps1 = 650.0
chain = "up"
[[sweep.points]]
eps1 = 750.0
chain = "up"
"""


@pytest.mark.serial
@pytest.mark.parametrize("np_", [1, 2])
def test_kill_and_resume_gives_the_uninterrupted_table(tmp_path, np_):
    f = tmp_path / "sweep.toml"
    f.write_text(KILL_SWEEP)
    ref = tmp_path / "ref"
    r = subprocess.run([*_cli(1), "sweep", str(f), "--out", str(ref)], capture_output=True,
                       text=True, timeout=600, env=_env())  # fmt: skip
    assert r.returncode == 0, r.stderr
    # one line per finished point when stdout is not a terminal
    assert sum(line.startswith("[") for line in r.stdout.splitlines()) == 8
    out = tmp_path / "out"
    proc = subprocess.Popen([*_cli(np_), "sweep", str(f), "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env=_env(), start_new_session=True)  # fmt: skip
    pts = out / "points"
    t0 = time.monotonic()
    while time.monotonic() - t0 < 300:
        done = list(pts.glob("p*.json")) if pts.is_dir() else []
        if len(done) >= 2 or proc.poll() is not None:
            break
        time.sleep(0.01)
    # SIGKILL every process of the job at once: mpirun, hydra's proxy and the ranks (the
    # proxy and the ranks run in process groups of their own)
    job = _descendants(proc.pid)
    for pid in job:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.wait(timeout=60)
    _wait_gone(job)
    before = {p.name: p.read_bytes() for p in pts.glob("p*.json")}
    assert 2 <= len(before) < 8, "the sweep must be killed mid-way"
    assert not (out / "sweep.csv").exists()
    r = subprocess.run([*_cli(np_), "sweep", str(f), "--out", str(out), "--resume"],
                       capture_output=True, text=True, timeout=600, env=_env())  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert f"{len(before)} done, {8 - len(before)} to compute" in r.stdout
    for name, data in before.items():  # finished points are not recomputed
        assert (pts / name).read_bytes() == data
    assert _results(read_table(out / "sweep.csv")) == _results(read_table(ref / "sweep.csv"))


# --------------------------------------------------------------------------- demos, CLI
@pytest.mark.serial
def test_example_sweep_file_and_regime_map_demo(tmp_path):
    spec = load_sweep(ROOT / "demos" / "sweep_example.toml")
    assert len(spec.points) >= 4
    r = subprocess.run([sys.executable, str(ROOT / "demos" / "regime_map.py"), "--quick",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=900,
                       env=_env())  # fmt: skip
    assert r.returncode == 0, r.stderr
    rows = read_table(tmp_path / "regime_map.csv")
    assert len(rows) == 25 and all(r["status"] == "completed" for r in rows)
    by = {(r["Bi"], r["eps1"]): r["regime"] for r in rows}
    # far above the exact critical curve of (41) stick-slip; beyond the Bi where v_st of
    # (33) reaches the kink of (43) (8.76, test_stability.py) stable for every eps1
    assert by[(5.0, 3000.0)] == "stick-slip"
    assert by[(9.0, 10000.0)] == "steady sliding"
    assert (tmp_path / "regime_map.png").stat().st_size > 10_000
    curves = [c for c in read_table(tmp_path / "critical_curves.csv") if c["branch"] == 0]
    bi = [c["Bi"] for c in curves]
    e5 = float(np.interp(5.0, bi, [c["eps_exact"] for c in curves]))
    from fe_frog.analysis import stability
    from fe_frog.config.scene import Scene

    sc = Scene.default()
    g = sc.groups
    (crit,) = stability.critical_eps1(sc.friction, g["m0"], g["Bi"], g["gamma"])
    # the demo's curve, linearly interpolated between its Bi nodes 0.039 apart, against
    # (41) at Bi = 5: measured 7.1e-5 relative
    assert e5 == pytest.approx(crit.eps_tilde, rel=7e-4)


@pytest.mark.serial
def test_cli_rejects_bad_sweep_before_running(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('[sweep]\nmodel = "modal"\n[sweep.grid]\neps1 = [400.0, 0.0]\n')
    r = subprocess.run([*_cli(1), "sweep", str(f), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120, env=_env())  # fmt: skip
    assert r.returncode == 2
    assert "point p0001 (eps1=0.0)" in r.stderr
    assert not (tmp_path / "o").exists()



@pytest.mark.mpi
def test_plate2d_points_run_on_a_group_of_all_ranks(comm, shared_tmp):
    """2-D points default to one group of every rank, and continue through checkpoints."""
    spec = sweep_from_dict({"sweep": {
        "model": "plate2d", "tau_end": 0.2, "initial": "continue",
        "set": {"plate_mesh": "structured", "cells": 4, "mesh_nz": 4, "dt": 5e-3},
        "points": [{"eps1": 800.0}, {"eps1": 700.0}]}})  # fmt: skip
    assert spec.group_size == 0  # = every rank of the communicator
    res = run_sweep(comm, spec, shared_tmp / "sw", progress=False)
    assert res["completed"] == 2
    if comm.rank == 0:
        for pid in ("p0000", "p0001"):
            rec = json.loads((shared_tmp / "sw" / "points" / f"{pid}.json").read_text())
            assert rec["ranks"] == comm.size and rec["model"] == "plate2d"
        assert rec["tau_start"] == pytest.approx(0.2)


def test_error_estimate_per_point_equals_the_single_run(comm, shared_tmp):
    """[sweep] error_estimate = true: each point's error bars, as `fe-frog run` gives them."""
    from mpi4py import MPI

    from fe_frog.run import run_scene

    spec = _spec(tau_end=40.0, grid={"eps1": [800.0]}, error_estimate=True)
    res = run_sweep(comm, spec, shared_tmp / "sw", progress=False)
    assert res["completed"] == 1
    if comm.rank == 0:
        (row,) = read_table(res["table"])
        s = run_scene(MPI.COMM_SELF, spec.points[0].scene.replace(error_estimate=True),
                      shared_tmp / "run", progress=False)  # fmt: skip
        est = s["error_estimate"]
        for q in ("period", "zdot_max", "p_final"):
            assert row[f"{q}_err"] == pytest.approx(est[q]["absolute"], rel=1e-12)
        assert row["err_reliable"] == est["reliable"]
    with pytest.raises(ParameterError, match="error_estimate"):
        _spec(grid={"eps1": [800.0]}, error_estimate="yes")
