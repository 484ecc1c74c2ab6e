"""What a sweep shares between its points, and that sharing changes no result.

The FE points of one discretization share one set-up (:class:`fe_frog.models.fe.banded.
Setups`), 1-D points that differ only in eps1, m0 or gamma share one plan
(:data:`fe_frog.studies.sweep.spec.PLAN_FREE_KEYS`), and a torn point record reads as
missing, so resume computes that point again.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest

from fe_frog.config.scene import Scene
from fe_frog.models import make_coupler
from fe_frog.models.fe.banded import SETUP_KEYS, BandedFEThermal, Setups
from fe_frog.studies.sweep import read_table, run_sweep, sweep_from_dict

BASE = {"model": "fe", "cells": 8, "degree": 2, "scheme": "sdirk2", "dt": 0.03125,
        "tau_end": 8.0, "outputs": ["series"], "plots": False, "checkpoint": False}  # fmt: skip
ROW = ("tau", "z", "zdot", "p", "theta_wall", "F", "energy_residual", "stick", "contact")


def _series(model) -> np.ndarray:
    return np.array([[float(getattr(i, k)) for k in ROW] for i in model.evolve()])


def test_scenes_of_one_discretization_share_a_set_up_and_give_fresh_results():
    """A shared set-up is handed out fresh: each run equals a model built alone, bit for bit."""
    setups = Setups()
    scenes = [
        {"eps1": 600.0},
        {"eps1": 800.0, "m0": 0.2, "dt": 0.02, "tau_end": 6.0},  # another step: other factors
        {"eps1": 800.0, "theta0": "1.0 + 0.1*x"},  # θ0 is the set-up's: a new one
        {"eps1": 700.0, "theta0": "1.0 + 0.1*x", "h_T": "1.0 + 0.2*sin(tau)"},
        {"eps1": 700.0, "Bi": 4.0},  # the operator K + Bi B: a new one
    ]
    backends = []
    for kw in scenes:
        scene = Scene.from_dict({**BASE, **kw})
        shared = make_coupler(MPI.COMM_SELF, scene, setups=setups)
        alone = make_coupler(MPI.COMM_SELF, scene)
        assert isinstance(shared.th, BandedFEThermal)
        assert np.array_equal(_series(shared), _series(alone))
        assert shared.now.theta.tolist() == alone.now.theta.tolist()
        assert shared.operators_built() == alone.operators_built()
        backends.append(shared.th)
        shared.destroy()  # keeps the shared backend
        alone.destroy()
    assert backends[1] is backends[0] and backends[3] is backends[2]
    assert backends[2] is not backends[0] and backends[4] is not backends[3]
    setups.close()


class _Reads(dict):
    """A dict that records the keys read."""

    def __init__(self, data: dict, seen: set) -> None:
        super().__init__(data)
        self.seen = seen

    def __getitem__(self, key):
        self.seen.add(key)
        return super().__getitem__(key)

    def get(self, key, default=None):
        self.seen.add(key)
        return super().get(key, default)

    def __contains__(self, key) -> bool:
        self.seen.add(key)
        return super().__contains__(key)


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"Bi_gap": 0.5, "theta0": "0.5 + 0.2*x", "h_T": -0.5},
        {"pressure": "reaction", "mass": "consistent", "degree": 1},
    ],
)
def test_the_set_up_reads_only_its_keys(monkeypatch, kw):
    """The FE set-up reads SETUP_KEYS and Bi only: what Setups compares before sharing it.

    Recorded while the set-up is built, sets θ0, solves stages (the gap operator's too),
    writes fields and describes itself.
    """
    from fe_frog.cloop import build as cloop

    scene = Scene.from_dict({**BASE, **kw})
    seen: set = set()
    groups = Scene.groups.fget
    monkeypatch.setattr(Scene, "groups", property(lambda s: _Reads(groups(s), seen)))
    scene.values = _Reads(scene.values, seen)
    th = BandedFEThermal.build(MPI.COMM_SELF, scene, True, cloop.load(MPI.COMM_SELF)[0])
    x, out = th.vector(), th.vector()
    th.set_initial(x)
    th.stage_hom(0.01, x, 1.0, out, keep=True)
    th.unit(0.01, keep=True)
    if th._Kb_gap is not None:
        th.stage_hom_open(0.01, x, 1.0, out, keep=True)
    th.update_fields(x)
    th.field_values(x, free=True)
    th.describe()
    th.destroy()
    assert seen <= {*SETUP_KEYS, "Bi"}, sorted(seen - {*SETUP_KEYS, "Bi"})
    assert {"cells", "degree", "Bi"} <= seen


def test_points_that_differ_only_in_the_groups_share_one_plan(monkeypatch):
    """The planner's choice and cost do not depend on eps1, m0, gamma: one plan per sweep."""
    from fe_frog.analysis import planner

    base = Scene.default()
    plans = [planner.plan_scene(base.replace(model="auto", tau_end=100.0, **kw))
             for kw in ({"eps1": 450.0}, {"eps1": 900.0, "m0": 0.2}, {"gamma": 0.5})]  # fmt: skip
    assert all(p.choice == plans[0].choice for p in plans)
    assert all(p.predicted_solve_s == plans[0].predicted_solve_s for p in plans)
    calls = []
    plan_scene = planner.plan_scene
    monkeypatch.setattr(planner, "plan_scene", lambda s, **k: calls.append(1) or plan_scene(s, **k))
    spec = sweep_from_dict({"sweep": {"model": "auto", "tau_end": 100.0, "grid": {
        "Bi": [4.0, 5.0], "eps1": [450.0, 600.0, 900.0]}}}, source="test")  # fmt: skip
    assert len(calls) == 2  # one per Bi
    for pt in spec.points:  # the plan each point would get alone
        alone = plan_scene(base.replace(**pt.params, model="auto", tau_end=100.0))
        assert pt.planned == {**alone.choice}


@pytest.mark.mpi
def test_a_sweep_of_fe_points_builds_one_set_up(comm, shared_tmp, monkeypatch):
    """One set-up per group for the sweep; the points' results are single runs' results."""
    from fe_frog.run import run_scene

    built = []
    init = BandedFEThermal.__init__
    monkeypatch.setattr(BandedFEThermal, "__init__",
                        lambda self, *a, **k: built.append(1) or init(self, *a, **k))  # fmt: skip
    spec = sweep_from_dict({"sweep": {"model": "auto", "tau_end": 40.0,
                                      "grid": {"eps1": [600.0, 750.0, 900.0]}}},
                           source="test")  # fmt: skip
    assert spec.points[0].scene["model"] == "fe"
    res = run_sweep(comm, spec, shared_tmp / "sw", progress=False)
    assert res["completed"] == 3
    assert len(built) == 1  # every group runs its points on one set-up
    if comm.rank == 0:
        rows = {r["eps1"]: r for r in read_table(res["table"])}
        for pt in spec.points[::2]:
            d = run_scene(MPI.COMM_SELF, pt.scene, shared_tmp / pt.id, progress=False)
            r = rows[pt.params["eps1"]]
            assert (r["regime"], r["period"]) == (d["diagnostics"]["regime"],
                                                  d["diagnostics"].get("period"))  # fmt: skip
            assert r["zdot_max"] == d["diagnostics"]["amplitudes"]["zdot_max"]
            assert r["p_min"] == d["diagnostics"]["amplitudes"]["p_min"]


@pytest.mark.mpi
def test_a_torn_record_is_missing_and_resume_computes_it_again(comm, shared_tmp):
    spec = sweep_from_dict({"sweep": {"model": "modal", "tau_end": 4.0, "set": {"dt": 5e-3},
                                      "grid": {"eps1": [500.0, 650.0, 800.0]}}},
                           source="test")  # fmt: skip
    out = shared_tmp / "sw"
    first = run_sweep(comm, spec, out, progress=False)
    rec = out / "points" / "p0001.json"
    if comm.rank == 0:
        table = read_table(first["table"])
        raw = rec.read_bytes()
        rec.write_bytes(raw[: len(raw) // 2])  # a write cut short
    comm.barrier()
    res = run_sweep(comm, spec, out, resume=True, progress=False)
    assert res["computed_now"] == 1 and res["completed"] == 3
    if comm.rank == 0:
        drop = ("wall_s", "group")
        again = read_table(res["table"])
        assert [{k: v for k, v in r.items() if k not in drop} for r in again] == \
               [{k: v for k, v in r.items() if k not in drop} for r in table]  # fmt: skip
