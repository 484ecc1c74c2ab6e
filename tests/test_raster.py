"""The Pillow plotter: ticks, the data-to-pixel mapping, bands, and the run's PNGs.

:mod:`fe_frog.output.raster` is checked from the pixels it writes (the expected rows and
columns are worked out here from the figure's size and margins, not asked of the
module); the run's three PNGs are checked for both backends (``output.plotter``) on a
short run of the default scene, and the Pillow run for not importing Matplotlib.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from fe_frog.cli import main
from fe_frog.output.raster import Figure, nice_ticks, tick_labels

RANGES = [(0.0, 1.0), (-3.7, 12.2), (0.0, 60.0), (1.0, 1.001), (-1e-6, 3e-6), (123.0, 4567.0),
          (-0.25, 0.25), (1.11, 3.6), (0.0, 1017.0), (-65.0, 297.0)]  # fmt: skip


@pytest.mark.parametrize(("lo", "hi"), RANGES)
@pytest.mark.parametrize("n", [3, 5, 9])
def test_nice_ticks_are_the_smallest_1_2_5_step_that_fits(lo, hi, n):
    t = nice_ticks(lo, hi, n)
    assert 2 <= t.size <= n + 1
    span = hi - lo
    assert t[0] >= lo - 1e-9 * span and t[-1] <= hi + 1e-9 * span
    steps = np.diff(t)
    step = steps[0]
    assert np.allclose(steps, step, rtol=1e-9)
    mant = step / 10.0 ** math.floor(math.log10(step) + 1e-12)
    assert min(abs(mant - m) for m in (1, 2, 5)) < 1e-9, step
    assert np.allclose(t / step, np.round(t / step), atol=1e-6)  # multiples of the step
    # the next smaller 1-2-5 step would need more than n intervals
    smaller = {1: 0.5, 2: 0.5, 5: 0.4}[round(mant)] * step
    tol = 1e-9 * max(1.0, abs(hi / smaller), abs(lo / smaller))
    count = math.floor(hi / smaller + tol) - math.ceil(lo / smaller - tol)
    assert count > n


def test_tick_labels_decimals_minus_sign_and_no_negative_zero():
    m = "\u2212"  # a true minus sign, as Matplotlib's
    assert tick_labels(nice_ticks(-1.0, 1.0, 8)) == [f"{m}1.0", f"{m}0.5", "0.0", "0.5", "1.0"]
    assert tick_labels([-1e-17, 0.5, 1.0]) == ["0.0", "0.5", "1.0"]
    assert tick_labels([0.0, 20.0, 40.0]) == ["0", "20", "40"]
    assert tick_labels([-0.05, 0.0, 0.05]) == [f"{m}0.05", "0.00", "0.05"]


def _figure():
    """400 x 300 pixels, axes from 10 % to 90 %: columns 40..360, rows 30..270."""
    fig = Figure((4, 3), dpi=100)
    ax = fig.add_axes((0.1, 0.1, 0.8, 0.8))
    ax.set_xlim(0.0, 10.0)
    ax.set_ylim(0.0, 10.0)
    return fig, ax


@pytest.mark.parametrize("c", [1.0, 2.5, 6.25, 9.0])
def test_a_horizontal_line_lands_on_its_row(c):
    fig, ax = _figure()
    ax.plot([0.0, 10.0], [c, c], color="#ff0000", lw=1.0)
    img = np.asarray(fig.render(), float)
    assert img.shape == (300, 400, 3)
    red = (img[:, :, 0] - img[:, :, 1])[:, 100:300]  # the line's ink in every column
    rows = np.arange(300)[:, None]
    centre = (red * rows).sum(0) / red.sum(0)  # per column: the ink's centre row
    expect = 270.0 - c / 10.0 * 240.0  # pixel edges: row r spans [r, r + 1)
    # the centre of a pixel row r is r + 0.5 in these coordinates
    assert np.all(np.abs(centre + 0.5 - expect) < 0.6), (centre[:5], expect)
    assert red[:, :].sum() > 0 and np.all(red.sum(0) > 0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_point_not_finite_breaks_the_line(bad):
    fig, ax = _figure()
    ax.plot([0.0, 2.0, 4.0, 6.0, 8.0, 10.0], [5.0, 5.0, bad, 5.0, 5.0, 5.0], color="#ff0000")
    img = np.asarray(fig.render()).astype(int)
    red = (img[:, :, 0] - img[:, :, 1]) > 100  # the line's ink
    inked = np.flatnonzero(red.any(axis=0))
    # x = 2 and 6 at columns 104 and 232: ink up to one and from the other, none between
    assert inked.min() <= 42 and inked.max() >= 358
    assert not red[:, 108:228].any() and red[:, 60:100].any() and red[:, 240:350].any()


def test_a_band_shades_its_columns_and_no_others():
    fig, ax = _figure()
    ax.bands([2.0], [4.0], color="0.5")
    img = np.asarray(fig.render())
    row = img[150, :, 0]  # mid-height, grey 0.5 = 128
    cols = np.flatnonzero(row == 128)
    # x = 2 and 4 at columns 40 + 0.2 * 320 = 104 and 40 + 0.4 * 320 = 168
    assert cols.min() in (103, 104, 105) and cols.max() in (166, 167, 168)
    assert np.all(row[41:100] == 255) and np.all(row[172:359] == 255)
    assert np.all(img[31:269, 130, 0] == 128)  # full height


def test_the_secondary_top_axis_ticks_sit_at_their_bottom_axis_values():
    fig, ax = _figure()
    ax.secondary_top(7.0, "t [s]")  # t = 7 τ
    img = np.asarray(fig.render())
    cols = 38 + np.flatnonzero(img[27, 38:, 0] < 100)  # tick marks' ink over the frame
    ticks = np.arange(0.0, 71.0, 10.0)  # 1-2-5 ticks of [0, 70]
    expect = 40 + ticks / 7.0 / 10.0 * 320  # at τ = t / 7 on columns 40..360
    assert cols.size == ticks.size and np.all(np.abs(cols - expect) <= 1.0), (cols, expect)


def test_unicode_labels_render():
    fig, ax = _figure()
    ax.set_ylabel("θ ż τ ε ±")
    ax.set_title("θ(x, τ)")
    img = np.asarray(fig.render())
    assert (img[:28, :, 0] < 100).sum() > 20  # the title's ink over the axes
    assert (img[:, :20, 0] < 100).sum() > 20  # the rotated y label's, left of the ticks


# ---------------------------------------------------------------- the run's PNGs

SIZES = {"timeseries.png": (1100, 990), "phase.png": (1210, 506), "fields.png": (1210, 484)}
SHORT = ["--set", "tau_end=10", "--set", "error_estimate=false", "--no-progress"]

_IN_PROCESS = """
import json, sys
from fe_frog.cli import main
code = main(["run", "--out", sys.argv[1], *sys.argv[2:]])
print(json.dumps({"code": code, "matplotlib": "matplotlib" in sys.modules}))
"""


def _python(*args: str, env=None) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    env.update(OMP_NUM_THREADS="1", FE_FROG_NO_WORKER="1")
    r = subprocess.run([sys.executable, "-c", *args], capture_output=True, text=True,
                       env=env, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def pillow_run(tmp_path_factory):
    """A short run of the default scene in one process (no worker): its directory."""
    out = tmp_path_factory.mktemp("raster") / "pil"
    res = _python(_IN_PROCESS, str(out), *SHORT)
    assert res["code"] == 0
    return out, res


@pytest.mark.serial
def test_pillow_run_draws_the_three_pngs_without_matplotlib(pillow_run):
    """The run draws its PNGs in its own process and never imports Matplotlib."""
    out, res = pillow_run
    assert res["matplotlib"] is False
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene"]["output"]["plotter"] == "pillow"
    assert summary["files"]["plots"] == list(SIZES)
    for name, size in SIZES.items():
        assert Image.open(out / name).size == size
    ts = np.asarray(Image.open(out / "timeseries.png")).reshape(-1, 3)
    colours = {tuple(c) for c in ts[::3]}
    assert (229, 229, 229) in colours  # the stick bands (grey 0.9)
    assert (31, 119, 180) in colours  # ż in C0


@pytest.mark.serial
def test_matplotlib_draws_the_same_three_pngs_of_the_run(pillow_run, tmp_path):
    """The worker's plotting (forked) of the same run with output.plotter = "matplotlib"."""
    from fe_frog.output.series import load_run
    from fe_frog.postprocess import plot_series

    out, _ = pillow_run
    run = load_run(out)
    summary = run.summary
    summary["scene"]["output"]["plotter"] = "matplotlib"
    shutil.copy(out / "fields.h5", tmp_path / "fields.h5")
    np.savez(tmp_path / "series.npz", **{k: np.asarray(v) for k, v in run.series.items()})
    names = plot_series(tmp_path, tmp_path / "series.npz", summary)
    assert names == list(SIZES)
    for name, size in SIZES.items():  # the figures of the same sizes, drawn differently
        assert Image.open(tmp_path / name).size == size
        assert (tmp_path / name).read_bytes() != (out / name).read_bytes()


@pytest.mark.parametrize(("plotter", "imports"), [("pillow", False), ("matplotlib", True)])
def test_the_workers_warm_up_imports_matplotlib_only_for_it(plotter, imports):
    """And never h5py: the run sends θ(x, τ) with the series (0.17 s of import saved)."""
    code = ("import json, sys\nfrom fe_frog.postprocess import _warm_up\n"
            f"_warm_up({plotter!r})\n"
            "print(json.dumps(['matplotlib' in sys.modules, 'h5py' in sys.modules]))")  # fmt: skip
    assert _python(code) == [imports, False]


def test_a_bad_plotter_exits_2_naming_the_key(shared_tmp, comm, capsys):
    out = shared_tmp / "bad"
    assert main(["run", "--out", str(out), "--set", 'plotter="svg"']) == 2
    err = capsys.readouterr().err
    comm.barrier()
    assert not out.exists()  # nothing written, not even the directory
    if comm.rank == 0:  # rank 0 says why
        assert "plotter" in err and "'pillow', 'matplotlib'" in err, err
