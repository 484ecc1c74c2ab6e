"""The shipped scenes (fe_frog/config/scenes) do what their comments and section 5 say."""

from __future__ import annotations

import pytest

from fe_frog.analysis import stability
from fe_frog.config.scene import Scene, builtin_scenes
from fe_frog.studies.verification import cycle_metrics

# regime from rest, and for steady sliding the v_st of (33) it must reach
EXPECTED = {
    "case1": ("steady sliding", 101.1),  # section 5: v_st = 101.1
    "case2": ("steady sliding", 87.1),  # the upper of three states, v_st = 87.1
    "case3": ("rest", None),  # only the regularized rest state
    "case4": ("stick-slip", None),  # eps1 = 800 > eps~ = 586.5
    "case4_damped": ("steady sliding", 27.8),  # eps1 = 400, s = -0.118 +- 1.06i
    "case4_bistable": ("stick-slip", None),  # eps1 = 500 < eps~, from rest (paper notes §13)
    "default": ("stick-slip", None),  # case 4, planned for rtol = 1e-3 (model = auto)
    "paper": ("stick-slip", None),  # case 4 at 64 P1 cells, BDF2, dt = 2e-3
}


def test_every_builtin_scene_is_listed():
    assert sorted(EXPECTED) == builtin_scenes()


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_builtin_scene_regime(comm, name):
    scene = Scene.from_toml(name, [("outputs", ["series"]), ("cells", 16)])
    m = cycle_metrics(comm, scene)
    regime, v_paper = EXPECTED[name]
    assert m["regime"] == regime
    if v_paper is not None:
        g = scene.groups
        states = stability.stationary_solutions(scene.friction, m0=g["m0"], Bi=g["Bi"],
                                                gamma=g["gamma"])  # fmt: skip
        v_st = min((s.v_st for s in states), key=lambda v: abs(v - v_paper))
        assert v_st == pytest.approx(v_paper, abs=0.05)  # the paper's printed digits
        assert m["zdot_max"] == pytest.approx(v_st, rel=1e-3)  # the FE run got there
