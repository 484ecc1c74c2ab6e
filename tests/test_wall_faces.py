"""Walls that differ between the two faces (scene key ``wall_right``; docs/thermal-contact.md §11).

The right wall (x = +1) takes its own wall model; the 1-D FE model solves each face's extra
wall flux (fe_frog/engine/faces.py). Checked: the right wall equal to the left is the
symmetric run to round-off (the two algebras differ), swapping the two walls mirrors θ(x)
→ θ(−x) and leaves z, ż, p unchanged, the energy ledger closes per wall, a restart is bit
for bit, two ranks are the serial run, engine = "auto" takes the compiled loop (held to
this engine in tests/test_compiled_faces.py), and the validation names ``wall_right.<key>``.
"""

from __future__ import annotations

import tomllib

from mpi4py import MPI

import numpy as np
import pytest
from conftest import restarted_tail

from fe_frog.cli import main
from fe_frog.config.capabilities import unsupported
from fe_frog.config.scene import Scene
from fe_frog.config.spec import _toml_value
from fe_frog.core.parameters import ParameterError
from fe_frog.engine.checkpoint import load_checkpoint, save_checkpoint
from fe_frog.models import make_coupler

SELF = MPI.COMM_SELF
#: a steel conducting wall (docs/thermal-contact.md §7)
STEEL = {"wall": "conducting", "wall_lambda": 50.0, "wall_a": 1.2e-5, "wall_thickness": 0.01}
#: the brake of §11: the paper's sink on the left, a steel layer with h(p) on the right
BRAKE = {"Bi_contact": "2 + 3*p", "wall_right": {**STEEL, "heat_partition": 0.6}}


#: loss and closure: the wall temperature swings (h_T), the plate lets go and touches again
LOSS = {"h_T": "2*cos(2*tau)", "tau_end": 12.0, "dt": 4e-3}


def _model(comm=SELF, **kw):
    base = {"outputs": ["series"], "engine": "python", "dt": 2e-3, "scheme": "bdf2",
            "model": "fe", "cells": 16, "tau_end": 1.0}  # fmt: skip
    return make_coupler(comm, Scene.from_dict({**base, **kw}))


def _rows(model) -> np.ndarray:
    return np.array([[i.tau, i.z, i.zdot, i.p, i.theta_wall, i.gap, i.energy_residual]
                     for i in model.evolve()])  # fmt: skip


def _theta(model) -> tuple[np.ndarray, np.ndarray]:
    x, v = model.th.gather(model.now.theta)
    order = np.argsort(x[:, 0] if x.ndim > 1 else x)
    x = x[:, 0] if x.ndim > 1 else x
    return x[order], v[order]


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(a).max(axis=0), 1e-300)))


@pytest.mark.parametrize(
    "left",
    [{"heat_partition": 0.6, "Bi_contact": "2 + 3*p"}, {**STEEL, "Bi_contact": 2.0},
     {**STEEL, "heat_partition": "contact"}],
    ids=["sink", "conducting", "perfect-contact"],
)  # fmt: skip
def test_a_right_wall_equal_to_the_left_is_the_symmetric_run_to_round_off(left):
    a = _rows(_model(**left))
    sym = _model(**left, wall_right={})
    b = _rows(sym)
    assert sym.walls.right is not None  # the per-face algebra ran
    assert a.shape == b.shape
    # measured: 9.4e-16 .. 2.4e-15 relative (the two stage algebras round differently)
    assert _rel(a[:, :5], b[:, :5]) < 1e-13


def test_without_wall_right_the_shared_wall_model_runs():
    m = _model(**STEEL)
    assert m.walls.right is None and "layer_R" not in m.now.ext
    assert "right" not in m.walls.describe()
    assert "WinR" not in m.now.ext


@pytest.mark.parametrize("gap", [False, True], ids=["closed", "loss-and-closure"])
def test_swapping_the_walls_mirrors_theta_and_keeps_z_and_p(gap):
    sink = {"Bi_contact": "2 + 3*p", "heat_partition": 0.8}
    steel = {**STEEL, "heat_partition": 0.6, "Bi_contact": 4.0}
    kw = {}
    if gap:  # a contact loss and a closure, with a gas gap on both sides
        kw = {**LOSS, "Bi_gap_law": "0.3/(g + 0.1)"}
        steel["wall_theta_far"] = "4*cos(2*tau)"
    a = _model(**kw, **sink, wall_right=steel)
    b = _model(**kw, **steel, wall_right={"wall": "sink", **sink})
    ra, rb = _rows(a), _rows(b)
    if gap:
        assert a.counters.contact_loss >= 1 and a.counters.contact_closure >= 1
    assert ra.shape == rb.shape
    # z, ż, p, θ(−1) + θ(1): measured 2.0e-15 relative (closed), 1.9e-14 (through the
    # located events); θ(x) against θ(−x): 3.4e-15, 5.6e-15; θ is odd by 0.47, 0.86
    assert _rel(ra[:, :5], rb[:, :5]) < 1e-11
    xa, ta = _theta(a)
    xb, tb = _theta(b)
    assert np.allclose(xa, -xb[::-1], rtol=0, atol=1e-15)
    assert np.max(np.abs(ta - tb[::-1])) < 1e-11 * np.max(np.abs(ta))
    assert np.max(np.abs(ta - ta[::-1])) > 1e-3 * np.max(np.abs(ta))  # θ is not even
    assert np.max(np.abs(a.now.ext["layer_R"] - b.now.ext["layer"])) < 1e-11


@pytest.mark.parametrize("case", ["sink-conducting", "conducting-perfect", "gap", "set-valued"])
def test_the_energy_balance_holds_per_wall(case):
    kw = dict(BRAKE)
    if case == "conducting-perfect":  # steel on the left, bronze in perfect contact right
        kw = {**STEEL, "wall_right": {"wall_lambda": 60.0, "wall_a": 1.8e-5,
                                      "heat_partition": "contact", "wall_cells": 16}}  # fmt: skip
    elif case == "gap":
        kw.update(LOSS, Bi_gap_law="0.3/(g + 0.1)")
        kw["wall_right"] = {**kw["wall_right"], "wall_theta_far": "4*cos(2*tau)"}
    elif case == "set-valued":
        kw.update(friction="set-valued", tau_end=10.0, dt=4e-3)  # through stick and slip
    m = _model(**kw)
    rows = _rows(m)
    b = m.walls_balance()
    if case == "gap":
        assert m.counters.contact_loss >= 1 and m.counters.contact_closure >= 1
    if case == "set-valued":
        assert m.counters.slip_to_stick >= 1 and m.counters.stick_to_slip >= 1
    # measured ≤ 3e-14 (plate), 5.7e-14 (total), 4e-14 (layers): the increments' round-off
    assert np.max(np.abs(rows[:, 6])) < 1e-12
    assert abs(b["total_residual"]) < 1e-12
    assert abs(b["walls_residual"]) < 1e-12
    assert b["into_right_wall"] != 0.0 and b["into_walls"] != b["into_right_wall"]
    # the right layer's own ledger: its stored heat = what entered at both of its sides
    right = m.walls.right.layer
    if right is not None and m.walls.layer is None:
        H_r = right.heat(m.now.ext["layer_R"])  # from wall_theta0 = 0
        scale = max(1.0, abs(b["friction_heat"]))
        assert abs(H_r - (b["into_right_wall"] + b["far_side_inflow_right"])) < 1e-12 * scale


def test_a_restart_from_a_checkpoint_is_bit_for_bit(tmp_path):
    kw = {**BRAKE, "tau_end": 1.0}
    whole, second = restarted_tail(lambda: _model(**kw), _rows, tmp_path, 0.5)
    assert np.array_equal(whole.now.ext["layer_R"], second.now.ext["layer_R"])
    assert whole.walls_balance() == second.walls_balance()


@pytest.mark.mpi
def test_mpi_gives_the_serial_result(comm):
    par = _rows(_model(comm, cells=32, **BRAKE))
    ser = _rows(_model(SELF, cells=32, **BRAKE))
    assert par.shape == ser.shape
    # measured on 2 ranks: ~1e-14 relative (the parallel LU's round-off)
    assert _rel(ser[:, :5], par[:, :5]) <= 1e-12


def test_the_compiled_loop_takes_wall_right():
    # (held to the Python coupler in tests/test_compiled_faces.py)
    from fe_frog.models.compiled import CompiledCoupler

    scene = Scene.from_dict({"model": "fe", "engine": "auto", "outputs": ["series"], **BRAKE})
    assert unsupported(scene.values) == []
    m = make_coupler(SELF, scene)
    assert isinstance(m, CompiledCoupler) and not getattr(m, "engine_why", None)
    assert m.walls.right is not None


BAD = [
    ({"wall_right": {"wall_lamda": 50.0}}, "wall_right.wall_lamda is not a key of the right wall"),
    (
        {"wall_right": {"heat_partition": 1.5}},
        "wall_right.heat_partition = 1.5 is outside its allowed range [0, 1]",
    ),
    ({"wall_right": {"wall_cells": 1}}, "wall_right.wall_cells = 1 is outside its allowed range"),
    ({"wall_right": {"Bi_contact": "5 - p"}}, "wall_right.Bi_contact = '5 - p' is -0.05"),
    ({"wall_right": {"wall": "conducting"}}, "wall_right: wall = 'conducting' needs wall_lambda"),
    ({"wall_right": {"heat_partition": "contact"}}, "wall_right: heat_partition = 'contact'"),
    ({"wall_right": 3.0}, "wall_right must be a table"),
    ({"coupling": "staggered", "wall_right": {}}, "coupling = 'staggered'"),
]


@pytest.mark.parametrize(("kw", "expect"), BAD, ids=[str(k) for k, _ in BAD])
def test_bad_input_names_the_key(kw, expect):
    with pytest.raises(ParameterError) as exc:
        Scene.from_dict(kw)
    assert expect in str(exc.value)


def test_a_toml_scene_takes_the_table_and_the_cli_exits_2_on_a_bad_one(tmp_path, capsys):
    good = tmp_path / "brake.toml"
    good.write_text(
        '[walls]\nBi_contact = "2 + 3*p"\n\n[walls.wall_right]\nwall = "conducting"\n'
        "wall_lambda = 50.0\nwall_a = 1.2e-5\nwall_thickness = 0.01\nheat_partition = 0.6\n"
    )
    s = Scene.from_toml(good)
    assert s["wall_right"] == BRAKE["wall_right"]
    # the summary's TOML writes it back as the same table
    assert tomllib.loads("v = " + _toml_value(s["wall_right"]))["v"] == BRAKE["wall_right"]
    bad = tmp_path / "bad.toml"
    bad.write_text("[walls]\nwall_right = {wall_cells = 0}\n")
    code = main(["run", str(bad), "--out", str(tmp_path / "never"), "--no-progress"])
    assert code == 2
    assert "wall_right.wall_cells" in capsys.readouterr().err


@pytest.mark.parametrize(
    "kw",
    [{"scheme": "sdirk2", "adaptive": True, "tau_end": 3.0},
     {"drive": "velocity", "zdot_drive": 20.0}, {"scheme": "be"}, {"pressure": "reaction"}],
    ids=["adaptive-sdirk2", "velocity-drive", "be", "reaction-pressure"],
)  # fmt: skip
def test_every_scheme_and_drive_keeps_the_balance(kw):
    m = _model(**BRAKE, **kw)
    rows = _rows(m)
    b = m.walls_balance()
    # measured ≤ 5.5e-14 (plate), 1.4e-13 (total, the velocity drive), 8.7e-14 (layers)
    assert np.max(np.abs(rows[:, 6])) < 1e-12
    assert abs(b["total_residual"]) < 1e-12
    assert abs(b["walls_residual"]) < 1e-12


@pytest.mark.mpi
def test_a_restart_on_several_ranks_is_bit_for_bit(comm, shared_tmp):
    kw = {**BRAKE, "friction": "set-valued"}
    a = _rows(_model(comm, **kw))
    first = _model(comm, **kw)
    for _ in first.evolve(tau_end=0.5):
        pass
    ck = shared_tmp / "faces_ck.npz"
    save_checkpoint(first, ck, series_rows=0)
    comm.barrier()
    second = _model(comm, **kw)
    load_checkpoint(second, ck)
    b = _rows(second)
    assert np.array_equal(a[-len(b) :], b)
