"""The one table shared by loop.c and Python (fe_frog/cloop/layout.py) and its build.

loop.c indexes the arrays it shares with Python by the names of the generated header
only, so a layout is changed in one place; the build is tagged with what it was built
from, so a stale build is never used.
"""

from __future__ import annotations

import dataclasses
import re

import pytest

from fe_frog.cloop import build as cloop
from fe_frog.cloop import layout as loop_layout
from fe_frog.engine.coupler import Snapshot, StepInfo

SHARED = r"\b(prm|lp|ctl|cnt|res|Sn|Sp|Y0s|Y1s|Ys|o|b)\[\d+\]"


def _defines(text: str) -> dict[str, str]:
    return dict(re.findall(r"^#define (\w+) (\S+)", text, re.M))


def test_the_header_gives_every_entry_its_index_in_the_table():
    defs = _defines(loop_layout.header())
    L = loop_layout
    tables = (("PRM", L.PRM), ("LP", L.LP), ("CTL", L.CTL), ("CNT", L.CNT), ("RES", L.RES),
              ("OUT", L.OUT), ("SB", L.SBUF), ("S", L.SNAPSHOT_SCALARS), ("SCHEME", L.SCHEMES),
              ("BODY", L.BODY_CODES))  # fmt: skip
    for prefix, table in tables:
        for i, name in enumerate(table):
            assert defs[f"{prefix}_{name.upper()}"] == str(i)
    assert defs["NS"] == str(len(loop_layout.SNAPSHOT_SCALARS))
    assert defs["OUT_COLS"] == str(len(loop_layout.OUT))
    assert float(defs["NEWTON_RTOL"]) == loop_layout.NEWTON_RTOL
    assert float(defs["RUNAWAY_ZDOT"]) == loop_layout.RUNAWAY_ZDOT
    status = re.search(r"enum \{ (.*) \};", loop_layout.header()).group(1)
    assert status.split(", ") == [f"{s} = {i}" for i, s in enumerate(loop_layout.STATUS)]


def test_the_c_sources_index_the_shared_arrays_by_name_and_use_fixed_width_integers():
    assert '#include "loop_layout.h"' in cloop.SOURCE.read_text()
    sources = sorted(cloop.SOURCE.parent.glob("*.c"))
    assert cloop.SOURCE in sources
    for path in sources:
        src = path.read_text()
        assert re.findall(SHARED, src) == [], path.name
        assert not re.search(r"\blong\b", src), path.name
    assert "int64_t *cnt" in cloop.SOURCE.read_text() and "long" not in cloop.CDEF


def test_the_layout_names_are_the_fields_python_reads():
    scalars = {f.name for f in dataclasses.fields(Snapshot)}
    assert set(loop_layout.SNAPSHOT_SCALARS) <= scalars
    # compiled.py builds StepInfo from the first columns of a row, in this order
    info = [f.name for f in dataclasses.fields(StepInfo)]
    assert list(loop_layout.OUT[:10]) == [n for n in info if n in loop_layout.OUT[:11]][:10]
    assert loop_layout.OUT[:11] == (
        "tau", "z", "zdot", "p", "theta_wall", "F", "friction_force", "applied_force", "dt",
        "energy_residual", "milestone",
    )  # fmt: skip


def test_the_loaded_loop_is_built_from_this_source():
    lib = cloop.library()
    if lib is None:
        pytest.skip(f"no compiled loop here: {cloop.error()}")
    ffi, c = lib
    assert ffi.string(c.fe_frog_loop_tag()).decode() == cloop.tag()


def test_a_stale_install_time_build_is_not_used(monkeypatch):
    # an extension built from another loop.c carries another tag: it is ignored
    class Stale:
        class ffi:
            @staticmethod
            def string(_):
                return b"0123456789abcdef"

        class lib:
            @staticmethod
            def fe_frog_loop_tag():
                return None

    monkeypatch.setattr(cloop.importlib, "import_module", lambda name: Stale)
    assert cloop._installed() is None
    monkeypatch.setattr(cloop, "tag", lambda: "0123456789abcdef")
    assert cloop._installed() == (Stale.ffi, Stale.lib)


def test_the_tag_follows_the_table(monkeypatch):
    before = cloop.tag()
    monkeypatch.setattr(loop_layout, "NEWTON_RTOL", 2e-14)
    assert cloop.tag() != before


def test_the_engine_modules_import_neither_the_scene_nor_the_coupler():
    # scene -> capabilities -> (cloop ->) loop_layout, parameters: no cycle, lazy imports too
    import ast
    from pathlib import Path

    import fe_frog

    here = Path(fe_frog.__file__).parent
    # loadcode translates formulas: expressions (the validation) imports parameters only
    allowed = {"fe_frog.cloop", "fe_frog.cloop.layout", "fe_frog.cloop.build",
               "fe_frog.core.parameters", "fe_frog.cloop.loadcode",
               "fe_frog.core.expressions"}  # fmt: skip
    for name in ("config/capabilities", "cloop/build", "cloop/layout", "cloop/loadcode"):
        tree = ast.parse((here / f"{name}.py").read_text())
        imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
        imported |= {a.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                     for a in node.names}  # fmt: skip
        ours = {m for m in imported if m and m.startswith("fe_frog")}
        assert ours <= allowed, (name, ours - allowed)


def test_importing_the_scene_imports_no_coupler_and_no_compiled_loop():
    import subprocess
    import sys

    code = ("import sys, fe_frog.config.scene; "
            "print(sorted(m for m in sys.modules if m.startswith('fe_frog')))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout  # fmt: skip
    assert "fe_frog.config.capabilities" in out
    for heavy in ("fe_frog.engine.coupler", "fe_frog.models.compiled", "fe_frog.cloop.build"):
        assert f"'{heavy}'" not in out
