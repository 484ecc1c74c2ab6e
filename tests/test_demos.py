"""Demos are tests: each runs serially and under mpirun -n 2 at a small size.

The plate demos are run by tests/test_plate2d.py, regime_map.py by tests/test_sweep.py
and bifurcation.py by tests/test_shooting.py; the rest are here.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, VENV_BIN

pytestmark = pytest.mark.serial

#: demo -> (small arguments, expected output file, slow?)
DEMOS = {
    "default_scene.py": (["--set", "tau_end=6", "--set", "cells=16"], "summary.json", False),
    "stability_figures.py": (["--n-Bi", "19"], "fig4_eps_tilde.png", False),
    "convergence_study.py": (["--quick"], "convergence.json", True),
}


def _env():
    base = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "HYDRA"))}
    return {**base, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}


def _cases():
    for demo, (_, _, slow) in sorted(DEMOS.items()):
        for np in (1, 2):
            marks = [pytest.mark.slow] if slow else []
            yield pytest.param(demo, np, marks=marks, id=f"{demo}-{np}")


@pytest.mark.parametrize(("demo", "np"), list(_cases()))
def test_demo(tmp_path, demo, np):
    args, product, _ = DEMOS[demo]
    cmd = [sys.executable, str(ROOT / "demos" / demo), "--out", str(tmp_path), *args]
    if np > 1:
        cmd = [str(VENV_BIN / "mpirun"), "-n", str(np), *cmd]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, env=_env())
    assert res.returncode == 0, res.stderr[-3000:]
    assert (Path(tmp_path) / product).is_file()
    if demo == "default_scene.py":
        assert "regime" in res.stdout
        summary = json.loads((Path(tmp_path) / "summary.json").read_text())
        assert summary["provenance"]["mpi_size"] == np


def _gallery() -> tuple[str, ...]:
    """tools/figures.py's list of the gallery's images (docs/gallery.md, and the README's)."""
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        from figures import GALLERY
    finally:
        sys.path.pop(0)
    return GALLERY


def test_every_gallery_image_is_drawn_by_make_figures():
    """docs/gallery.md shows exactly tools/figures.py's list, the README's figure is one of
    them, and every image exists (so `make figures` redraws every picture the docs show)."""
    import re

    GALLERY = _gallery()
    page = set(re.findall(r"\]\(img/([\w.-]+\.png)\)", (ROOT / "docs" / "gallery.md").read_text()))
    readme = set(re.findall(r"\]\(docs/img/([\w.-]+\.png)\)", (ROOT / "README.md").read_text()))
    assert page == set(GALLERY)
    assert readme and readme <= page
    assert all((ROOT / "docs" / "img" / name).is_file() for name in page)


@pytest.mark.slow
@pytest.mark.serial  # spawns its own processes
def test_make_figures_quick_draws_the_whole_gallery(tmp_path):
    """tools/figures.py --quick (the smoke run of `make figures`) draws every gallery image."""
    GALLERY = _gallery()
    res = subprocess.run([sys.executable, str(ROOT / "tools" / "figures.py"), "--quick",
                          "--out", str(tmp_path), "--work", str(tmp_path / "work")],
                         capture_output=True, text=True, timeout=1800)  # fmt: skip
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    missing = [name for name in GALLERY if not (tmp_path / name).is_file()]
    assert not missing, missing
