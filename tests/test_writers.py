"""The library's writers: one CSV writer (fe_frog.output.series.CsvWriter), figures without pyplot.

The CSV cells are the shortest round-trip text of each double, so a table parsed back
holds exactly the numbers the writer was given; strings are quoted by the csv module.
"""

from __future__ import annotations

import csv
import math
import os
import subprocess
import sys

from mpi4py import MPI

import numpy as np
import pytest

import fe_frog.output.series as ffio
from fe_frog.config.scene import Scene
from fe_frog.output.series import csv_cell, csv_text, load_run, write_csv, write_records


@pytest.mark.parametrize(
    "items",
    [
        [("tau_end", 2.0)],  # the default scene (case 4, its default model), its first slip
        [("model", "modal"), ("tau_end", 10.0), ("series_dtau", 0.0)],  # reduced, every step
    ],
    ids=["default", "modal-every-step"],
)
def test_series_csv_parses_to_the_values_the_writer_was_given(tmp_path, monkeypatch, items):
    from fe_frog.run import run_scene

    given = []
    row_of = ffio.series_row

    def recording(info, scales):
        row = row_of(info, scales)
        given.append([float(x) for x in row])
        return row

    monkeypatch.setattr(ffio, "series_row", recording)
    scene = Scene.default([*items, ("plots", False), ("fields", False), ("checkpoint", False)])
    run_scene(MPI.COMM_SELF, scene, tmp_path, progress=False)
    parsed = np.loadtxt(tmp_path / "timeseries.csv", delimiter=",", skiprows=1, ndmin=2)
    assert parsed.shape == (len(given), len(ffio.SERIES_COLUMNS)) and len(given) > 10
    assert np.array_equal(parsed, np.array(given), equal_nan=True)  # bit for bit
    series = load_run(tmp_path).series
    assert list(series) == [name for name, _ in ffio.SERIES_COLUMNS]


def test_cells_round_trip_through_the_csv_module(tmp_path):
    rows = [
        [0.1, 1 / 3, -0.0, 1e-300, math.inf, -math.inf, np.float64(2.5), 7, True, None],
        ['with, comma', 'a "quote"', "two\nlines", "cr\rhere", "ε1 ∆", "", False, np.nan, 0, 1.0],
    ]
    header = [f"c{i}" for i in range(10)]
    path = write_csv(tmp_path / "t.csv", header, rows)
    with open(path, newline="") as f:
        back = list(csv.reader(f))
    assert back[0] == header
    assert len(back) == 3  # the newlines inside cells are quoted, not new rows
    assert back[2][:5] == rows[1][:5]
    for got, want in zip(back[1], rows[0], strict=True):
        if isinstance(want, float):
            assert float(got) == want and got == repr(float(want))
    assert back[1][7:] == ["7", "true", ""]
    assert back[2][6:] == ["false", "nan", "0", "1.0"]
    assert csv_text(header, rows) == path.read_text(newline="")
    assert csv_cell(np.bool_(True)) == "true" and csv_cell(None) == ""


def test_series_rows_are_written_in_bulk_as_the_csv_module_writes_them(tmp_path):
    """SeriesWriter joins its float rows itself: the text the csv module would write."""
    rows = [[0.1, 1 / 3, -0.0, 1e-300, math.inf, -math.inf, math.nan, 7.0, -2.5e17, 1.0]]
    rows.append([float(k) / 7.0 for k in range(10)])
    writer = ffio.SeriesWriter(tmp_path / "s.csv", {})
    writer._buf.extend([list(r) for r in rows])
    writer.close()
    text = (tmp_path / "s.csv").read_text()
    header = [name for name, _ in ffio.SERIES_COLUMNS]
    assert text == csv_text(header, rows)


_FORKED_PLOTS = """
import sys
from pathlib import Path
import numpy as np
import fe_frog.output.plotting as pl

from fe_frog.output.forking import can_fork
assert can_fork(), "a fresh interpreter with one thread may fork"
tau = np.linspace(0.0, 30.0, 400)
series = {"tau": tau, "zdot": np.maximum(np.sin(tau), 0.0), "p": 2 + np.cos(tau),
          "theta_wall": 1 + 0.5 * np.sin(tau), "friction_force": np.cos(2 * tau),
          "applied_force": np.ones_like(tau), "stick": (np.sin(tau) <= 0).astype(float)}
summary = {"groups": {"eps1": 800.0}, "diagnostics": {"regime": "stick-slip"}}
root = Path(sys.argv[1])
if sys.argv[2] == "broken":
    def broken(*args, **kwargs):
        raise RuntimeError("no figure")
    pl.plot_timeseries = broken
    try:
        pl.plot_run(root, series, summary, fork=True)
    except RuntimeError as exc:
        print("raised", exc)
    sys.exit(0)
for fork in (False, True):
    (root / str(fork)).mkdir()
    print(fork, [p.name for p in pl.plot_run(root / str(fork), series, summary, fork=fork)])
"""


def _forked_plots(tmp_path, mode: str) -> str:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-c", _FORKED_PLOTS, str(tmp_path), mode], env=env,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    return res.stdout


def test_forked_plots_are_the_serial_plots_byte_for_byte(tmp_path):
    """plot_run(fork=True) (the worker's, in a one-thread process) draws the same PNGs."""
    out = _forked_plots(tmp_path, "same").splitlines()
    names = "['timeseries.png', 'phase.png']"
    assert out == [f"False {names}", f"True {names}"]
    for name in ("timeseries.png", "phase.png"):
        assert (tmp_path / "False" / name).read_bytes() == (tmp_path / "True" / name).read_bytes()


def test_a_forked_plot_that_fails_raises_in_the_caller(tmp_path):
    """The child's figure is drawn again in the caller when the child fails: same error."""
    assert _forked_plots(tmp_path, "broken").strip() == "raised no figure"
    assert (tmp_path / "phase.png").is_file()


def test_the_workers_forked_jobs_reply_or_fall_back():
    """A job of the worker's forked child replies its dict; a child that fails, the caller's."""
    code = """
from fe_frog.postprocess import _collect, _fork
child = _fork(lambda: {"x": 0.1, "y": [1, 2]})
assert child is not None
print(_collect(child, lambda: {"here": True}))
child = _fork(lambda: {"x": 1 / 0})
assert child is not None
print(_collect(child, lambda: {"here": True}))
"""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == ["{'x': 0.1, 'y': [1, 2]}", "{'here': True}"]


def test_no_fork_in_a_process_with_threads():
    import threading

    from fe_frog.output.forking import can_fork

    ev = threading.Event()
    t = threading.Thread(target=ev.wait)
    t.start()
    try:
        assert not can_fork()
    finally:
        ev.set()
        t.join()


def test_dict_rows_take_every_key_in_first_seen_order(tmp_path):
    rows = [{"a": 1.5, "b": "x"}, {"b": "y", "c": True}, {"a": 0.1}]
    with open(write_records(tmp_path / "r.csv", rows), newline="") as f:
        back = list(csv.reader(f))
    assert back == [["a", "b", "c"], ["1.5", "x", ""], ["", "y", "true"], ["0.1", "", ""]]
    with open(write_records(tmp_path / "k.csv", rows, keys=["c", "a"]), newline="") as f:
        assert list(csv.reader(f))[:2] == [["c", "a"], ["", "1.5"]]


def test_sweep_table_reads_back_what_was_written(tmp_path):
    """The sweep table's reader (read_table) parses the shared writer's cells."""
    from fe_frog.studies.sweep import read_table

    rows = [["p0001", 800.0, "stick-slip", True, None, 'x, "y"']]
    write_csv(tmp_path / "s.csv", ["id", "eps1", "regime", "ok", "period", "note"], rows)
    (r,) = read_table(tmp_path / "s.csv")
    assert r == {"id": "p0001", "eps1": 800.0, "regime": "stick-slip", "ok": True,
                 "period": None, "note": 'x, "y"'}  # fmt: skip


def test_figures_leave_the_users_backend_alone(tmp_path):
    """Importing and drawing with the library's plotting keeps the backend a user chose
    (here svg; in a notebook the inline one); the PNGs are still drawn (Agg canvases)."""
    code = f"""
import matplotlib
matplotlib.use("svg")
import numpy as np
import fe_frog.output.plotting as pl, fe_frog.studies.bifurcation
import fe_frog.analysis.stability_figures
from fe_frog.models.plate2d.writer import plot_profiles
tau = np.linspace(0.0, 5.0, 200)
s = {{"tau": tau, "zdot": np.sin(tau), "p": 1 + 0.1 * np.cos(tau), "theta_wall": tau / 5,
     "friction_force": np.cos(tau), "applied_force": 0 * tau + 1.0, "stick": 0 * tau}}
pl.plot_timeseries(s, {{}}, r"{tmp_path}/t.png")
pl.plot_phase(s, {{}}, r"{tmp_path}/p.png")
w = {{"z": np.linspace(0, 1, 5), "P": np.ones(5), "theta": np.ones(5)}}
plot_profiles([(0.0, {{"right": w}}), (1.0, {{"right": w}})], r"{tmp_path}/q.png")
print(matplotlib.get_backend())
"""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA",
                                                                      "MPLBACKEND"))}  # fmt: skip
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, env=env)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[-1] == "svg"
    for name in ("t.png", "p.png", "q.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_no_global_backend_switch_in_the_package():
    """No module of the package calls matplotlib.use or imports pyplot."""
    from pathlib import Path

    root = Path(ffio.__file__).parent
    needles = ("matplotlib.use(", "import matplotlib.pyplot", "from matplotlib import pyplot")
    bad = [str(p.relative_to(root)) for p in root.rglob("*.py")
           if any(n in p.read_text() for n in needles)]  # fmt: skip
    assert bad == []


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_the_field_writer_keeps_theta_as_the_file_reads_it_back(tmp_path, engine):
    """FieldWriter.theta_history (what the fields figure is drawn from) = Run.fields.

    Bit for bit, for the compiled model's field maps and DOLFINx's Functions alike; a
    writer that appends to an earlier run's file keeps nothing (the figure reads it).
    """
    from fe_frog.models import make_coupler
    from fe_frog.output.fields import FieldWriter
    from fe_frog.output.series import Run

    scene = Scene.from_dict({"model": "fe", "cells": 8, "degree": 2, "engine": engine,
                             "scheme": "sdirk2", "dt": 0.03125, "tau_end": 3.0})  # fmt: skip
    model = make_coupler(MPI.COMM_SELF, scene)
    path = tmp_path / "fields.xdmf"
    with FieldWriter(model, path) as w:
        w.write(0.0)
        for info in model.evolve():
            if info.milestone:
                w.write(info.tau)
    kept = w.theta_history()
    back = Run(tmp_path, {}, {}).fields("theta")
    assert len(back[0]) > 5
    for a, b in zip(kept, back, strict=True):
        assert a.shape == b.shape and np.array_equal(a, b)
    with FieldWriter(model, path, append=True) as again:
        assert again.theta_history() is None
    model.destroy()
