"""Bad input: every rejected input exits with status 2 and a one-line
message that names the parameter, and the output directory is not created.

Most cases call ``fe_frog.cli.main`` in-process (it returns the exit status; validation
happens before any collective, identically on every rank, so this also runs under
mpirun -n 2). A few run the real ``fe-frog`` executable (marked serial), serially and
under ``mpirun -n 2``.
"""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from conftest import run_cli

from fe_frog.cli import main

#: (--set / scene arguments, text that must appear in the message: the parameter)
BAD_SETS = [
    (["--set", "epss1=400"], "did you mean 'eps1'"),
    (["--set", "nu1=0.5"], "nu1"),
    (["--set", "nu1=-1"], "nu1"),
    (["--set", "L=0"], "L = 0"),
    (["--set", "F0=0.01"], "F0"),
    (["--set", "fmin=0.2"], "fmin"),
    (["--set", "eps0=0"], "eps0"),
    (["--set", "dt=100"], "dt = 100"),
    (["--set", "dt=1e-13"], "dt_min"),
    (["--set", "cells=0"], "cells"),
    (["--set", "cells=2.5"], "cells"),
    (["--set", "degree=3"], "degree"),
    (["--set", "eps1=nan"], "eps1"),
    (["--set", "eps1=inf"], "eps1"),
    (["--set", "zdot0=1e400"], "zdot0"),
    (["--set", "Bi=-1"], "Bi"),
    (["--set", "m0=-0.1"], "m0"),
    (["--set", "eps1=400", "--set", "m=1e9"], "eps1"),
    (["--set", "tau_end=0"], "tau_end"),
    (["--set", "rtol=0"], "rtol"),
    (["--set", "runaway_p=0"], "runaway_p"),
    (["--set", 'scheme="rk4"'], "scheme"),
    # (adaptive = true alone is valid on the default scene: its planner picks sdirk2)
    (["--set", "adaptive=true", "--set", 'scheme="bdf2"'], "adaptive"),
    (["--set", 'friction="setvalued"'], "friction"),
    (["--set", 'drive="velocity"'], "zdot_drive"),
    (["--set", 'law="table"'], "table"),
    (["--set", 'law="table"', "--set", 'table="no-such.csv"'], "friction table"),
    (["--set", 'h_F="sin(tau"'], "h_F"),
    (["--set", 'h_F="foo(tau)"'], "h_F"),
    (["--set", 'h_F="__import__(1)"'], "h_F"),
    (["--set", 'h_T="1/(tau-20)"'], "h_T"),  # fails inside the run (τ ≤ 40), found upfront
    (["--set", 'h_F="sqrt(30-tau)"'], "h_F"),
    (["--set", 'theta0="1/x"'], "theta0"),
    (["--set", 'theta0="1/0"'], "theta0 = '1/0' is not finite"),
    # integer constants are floats before evaluation: an overflow at once, not a 7e6-digit int
    (["--set", 'h_F="(10**7)**(10**6)"'], "h_F = '(10**7)**(10**6)' fails at tau = 0: overflow"),
    (["--set", 'h_F="9**9**9**9"'], "overflow"),
    (["--set", 'h_T="1/0"'], "h_T = '1/0' fails at tau = 0: division by zero"),
    (["--set", 'h_F="(-1)**0.5"'], "complex"),
    (["--set", 'h_F="exp(tau, 2)"'], "exp() takes one argument"),
    (["--set", 'h_F="min(tau)"'], "min() takes two or more arguments"),
    (["--set", f'h_F="{"1+" * 1000}1"'], "at most 2000 characters"),
    (["--set", f"cells={'9' * 400}"], "cells"),
    (["--set", f"eps1={'9' * 400}"], "eps1"),
    (["--set", "eps1=400\nBi = 3"], "one TOML value"),
    (["--set", 'outputs=["foo"]'], "outputs"),
    (["--set", "noequals"], "--set"),
    (["--set", "bogus.eps1=1"], "bogus"),
]


def _check_rejected(capsys, comm, argv, expect, out):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2
    comm.barrier()
    assert not out.exists()  # nothing written, not even the directory
    if comm.rank == 0:
        line = err.strip()
        assert line.startswith("fe-frog: error:") and "\n" not in line, err
        assert expect in line, line


@pytest.mark.mpi
@pytest.mark.parametrize(("args", "expect"), BAD_SETS, ids=[" ".join(a) for a, _ in BAD_SETS])
def test_bad_value_is_rejected(capsys, comm, shared_tmp, args, expect):
    out = shared_tmp / "out"
    _check_rejected(capsys, comm, ["run", "--out", str(out), "--no-progress", *args], expect, out)


@pytest.mark.mpi
def test_bad_scene_files(capsys, comm, shared_tmp):
    files = {
        "bad.toml": ("eps1 = 400\n[time\ntau_end = 3\n", "not valid TOML"),
        "typo.toml": ("[groups]\nepss1 = 400\n", "did you mean 'eps1'"),
        "section.toml": ("[time]\neps1 = 400\n", "belongs in [groups]"),
        "nan.toml": ("[groups]\neps1 = nan\n", "eps1"),
    }
    if comm.rank == 0:
        for name, (text, _) in files.items():
            (shared_tmp / name).write_text(text)
    comm.barrier()
    for name, (_, expect) in files.items():
        out = shared_tmp / f"out_{name}"
        _check_rejected(capsys, comm, ["run", str(shared_tmp / name), "--out", str(out)],
                        expect, out)  # fmt: skip
    out = shared_tmp / "out_missing"
    _check_rejected(capsys, comm, ["run", str(shared_tmp / "missing.toml"), "--out", str(out)],
                    "scene file not found", out)  # fmt: skip


@pytest.mark.mpi
def test_scene_files_that_are_not_text(capsys, comm, shared_tmp):
    """Not UTF-8, binary, empty, a directory, a path that cannot be read: one line, status 2."""
    raw = {
        "utf16.toml": ("eps1 = 400\n".encode("utf-16"), "UTF-16"),
        "ffe.toml": (b"\xff\xfe[groups]\n", "UTF-16"),
        "latin1.toml": ("# café\neps1 = 400\n".encode("latin-1"), "not UTF-8 text (byte 0xe9"),
        "binary.toml": (bytes(range(256)), "binary file"),
        "empty.toml": (b"", "is empty"),
        "blank.toml": (b"  \n\t\n", "is empty"),
    }
    if comm.rank == 0:
        for name, (data, _) in raw.items():
            (shared_tmp / name).write_bytes(data)
        (shared_tmp / "adir.toml").mkdir()
    comm.barrier()
    cases = [(name, expect) for name, (_, expect) in raw.items()]
    cases += [("adir.toml", "is a directory"), ("empty.toml/x.toml", "cannot be read"),
              ("x" * 300 + ".toml", "cannot be read")]  # fmt: skip
    for k, (name, expect) in enumerate(cases):
        out = shared_tmp / f"out_raw{k}"
        _check_rejected(capsys, comm, ["run", str(shared_tmp / name), "--out", str(out)],
                        expect, out)  # fmt: skip
    # the same reader serves sweep files and friction tables
    out = shared_tmp / "out_sweep"
    _check_rejected(capsys, comm, ["sweep", str(shared_tmp / "ffe.toml"), "--out", str(out)],
                    "sweep file", out)  # fmt: skip
    out = shared_tmp / "out_table"
    _check_rejected(capsys, comm, ["run", "--out", str(out), "--set", 'law="table"', "--set",
                                   f'table="{shared_tmp / "binary.toml"}"'],
                    "friction table file", out)  # fmt: skip


@pytest.mark.mpi
def test_out_is_a_file(capsys, comm, shared_tmp):
    f = shared_tmp / "a_file"
    if comm.rank == 0:
        f.write_text("x")
    comm.barrier()
    assert main(["run", "--out", str(f), "--set", "tau_end=0.1"]) == 2
    err = capsys.readouterr().err
    if comm.rank == 0:
        assert "--out" in err and err.count("\n") == 1
    assert f.read_text() == "x"


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory, comm):
    """A real checkpoint of a short run (τ = 1, 8 cells, fixed BDF2)."""
    from fe_frog.config.scene import Scene
    from fe_frog.run import run_scene

    path = tmp_path_factory.mktemp("ck") if comm.rank == 0 else None
    path = comm.bcast(str(path) if path else None, root=0)
    scene = Scene.default([("tau_end", 1.0), ("cells", 8), ("fields", False), ("plots", False),
                           ("output_dtau", 0.5)])  # fmt: skip
    summary = run_scene(comm, scene, path, progress=False)
    assert summary["status"] == "completed"
    from pathlib import Path

    return Path(path) / "checkpoint.npz"


@pytest.mark.mpi
def test_bad_restarts(capsys, comm, shared_tmp, checkpoint):
    if comm.rank == 0:
        raw = checkpoint.read_bytes()
        (shared_tmp / "truncated.npz").write_bytes(raw[: len(raw) // 2])
        (shared_tmp / "garbage.npz").write_text("not a checkpoint\n")
        with zipfile.ZipFile(shared_tmp / "foreign.npz", "w") as z:  # a valid npz, no meta
            z.writestr("x.npy", np.lib.format.header_data_from_array_1_0(np.zeros(1)).__repr__())
        np.savez(shared_tmp / "nometa.npz", x=np.zeros(3))
    comm.barrier()
    cases = [
        (shared_tmp / "missing.npz", [], "checkpoint not found"),
        (shared_tmp / "truncated.npz", [], "restart: cannot read checkpoint"),
        (shared_tmp / "garbage.npz", [], "checkpoint"),
        (shared_tmp / "foreign.npz", [], "checkpoint"),
        (shared_tmp / "nometa.npz", [], "checkpoint"),
        (checkpoint, ["--set", "cells=16"], "restart changes cells"),
        (checkpoint, ["--set", "degree=2"], "restart changes degree"),
        (checkpoint, ["--set", 'scheme="sdirk2"'], "restart changes scheme"),
        (checkpoint, ["--set", 'friction="set-valued"'], "restart changes friction"),
        (checkpoint, ["--set", "dt=1e-3"], "restart changes dt"),
        (checkpoint, ["--set", 'drive="velocity"', "--set", "zdot_drive=1"],
         "restart changes drive"),
    ]
    for k, (ck, extra, expect) in enumerate(cases):
        out = shared_tmp / f"restart_{k}"
        _check_rejected(capsys, comm, ["run", "--restart", str(ck), "--out", str(out), *extra],
                        expect, out)  # fmt: skip


@pytest.mark.mpi
def test_restart_may_change_the_end_time(comm, shared_tmp, checkpoint):
    """The contrast: tau_end (and physics) may change on restart; it runs."""
    out = shared_tmp / "restart_ok"
    code = main(["run", "--restart", str(checkpoint), "--out", str(out), "--no-progress",
                 "--set", "tau_end=1.5", "--set", "plots=false"])  # fmt: skip
    assert code == 0
    if comm.rank == 0:
        s = json.loads((out / "summary.json").read_text())
        assert s["status"] == "completed" and s["final_state"]["tau"] == 1.5


# --------------------------------------------------------------------------------------
# the real executable: exit status, one line on stderr, serially and under mpirun
# --------------------------------------------------------------------------------------


@pytest.mark.serial
@pytest.mark.parametrize("np_", [1, 2])
@pytest.mark.parametrize(("args", "expect"), [
    (["--set", "epss1=400"], "did you mean 'eps1'"),
    (["--set", "nu1=0.5"], "nu1 = 0.5 is outside its allowed range (-1, 0.5)"),
    (["--set", 'h_F="1/(tau-0.5)"'], "h_F"),
])  # fmt: skip
def test_executable_rejects_with_status_2(tmp_path, np_, args, expect):
    out = tmp_path / "out"
    r = run_cli("run", "--out", str(out), *args, np=np_, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("fe-frog: error:") and expect in lines[0]
    assert not out.exists()


@pytest.mark.serial
def test_executable_truncated_checkpoint(tmp_path):
    ck = tmp_path / "ck.npz"
    r = run_cli("run", "--out", str(tmp_path / "a"), "--no-progress", "--set", "tau_end=0.5",
                "--set", "cells=8", "--set", "fields=false", "--set", "plots=false")  # fmt: skip
    assert r.returncode == 0, r.stderr
    raw = (tmp_path / "a" / "checkpoint.npz").read_bytes()
    ck.write_bytes(raw[: len(raw) // 3])
    r = run_cli("run", "--restart", str(ck), "--out", str(tmp_path / "b"), timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "checkpoint" in r.stderr
    assert not (tmp_path / "b").exists()


@pytest.mark.serial
def test_executable_diagnosed_stop_exits_3(tmp_path):
    """A run that stops with a diagnosis (here: runaway) exits 3, files complete."""
    out = tmp_path / "run"
    r = run_cli("run", "--out", str(out), "--no-progress", "--set", 'drive="velocity"',
                "--set", "zdot_drive=100", "--set", "Bi=1", "--set", "cells=8",
                "--set", "fields=false", "--set", "plots=false", timeout=120)  # fmt: skip
    assert r.returncode == 3, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "runaway" and "runaway" in r.stdout
