"""Rates from non-nested mesh families (fe_frog.analysis.rate_fit, docs/plate3d.md §5).

The fit helpers on synthetic data with a known v*, q and a node-crossing oscillation (a
sawtooth in x0/h: the error jumps each time a fixed point x0 crosses a node line), the
zone node lines (fe_frog.core.grading.zone_nodes) and the benchmarks' ``--zone-h`` and
``--m`` families on tiny meshes.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from fe_frog.analysis.rate_fit import bootstrap, envelope_rate, fit_power, fit_rows, range_rate
from fe_frog.core.grading import zone_nodes


def _saw(h, x0=0.145):
    """The node-crossing oscillation: the position of x0 within its cell, in (−0.5, 0.5)."""
    return (x0 / h) % 1.0 - 0.5


H_WIDE = 1.0 / np.unique(np.round(np.geomspace(16, 256, 24)))


def test_fit_power_recovers_an_exact_power_law():
    h = H_WIDE
    v = 1.07 + 0.8 * h**1.7
    f = fit_power(h, v)
    assert f.q == pytest.approx(1.7, abs=1e-6) and f.v_star == pytest.approx(1.07, abs=1e-10)
    assert not f.at_bound and f.rms < 1e-10
    assert envelope_rate(h, v, 1.07) == pytest.approx(1.7, abs=1e-9)
    q, vs = range_rate(h, v)  # 1.79: a band range ∝ h_hi^q − h_lo^q, uneven band widths
    assert q == pytest.approx(1.7, abs=0.15) and vs == pytest.approx(1.07, abs=1e-4)


@pytest.mark.parametrize("q0", [1.0, 2.0])
def test_bootstrap_bars_hold_the_true_rate_under_node_crossing_oscillation(q0):
    """±25 % sawtooth about C h^q on 24 meshes from h = 1/16 to 1/256: the band-range q,
    the envelope q and v* hold the true values within their 95 % bars, and the range q's
    bar is narrower than ±0.75 (it is informative)."""
    h = H_WIDE
    v = 1.07 + 0.8 * h**q0 * (1.0 + 0.5 * _saw(h))
    b = bootstrap(h, v, samples=200, seed=1)
    assert b.q_range_ci[0] <= q0 <= b.q_range_ci[1], b
    assert b.q_env_ci[0] <= q0 <= b.q_env_ci[1], b
    assert b.v_star_range_ci[0] <= 1.07 <= b.v_star_range_ci[1], b
    assert b.q_range_ci[1] - b.q_range_ci[0] < 1.5, b
    assert abs(b.q_range - q0) < 0.3


def test_pure_oscillation_gives_no_rate():
    """A sawtooth that does not decay (no convergence): the fitted q is not a rate (the
    bootstrap bar is wide or at the range's end)."""
    h = H_WIDE
    v = 1.07 + 1e-3 * _saw(h)
    b = bootstrap(h, v, samples=150, seed=2)
    assert b.q_ci[1] - b.q_ci[0] > 2.0 or b.at_bound_share > 0.3, b
    assert abs(b.q_range) < 0.5  # the bands' ranges do not shrink


def test_fit_rows_skips_short_columns_and_rejects_bad_input():
    rows = [{"h": x, "a": 1.0 + x**2, "b": float("nan")} for x in H_WIDE[:6]]
    (rec,) = fit_rows(rows, "h", ["a", "b"], samples=50)
    assert rec["quantity"] == "a" and rec["meshes"] == 6
    with pytest.raises(ValueError, match="4 distinct"):
        fit_power([0.1, 0.1, 0.2, 0.3], [1.0, 1.0, 2.0, 3.0])


def test_zone_nodes_vary_the_zone_alone():
    a = zone_nodes(1.0, 0.5, 1.0 / 14.0, 0.125)
    b = zone_nodes(1.0, 0.5, 1.0 / 40.0, 0.125)
    for nodes, m in ((a, 7), (b, 20)):
        assert nodes[0] == 0.0 and nodes[-1] == 1.0 and np.all(np.diff(nodes) > 0.0)
        assert np.allclose(np.diff(nodes[: m + 1]), 0.5 / m) and nodes[m] == 0.5
    assert np.array_equal(a[7:], b[20:])  # the same bulk nodes
    with pytest.raises(ValueError, match="h_zone <= zone"):
        zone_nodes(1.0, 0.5, 0.6, 0.125)


def _edges_module():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import plate3d_edges
    finally:
        sys.path.pop(0)
    return plate3d_edges


def test_the_3d_zone_box_has_the_asked_zone_cells(comm):
    """``plate3d_edges.zone_box``: y and z lines with round(d/H) cells of d/round(d/H) in
    the zone, the bulk cells 2/n beyond, x the --n, --refine lines; at H = 2/n it is the
    equal quarter box of ``quarter_box`` (the same vertices)."""
    bench = _edges_module()
    for hz, m in ((1 / 6, 3), (0.1, 5), (1 / 14, 7)):
        msh, _ = bench.zone_box(comm, 8, 0.5, 1, hz)
        g = msh.geometry.x
        for axis in (1, 2):
            lines = np.unique(np.round(g[:, axis], 12))
            assert lines.size == m + 2 + 1  # m zone cells, 2 bulk cells of 1/4
            assert np.allclose(np.diff(lines[: m + 1]), 0.5 / m)
            assert np.allclose(lines[m:], [0.5, 0.75, 1.0])
        xs = np.unique(np.round(g[:, 0], 12))  # n = 8, refine 1 in the 0.5 zones: 1/8
        assert xs.size == 13 and np.isclose(np.diff(xs).min(), 0.125)
    eq, _ = bench.quarter_box(comm, 8, 0)
    zb, _ = bench.zone_box(comm, 8, 0.5, 0, 0.25)
    assert np.array_equal(np.sort(eq.geometry.x, axis=0), np.sort(zb.geometry.x, axis=0))


@pytest.mark.serial
def test_the_3d_benchmark_runs_the_zone_family(tmp_path):
    """``plate3d_edges.py --zone-h``: rows with h_zone = d/round(d/H) and their dofs, and
    the fits of the four quantities."""
    out = tmp_path / "zh"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "plate3d_edges.py"), "--contact",
         "unilateral", "--n", "4", "--zone", "0.5", "--zone-h", "1/2", "1/6", "0.1", "1/4",
         "--samples", "20", "--out", str(out)],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    doc = json.loads(out.with_suffix(".json").read_text())
    assert [r["h_zone"] for r in doc["rows"]] == pytest.approx([0.5, 1 / 6, 0.1, 0.25])
    for r in doc["rows"]:  # 5 x-nodes; y, z: round(0.5/H) zone cells + 1 bulk cell of 1/2
        assert r["dofs"] == 3 * 5 * (round(0.5 / r["h_zone"]) + 2) ** 2 and r["zone_h"]
    assert {f["quantity"] for f in doc["fits"]} == {"pbar", "P_centre", "liftoff_width",
                                                    "open_fraction"}  # fmt: skip


@pytest.mark.serial
def test_the_2d_benchmark_runs_the_family(tmp_path):
    """``plate2d_unilateral_rate.py``: one row per m with h_zone = zone/m and
    2 (m + bulk cells) cells along z, then the fits."""
    out = tmp_path / "p2"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "plate2d_unilateral_rate.py"), "--nx", "8",
         "--m", "4", "5", "6", "8", "--h-bulk", "1/4", "--samples", "50", "--out", str(out)],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    doc = json.loads(out.with_suffix(".json").read_text())
    assert [r["h_zone"] for r in doc["rows"]] == pytest.approx([0.125, 0.1, 0.5 / 6, 0.0625])
    assert [r["nz"] for r in doc["rows"]] == [2 * (m + 2) for m in (4, 5, 6, 8)]
    assert all(0.0 < r["liftoff"] < 0.5 for r in doc["rows"])
    assert {f["quantity"] for f in doc["fits"]} == {"pbar", "liftoff", "P_mid"}
