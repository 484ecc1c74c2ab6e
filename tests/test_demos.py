"""Demos are tests: each runs serially and under mpirun -n 2 at a small size."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, VENV_BIN

pytestmark = pytest.mark.serial

SMALL = {
    "default_scene.py": ["--set", "tau_end=6", "--set", "cells=16"],
}


def _env():
    base = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "HYDRA"))}
    return {**base, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}


@pytest.mark.parametrize("np", [1, 2])
@pytest.mark.parametrize("demo", sorted(SMALL))
def test_demo(tmp_path, demo, np):
    cmd = [sys.executable, str(ROOT / "demos" / demo), "--out", str(tmp_path), *SMALL[demo]]
    if np > 1:
        cmd = [str(VENV_BIN / "mpirun"), "-n", str(np), *cmd]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=_env())
    assert res.returncode == 0, res.stderr
    assert "regime" in res.stdout
    summary = json.loads((Path(tmp_path) / "summary.json").read_text())
    assert summary["provenance"]["mpi_size"] == np
