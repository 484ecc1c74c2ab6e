"""Scenes as data: defaults, validation, overrides, TOML round trip, safe formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fe_frog.config.scene import SPEC, Scene, parse_set
from fe_frog.core.expressions import Expression, parse_load
from fe_frog.core.parameters import ParameterError


def test_default_scene_is_case_4():
    s = Scene.default()
    g = s.groups
    # the paper's fourth case, from rest with θ = 0, τ ∈ [0, 40] (paper notes §9)
    assert g["m0"] == 0.14 and g["Bi"] == 5.0 and g["eps1"] == 800.0
    assert g["gamma"] == pytest.approx(1.868, abs=5e-4)
    assert s["theta0"] == 0.0 and s["z0"] == 0.0 and s["zdot0"] == 0.0
    assert s["tau_end"] == 40.0
    assert s.h_T(0.0) == 0.0 and s.h_T(1e-9) == 1.0  # unit steps, paper notes §9


def test_set_overrides_the_paper_symbols():
    s = Scene.default([parse_set(x) for x in ("eps1=400", "Bi=2.5", "m0=0.1", "gamma=1.5",
                                              "tau_end=12", "cells=16", "groups.eps1=300")])
    assert (s.groups["eps1"], s.groups["Bi"], s.groups["m0"]) == (300.0, 2.5, 0.1)
    assert s.groups["gamma"] == pytest.approx(1.5)
    assert s["tau_end"] == 12.0 and s["cells"] == 16


@pytest.mark.parametrize(
    ("items", "needle"),
    [
        ({"epsl": 3.0}, "unknown scene key 'epsl'; did you mean 'eps1'"),
        ({"groups": {"tau_end": 3.0}}, r"belongs in \[time\]"),
        ({"gruops": {"eps1": 3.0}}, r"unknown scene section \[gruops\]"),
        ({"nu1": 0.5}, r"nu1 = 0.5 is outside its allowed range \(-1, 0.5\)"),
        ({"cells": 0}, r"cells = 0 is outside its allowed range \[1, 10000000\]"),
        ({"degree": 3}, r"degree = 3 is outside"),
        ({"cells": 2.5}, "cells must be an integer"),
        ({"scheme": "cn"}, "scheme = 'cn' is not allowed"),
        ({"dt": 50.0}, "dt = 50 is outside its allowed range"),
        ({"eps0": 0.0}, "eps0"),
        ({"tau_end": math.inf}, "tau_end must be finite"),
        ({"F0": 0.01}, "F0"),
        ({"h_T": "1 - exp(-t)"}, "unknown name 't'"),
        ({"h_T": "__import__('os')"}, "h_T"),
        ({"theta0": "x.real"}, "theta0"),
        ({"theta0": "1/x"}, "theta0"),
        ({"adaptive": True, "scheme": "bdf2"}, "adaptive = true needs scheme = 'sdirk2'"),
        ({"drive": "velocity"}, "zdot_drive"),
        ({"m": 1e9, "eps1": 10.0}, "either m"),
        ({"law": "table"}, "table"),
        ({"adaptive": 1}, "adaptive must be true or false"),
    ],
)
def test_bad_scenes_name_the_parameter(items, needle):
    with pytest.raises(ParameterError, match=needle):
        Scene.from_dict(items)


def test_toml_round_trip(tmp_path):
    s = Scene.default([("eps1", 555.0), ("theta0", "0.5*(1 - x**2)"), ("h_F", "1 - exp(-tau)")])
    path = tmp_path / "s.toml"
    path.write_text(s.to_toml())
    t = Scene.from_toml(path)
    # defaults become explicit values, so compare the resolved scenes
    assert t.resolved() == s.resolved()
    assert t.to_toml().split('\n', 1)[1] == s.to_toml().split('\n', 1)[1]
    assert t.groups == pytest.approx(s.groups)
    # the SI form is loadable too, and gives the same groups
    u = Scene.from_dict({"m": s.params.m, "alpha_T": s.params.alpha_T, "F_star": s.params.F_star})
    assert u.groups["eps1"] == pytest.approx(555.0)


#: strings TOML must escape (newline, tab, quotes, backslash, other control characters)
#: and Unicode it may hold as is
AWKWARD = 'a "quoted" \\path\\ with\nnewline,\ttab, \r\x01\x1f\x7f and ε1 ∆ 😀 \u00e9'


def _round_trip(tmp_path, s: Scene) -> Scene:
    import tomllib

    text = s.to_toml()
    tomllib.loads(text)  # valid TOML, else this raises
    path = tmp_path / "scene.toml"
    path.write_text(text, encoding="utf-8")
    return Scene.from_toml(path)


@pytest.mark.parametrize(
    "items",
    [
        [],
        # an expression over two lines (Python continues it inside the parentheses)
        [("h_F", "(1 +\n 0*tau)"), ("theta0", "0.5*(1 -\tx**2)")],
        # a free string value: the friction table path (read only with law = "table")
        [("table", AWKWARD)],
        [("outputs", ["series"]), ("accuracy_rtol", 1e-3), ("mesh_cell", "quadrilateral")],
    ],
    ids=["default", "multi-line formulas", "awkward string", "lists and optionals"],
)
def test_to_toml_round_trips_every_value(tmp_path, items):
    s = Scene.default(items)
    t = _round_trip(tmp_path, s)
    assert t.resolved() == s.resolved()  # defaults become explicit values
    assert t.to_toml().split("\n", 1)[1] == s.to_toml().split("\n", 1)[1]
    for name, value in items:
        assert t.values[name] == value  # the string itself, not an escaped form of it


def test_to_toml_round_trips_every_builtin_scene(tmp_path):
    from fe_frog.config.scene import builtin_scenes

    names = builtin_scenes()
    assert "case4" in names
    for name in names:
        s = Scene.from_toml(name)
        assert _round_trip(tmp_path, s).resolved() == s.resolved(), name


def test_to_toml_header_comment_stays_one_line(tmp_path):
    """The source (a path may hold a newline) is escaped in the header comment."""
    s = Scene(Scene.default().values, source="dir\nname = 1\n[x]\n.toml")
    assert _round_trip(tmp_path, s).resolved() == s.resolved()
    assert s.to_toml().splitlines()[0].startswith("# fe_frog scene (from: dir\\nname")


def test_from_toml_errors(tmp_path):
    with pytest.raises(ParameterError, match="scene file not found"):
        Scene.from_toml(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[groups\neps1 = ")
    with pytest.raises(ParameterError, match="not valid TOML"):
        Scene.from_toml(bad)


def test_every_key_has_a_valid_default():
    s = Scene.default()
    assert set(s.values) == set(SPEC)


def test_expressions():
    e = Expression("0.5*(1 - x**2) + heaviside(x)", "x", "theta0")
    assert e(0.5) == pytest.approx(0.375 + 1.0)
    assert np.allclose(e.array(np.array([-1.0, 0.0, 1.0])), [0.0, 0.5, 1.0])
    f, desc = parse_load("h_F", 0.7)
    assert f(123.0) == 0.7 and desc == "0.7"
    with pytest.raises(ParameterError, match="h_F"):
        parse_load("h_F", "1/(tau - 0.5)")  # infinite at a sample time
    with pytest.raises(ParameterError, match="only"):
        Expression("open('x')", "x", "theta0")
