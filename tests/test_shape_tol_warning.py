"""The ``shape_tol`` warning (fe_frog.analysis.validity, docs/plate3d.md §6).

The lazy flux shape of the plate models holds an in-plane mode of static gain G at up to
``shape_tol``/|1 − G| of P/p̄. The bound is checked against the floors the centre-mode
runs measured (docs/img/plate3d_centre_mode_rates.csv, ``benchmarks/
plate3d_centre_mode_rates.py``), and the warning against the boxes those runs found near
the stability margin.
"""

from __future__ import annotations

import csv

import pytest
from conftest import ROOT

from fe_frog.analysis.validity import SHAPE_GAIN_GAP, centre_mode_gain, shape_tol_warning
from fe_frog.config.scene import Scene

#: the unilateral box of the centre-mode runs (case 4, every face free)
BOX = {"model": "plate3d", "sides": "free", "ends": "free", "contact": "unilateral"}


def _box(W: float, H: float, **kw) -> Scene:
    return Scene.from_dict({**BOX, "width_aspect": W, "aspect": H, **kw})


def _floors():
    """(W, H, shape_tol, floor) of the decaying runs whose fit found a positive floor."""
    rows = csv.DictReader(open(ROOT / "docs" / "img" / "plate3d_centre_mode_rates.csv"))
    out = []
    for r in rows:
        if (r["regime"] == "decays" and r["uniform_flux"] == "0" and r["flux_gain"] == "1.0"
                and r["h_max"] == "1.0" and r["floor"] and float(r["floor"]) > 0.0):  # fmt: skip
            out.append((float(r["W_over_L"]), float(r["H_over_L"]), float(r["shape_tol"]),
                        float(r["floor"])))  # fmt: skip
    return out


def test_the_measured_floors_lie_below_the_bound():
    """Every floor the decaying runs settled at, at shape_tol 1e-4 and 1e-6, is at most
    shape_tol/|1 − G| (8 × 8 at both tolerances, 9 × 9, 10 × 10, 11 × 11, 20 × 8); the
    floors follow shape_tol (8 × 8: 1e-4 against 1e-6)."""
    rows = _floors()
    assert len(rows) >= 6 and {(8.0, 8.0, 1e-6), (8.0, 8.0, 1e-4)} <= {r[:3] for r in rows}
    for W, H, tol, floor in rows:
        _, G = centre_mode_gain(_box(W, H))
        assert floor <= tol / abs(1.0 - G), (W, H, tol, floor, G)
        assert floor > 0.05 * tol  # a floor of the lazy shape's size, not round-off


def test_the_warning_marks_the_boxes_near_the_margin():
    """Warned: the boxes measured near σ = 0 (11 × 11: −0.053, 12 × 12: +0.011, 20 × 10:
    about −0.007, 20 × 8, whose 1e-4 floor was 12 shape_tol). Not warned: boxes far from
    it (2 × 2, 4 × 4, 4 × 20) and 20 × 20, which grows fast (σ = +0.23)."""
    for W, H in ((11, 11), (12, 12), (20, 10), (20, 8)):
        w = shape_tol_warning(_box(W, H), None)
        assert w and w.startswith("warning: shape_tol:") and "shape_tol <=" in w, (W, H)
        _, G = centre_mode_gain(_box(W, H))
        assert abs(1.0 - G) < SHAPE_GAIN_GAP and f"{1e-4 / abs(1.0 - G):.2g}" in w
    for W, H in ((2, 2), (4, 4), (4, 20), (20, 20)):
        assert shape_tol_warning(_box(W, H), None) is None, (W, H)


def test_the_warning_follows_shape_tol_and_the_regime():
    """The bound scales with shape_tol; shape_tol = 0, a stick-slip run and walls beyond
    the paper's have no warning; the suggested shape_tol brings the bound to the given one."""
    box = _box(12, 12)
    _, G = centre_mode_gain(box)
    gap = abs(1.0 - G)
    w6 = shape_tol_warning(box.replace(shape_tol=1e-6), None)
    assert f"{1e-6 / gap:.2g} of P/p_bar" in w6 and f"shape_tol <= {1e-6 * gap:.1g}" in w6
    assert shape_tol_warning(box.replace(shape_tol=0.0), None) is None
    assert shape_tol_warning(box, "stick-slip") is None
    assert shape_tol_warning(box.replace(heat_partition=0.8), None) is None


@pytest.mark.serial
def test_a_run_near_the_margin_carries_the_warning(tmp_path):
    """A coarse 12 × 12 box run: the warning is printed and stored in summary.json; the
    4 × 4 box's run has none."""
    import json

    from conftest import run_cli

    for W, warned in ((12.0, True), (4.0, False)):
        out = tmp_path / f"w{W:g}"
        sets = [f"width_aspect={W}", f"aspect={W}", "sides='free'", "ends='free'",
                "plate_mesh='structured'", "cells=4", "mesh_ny=4", "mesh_nz=4",
                "tau_end=0.05", "dt=0.01", "adaptive=false", "fields=false",
                "error_estimate=false"]  # fmt: skip
        args = ["run", "--set", "model='plate3d'", *[a for s in sets for a in ("--set", s)],
                "--out", str(out)]  # fmt: skip
        r = run_cli(*args)
        assert r.returncode == 0, r.stderr[-2000:]
        ws = json.loads((out / "summary.json").read_text())["warnings"]
        assert any(w.startswith("warning: shape_tol:") for w in ws) is warned, ws
        assert ("warning: shape_tol:" in r.stderr) is warned
