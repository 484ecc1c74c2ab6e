"""The gmsh box's ``.msh`` cache and ``fe-frog mesh`` for plate3d scenes (issue 18).

Checked: a box read from the cache is the meshed one (the same nodes, cells and facet
tags, compared in a canonical order: a binary ``.msh`` keeps every bit), and the builder
is not called when a valid file is there; the key changes with every key that shapes the
mesh and with nothing else; a truncated file, or one without its checksum, is not used;
``fe-frog mesh`` writes the files for a plate3d scene and keeps them on a second call; two
ranks read the cached box and agree with serial. Coarse boxes (h = 0.4): < 1 s of meshing.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest
from conftest import run_cli

from fe_frog import cli
from fe_frog.config.scene import Scene
from fe_frog.models.plate2d.mesh import cache_file_ok, gmsh_cached, write_mesh_files, write_msh
from fe_frog.models.plate3d import mesh as box_mod
from fe_frog.models.plate3d.mesh import BoxMeshSpec, gmsh_box
from fe_frog.models.plate3d.model import box_mesh, box_spec

SPEC = BoxMeshSpec(1.0, 1.5, h=0.4, h_corner=0.2)
#: the scene whose box is SPEC (the keys of tests/test_plate3d.py's gmsh box)
SCENE = {"model": "plate3d", "aspect": 1.0, "width_aspect": 1.5, "mesh_h": 0.4,
         "mesh_h_corner": 0.2}  # fmt: skip


def _canonical(msh, ft, comm=None):
    """Owned nodes, cells (as vertex coordinates) and tagged facets (midpoint + tag),
    gathered on rank 0 and sorted: equal for the same mesh on any ranks and ordering."""
    from dolfinx import mesh as dmesh

    tdim = msh.topology.dim
    fdim = tdim - 1
    x = msh.geometry.x
    nodes = x[: msh.geometry.index_map().size_local]
    ncell = msh.topology.index_map(tdim).size_local
    cells = x[msh.geometry.dofmaps[0][:ncell]]  # (cells, 4, 3)
    order = np.lexsort(cells.transpose(2, 0, 1)[::-1], axis=-1)  # each cell's vertices sorted
    cells = np.take_along_axis(cells, order[..., None], axis=1).reshape(ncell, -1)
    owned = ft.indices < msh.topology.index_map(fdim).size_local
    mid = dmesh.compute_midpoints(msh, fdim, ft.indices[owned])
    facets = np.column_stack([mid, ft.values[owned]])
    parts = [nodes, cells, facets]
    if comm is not None and comm.size > 1:
        parts = [comm.gather(p, root=0) for p in parts]
        if comm.rank != 0:
            return None
        parts = [np.concatenate(p) for p in parts]
    return [p[np.lexsort(p.T[::-1])] for p in parts]


def _assert_same(a, b):
    for pa, pb in zip(a, b, strict=True):
        assert pa.shape == pb.shape
        np.testing.assert_array_equal(pa, pb)  # bit for bit: the cache file is binary


def _no_build(self):
    raise AssertionError("meshed, not read from the cache")


def test_the_cached_box_is_the_meshed_box_and_is_read_not_meshed(tmp_path, monkeypatch):
    write_msh(SPEC, tmp_path / (SPEC.key() + ".msh"))
    assert cache_file_ok(tmp_path / (SPEC.key() + ".msh"))
    meshed = _canonical(*gmsh_cached(MPI.COMM_SELF, SPEC, cache_dir=tmp_path / "none"))
    monkeypatch.setattr(BoxMeshSpec, "build", _no_build)
    read = _canonical(*gmsh_box(MPI.COMM_SELF, 1.0, 1.5, h=0.4, h_corner=0.2,
                                cache_dir=tmp_path))  # fmt: skip
    _assert_same(read, meshed)
    assert len(meshed[1]) > 100 and set(np.unique(meshed[2][:, 3])) == {1, 2, 3, 4, 5, 6}
    # a run's box (box_mesh of the scene) reads the default cache folder
    monkeypatch.setenv("FE_FROG_MESH_CACHE", str(tmp_path))
    _assert_same(_canonical(*box_mesh(MPI.COMM_SELF, Scene.from_dict(SCENE))), meshed)


def test_the_key_changes_with_each_mesh_shaping_key_and_no_other(monkeypatch):
    base = box_spec(Scene.from_dict(SCENE))
    assert base == SPEC
    shaping = [{"aspect": 1.5}, {"width_aspect": 2.0}, {"mesh_h": 0.3}, {"mesh_h_corner": 0.1},
               {"mesh_h_wall": 0.3}, {"W": 0.012, "width_aspect": None}, {"H": 0.02}]  # fmt: skip
    keys = {base.key()}
    for over in shaping:
        sc = {**SCENE, **over}
        if "H" in sc:
            sc.pop("aspect")
        keys.add(box_spec(Scene.from_dict({k: v for k, v in sc.items() if v is not None})).key())
    assert len(keys) == 1 + len(shaping)
    others = [{"eps1": 400.0}, {"sides": "constrained"}, {"ends": "constrained"},
              {"contact": "bilateral"}, {"cells": 4}, {"mesh_ny": 3}]  # fmt: skip
    for over in others:
        assert box_spec(Scene.from_dict({**SCENE, **over})).key() == base.key(), over
    # fields of the spec that are not scene keys, and the generator version
    assert BoxMeshSpec(1.0, 1.5, 0.4, 0.2, grading=0.3).key() != base.key()
    key = base.key()
    monkeypatch.setattr(box_mod, "_BOX_VERSION", box_mod._BOX_VERSION + 1)
    assert SPEC.key() != key


def test_a_truncated_or_unchecked_cache_file_is_not_used(tmp_path, monkeypatch):
    path = tmp_path / (SPEC.key() + ".msh")
    write_msh(SPEC, path)
    meshed = _canonical(*gmsh_cached(MPI.COMM_SELF, SPEC, cache_dir=tmp_path / "none"))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # a writer killed half way (not os.replace)
    calls = []
    real = BoxMeshSpec.build
    monkeypatch.setattr(BoxMeshSpec, "build", lambda self: calls.append(1) or real(self))
    with pytest.warns(UserWarning, match=f"{path.name} does not match its checksum"):
        got = _canonical(*gmsh_cached(MPI.COMM_SELF, SPEC, cache_dir=tmp_path))
    assert calls == [1]  # meshed afresh
    _assert_same(got, meshed)
    # fe-frog mesh's writer replaces the damaged file
    with pytest.warns(UserWarning, match="truncated or damaged"):
        _, _, stats = write_mesh_files(SPEC, tmp_path)
    assert not stats["cached"] and cache_file_ok(path) and path.read_bytes() == data
    path.with_name(path.name + ".sha256").unlink()  # a file without its checksum
    with pytest.warns(UserWarning, match="has no checksum file"):
        assert not cache_file_ok(path)
    assert not list(tmp_path.glob(".*tmp*"))  # no temporary files left behind


@pytest.mark.parametrize("over", [{"plate_mesh": "structured"},
                                  {"model": "plate2d", "plate_mesh": "structured"}])  # fmt: skip
def test_cli_mesh_rejects_a_scene_without_a_gmsh_mesh(tmp_path, capsys, over):
    sets = [f"{k}={v!r}" for k, v in {**SCENE, **over}.items()]
    if over.get("model") == "plate2d":
        sets = [s for s in sets if not s.startswith("width_aspect")]
    args = ["mesh", *[a for s in sets for a in ("--set", s)], "--out", str(tmp_path)]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert "plate_mesh = 'structured'" in err and "model = " in err
    assert not list(tmp_path.iterdir())


@pytest.mark.serial
def test_cli_mesh_writes_the_plate3d_box_and_keeps_it(tmp_path):
    sets = [a for k, v in SCENE.items() for a in ("--set", f"{k}={v!r}")]
    r = run_cli("mesh", *sets, "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    path = tmp_path / (SPEC.key() + ".msh")
    assert r.stdout.startswith(f"wrote {path}") and "'vertices'" in r.stdout
    for suffix in (".msh.sha256", ".xdmf", ".h5"):
        assert path.with_name(SPEC.key() + suffix).is_file()
    assert cache_file_ok(path)
    stamp = path.stat().st_mtime_ns
    r = run_cli("mesh", *sets, "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"read the cached {path}")
    assert path.stat().st_mtime_ns == stamp  # read, not written again
    r = run_cli("mesh", *sets, "--out", str(tmp_path), "--force")
    assert r.returncode == 0 and r.stdout.startswith(f"wrote {path}")


@pytest.mark.mpi
def test_ranks_read_the_cached_box_and_agree_with_serial(comm, shared_tmp, monkeypatch):
    if comm.rank == 0:
        write_msh(SPEC, shared_tmp / (SPEC.key() + ".msh"))
        serial = _canonical(*gmsh_cached(MPI.COMM_SELF, SPEC, cache_dir=shared_tmp / "none"))
    comm.barrier()
    monkeypatch.setattr(BoxMeshSpec, "build", _no_build)
    msh, ft = gmsh_cached(comm, SPEC, cache_dir=shared_tmp)
    assert comm.allreduce(msh.topology.index_map(3).size_local, op=MPI.SUM) > 100
    got = _canonical(msh, ft, comm)
    if comm.rank == 0:
        _assert_same(got, serial)
