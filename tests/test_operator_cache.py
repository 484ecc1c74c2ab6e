"""The compiled FE model's operators cached on disk (fe_frog.models.fe.operators).

A run whose operators come from the cache equals the run that built them, bit for bit,
on 1 and 2 ranks, and imports no DOLFINx; the key follows what the set-up reads; a
damaged entry is rebuilt; ``off`` writes nothing. The field maps the compiled model
writes its fields with equal DOLFINx's interpolations (the Function path of FieldWriter).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import h5py
import numpy as np
import pytest

from fe_frog.config.scene import Scene
from fe_frog.models.fe import operators
from fe_frog.models.fe.banded import Setups

BASE = {"model": "fe", "cells": 8, "degree": 2, "scheme": "sdirk2", "dt": 0.03125,
        "engine": "compiled", "tau_end": 6.0}  # fmt: skip


def _h5(path) -> dict:
    out = {}
    with h5py.File(path) as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[:])
                     if isinstance(obj, h5py.Dataset) else None)  # fmt: skip
    return out


def _counting(monkeypatch) -> list:
    """Count the DOLFINx builds of the banded operators."""
    from fe_frog.models.fe import extract

    calls = []
    real = extract.assemble
    monkeypatch.setattr(extract, "assemble", lambda *a: calls.append(1) or real(*a))
    return calls


@pytest.mark.mpi
@pytest.mark.parametrize("kw", [{}, {"Bi_gap": 0.5, "h_T": -2.0},
                                {"degree": 1, "mass": "consistent", "pressure": "eq9"}])
def test_a_run_from_the_cache_equals_the_run_that_built_it(comm, shared_tmp, monkeypatch, kw):
    from fe_frog.run import run_scene

    monkeypatch.setenv("FE_FROG_OPERATOR_CACHE", str(shared_tmp / "cache"))
    built = _counting(monkeypatch)
    scene = Scene.from_dict({**BASE, **kw})
    runs = [run_scene(comm, scene, shared_tmp / f"r{i}", progress=False) for i in range(2)]
    assert len(built) == 1  # the second run read the cache
    if comm.rank == 0:
        assert len(list((shared_tmp / "cache").glob("*.npz"))) == 1
        a, b = (shared_tmp / "r0", shared_tmp / "r1")
        assert (a / "timeseries.csv").read_bytes() == (b / "timeseries.csv").read_bytes()
        fa, fb = _h5(a / "fields.h5"), _h5(b / "fields.h5")
        assert fa.keys() == fb.keys() and len(fa) > 6
        assert all(np.array_equal(fa[k], fb[k]) for k in fa)
        with np.load(a / "checkpoint.npz") as ca, np.load(b / "checkpoint.npz") as cb:
            assert all(np.array_equal(ca[k], cb[k]) for k in ca.files if k != "meta")
    assert runs[0]["diagnostics"] == runs[1]["diagnostics"]


@pytest.mark.serial
def test_a_cached_run_imports_no_dolfinx(tmp_path):
    """The second `fe-frog run` of a scene: no DOLFINx module, and every file written."""
    env = {**os.environ, "FE_FROG_OPERATOR_CACHE": str(tmp_path / "cache")}
    code = ("import sys; from fe_frog.cli import main\n"
            "try:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'dolfinx', 'petsc4py', "
            "'ufl', 'basix', 'ffcx'}))")  # fmt: skip
    args = ["run", "--set", "tau_end=4", "--set", "plots=false"]
    seen = []
    for i in range(2):
        res = subprocess.run([sys.executable, "-c", code, *args, "--out", str(tmp_path / str(i))],
                             capture_output=True, text=True, env=env, timeout=300)  # fmt: skip
        assert res.returncode == 0, res.stderr
        seen.append(res.stdout.strip().splitlines()[-1])
    assert seen[0] != "[]" and seen[1] == "[]", seen  # the first run built them with DOLFINx
    summary = json.loads((tmp_path / "1" / "summary.json").read_text())
    assert summary["model"]["name"] == "fe" and (tmp_path / "1" / "fields.xdmf").is_file()
    assert _h5(tmp_path / "1" / "fields.h5").keys() == _h5(tmp_path / "0" / "fields.h5").keys()


def test_the_key_follows_what_the_set_up_reads():
    base = Scene.from_dict(BASE)
    key = operators.cache_key(Setups.key(base, True), 1)
    assert key == operators.cache_key(Setups.key(base.replace(eps1=900.0, m0=0.2), True), 1)
    others = [operators.cache_key(Setups.key(base, False), 1),
              operators.cache_key(Setups.key(base, True), 2)]  # fmt: skip
    others += [operators.cache_key(Setups.key(base.replace(**kw), True), 1)
               for kw in ({"Bi": 4.0}, {"cells": 16}, {"degree": 1}, {"mass": "consistent"},
                          {"theta0": "0.1*x"}, {"contact": "bilateral"})]  # fmt: skip
    assert len({key, *others}) == len(others) + 1


def test_a_damaged_entry_is_rebuilt_and_off_writes_nothing(tmp_path, monkeypatch, comm):
    from fe_frog.cloop import build as cloop
    from fe_frog.models.fe.banded import BandedFEThermal

    if comm.size > 1:
        pytest.skip("one rank's cache directory")
    from mpi4py import MPI

    scene = Scene.from_dict(BASE)
    lib = cloop.load(MPI.COMM_SELF)[0]
    built = _counting(monkeypatch)
    monkeypatch.setenv("FE_FROG_OPERATOR_CACHE", "off")
    ref = BandedFEThermal.build(MPI.COMM_SELF, scene, True, lib)
    assert not (tmp_path / "c").exists() and len(built) == 1
    monkeypatch.setenv("FE_FROG_OPERATOR_CACHE", str(tmp_path / "c"))
    path = tmp_path / "c" / f"{operators.cache_key(Setups.key(scene, True), 1)}.npz"
    path.parent.mkdir()
    path.write_bytes(b"not an npz file")
    th = BandedFEThermal.build(MPI.COMM_SELF, scene, True, lib)
    assert len(built) == 2 and th.fe is not None  # rebuilt, and the entry replaced:
    again = BandedFEThermal.build(MPI.COMM_SELF, scene, True, lib)
    assert len(built) == 2 and again.fe is None
    for name in ("Kb", "Mb", "vec", "bR", "theta0", "x"):
        assert np.array_equal(getattr(again.ops, name), getattr(ref.ops, name)), name
    assert again.ops.maps.keys() == ref.ops.maps.keys()
    assert all(np.array_equal(again.ops.maps[k], ref.ops.maps[k]) for k in ref.ops.maps)
    for t in (ref, th, again):
        t.destroy()


@pytest.mark.mpi
@pytest.mark.parametrize("degree", [1, 2])
@pytest.mark.parametrize("free", [False, True])
def test_the_field_maps_are_dolfinx_interpolations(comm, degree, free, tmp_path):
    """field_values(Θ) = FieldWriter's Function path (update_fields, P1/DG0 interpolation)."""
    from fe_frog.models import make_coupler
    from fe_frog.output.fields import FieldWriter

    model = make_coupler(comm, Scene.from_dict({**BASE, "degree": degree}))
    rng = np.random.default_rng(3)
    theta = comm.bcast(rng.normal(size=model.th.n), root=0)
    model.now.theta[:] = theta
    model.contact_open = free

    class Functions:  # the model without its field maps: FieldWriter takes DOLFINx's path
        field_values = None

        def __getattr__(self, name):
            return getattr(model, name)

    writer = FieldWriter(Functions(), tmp_path / f"f{comm.rank}.xdmf")
    want = writer._values()
    writer.close()
    got = model.field_values()
    if comm.rank == 0:
        for k in ("theta", "u", "sigma_xx"):
            # σ_xx = u_x − θ is a difference of terms of θ's size (0 in the free P1 plate)
            scale = max(np.max(np.abs(want[k])), np.max(np.abs(want["theta"])))
            # observed: ≤ 2.2e-16 relative to that scale (P1 and P2, held and open)
            assert np.max(np.abs(got[k] - want[k])) <= 4e-15 * scale, k
        assert np.array_equal(model.field_points()[0], np.sort(model.field_points()[0]))
    model.destroy()
