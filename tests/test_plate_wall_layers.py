"""A wall model behind every wall node of the plates: conducting layers, perfect contact and
walls that differ (``wall_right``) in plate2d and plate3d (docs/thermal-contact.md §9, §11).

Reference results and where they come from:

* the held plate (plate2d with constrained ends, plate3d with constrained sides and ends,
  bilateral walls, a tensor mesh) has uniform wall fields and p̄ = θ̄ (docs/plate3d.md §3),
  so with the same walls it is the 1-D FE model (``model = "fe"``, the same x nodes and
  steps, whose layer algebra is tests/test_thermal_contact.py's and test_wall_faces.py's):
  equal to round-off, through located contact loss and closure too;
* the energy balance of plate and layers closes to round-off (an exact discrete identity);
* a layer stage of many nodes (one factorization, the nodes as columns) is the one-layer
  stage of each node;
* with exchange laws (``Bi_contact`` of P, ``Bi_gap_law`` of the gap) inside the layers, per
  face, the held plate is again the 1-D FE model with the same walls and laws (its h
  iterated by the secant, the plate's node by node by NodeExchange's restage, both to
  round-off), through located loss and closure too.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest
from conftest import tracked
from test_plate_walls import _evolved, _rel

from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.run import make_model

SELF = MPI.COMM_SELF

STEEL = {"wall": "conducting", "wall_lambda": 21.0, "wall_a": 5.9e-6, "wall_thickness": 0.01,
         "wall_cells": 8}  # fmt: skip
BRONZE = {"wall": "conducting", "wall_lambda": 60.0, "wall_a": 1.8e-5, "wall_thickness": 0.02,
          "wall_cells": 6}  # fmt: skip
#: the held plates: uniform wall fields, p̄ = θ̄ (κ = 1)
HELD = {
    "plate2d": {"model": "plate2d", "plate_mesh": "structured", "aspect": 2.0, "mesh_nz": 2,
                "ends": "constrained"},
    "plate3d": {"model": "plate3d", "plate_mesh": "structured", "aspect": 1.0,
                "width_aspect": 1.0, "mesh_ny": 2, "mesh_nz": 2, "sides": "constrained",
                "ends": "constrained"},
}  # fmt: skip
#: a free-ends plate that lifts off at its corners (h_T swings the wall temperature)
LIFT = {"model": "plate2d", "plate_mesh": "structured", "cells": 8, "aspect": 2.0,
        "mesh_nz": 8, "ends": "free", "contact": "unilateral", "h_T": "2*cos(2*tau)"}  # fmt: skip


def _model(comm, kw: dict):
    return tracked(make_model(comm, Scene.from_dict({"outputs": ["series"], "fields": False,
                                                     **kw})))  # fmt: skip


def _rows(comm, kw: dict, tau_end: float = 0.5):
    m = _model(comm, kw)
    return _evolved(m, tau_end), m


def _balanced(m, rows, tol: float = 3e-13) -> None:
    """The plate's and the walls' energy balances close (measured ≤ 3.7e-14 below)."""
    bal = m.walls_balance()
    assert np.max(np.abs(rows[:, 5])) < tol
    assert abs(bal["total_residual"]) < tol
    assert abs(bal["walls_residual"]) < tol


# --------------------------------------------------------------- the held plate is the 1-D model
WALLS = {
    "steel-eta": {**STEEL, "heat_partition": 0.6, "Bi_contact": 4.0},
    "steel-contact": {**STEEL, "heat_partition": "contact"},
    "sink|steel": {"heat_partition": 0.8,
                   "wall_right": {**STEEL, "heat_partition": 0.6, "Bi_contact": 4.0}},
    "steel|bronze-contact": {**STEEL, "heat_partition": "contact", "wall_right": BRONZE},
}  # fmt: skip


@pytest.mark.parametrize("walls", list(WALLS))
@pytest.mark.parametrize("model", ["plate2d", "plate3d"])
def test_the_held_plate_with_layers_behind_its_nodes_is_the_1d_model(model, walls):
    """Conducting walls (η, or perfect contact) and walls that differ: 250 BDF2 steps."""
    kw = {"cells": 8, "contact": "bilateral", **WALLS[walls]}
    a, _ = _rows(SELF, kw)
    b, m = _rows(SELF, {**HELD[model], **kw})
    assert m.fe.layers is not None and m.fe.node_exchange is None
    # measured: 2.1e-15 .. 4.2e-15 (plate2d), 5.4e-15 .. 8.8e-15 (plate3d)
    assert _rel(a, b) < 1e-13
    # measured: plate ≤ 1.2e-14, total ≤ 2.9e-14, layers ≤ 2.4e-14 (the 1-D model's alike)
    _balanced(m, b)
    # the layers hold heat: the walls' stored heat is not the sink's zero
    assert abs(m.walls_balance()["walls_heat_change"]) > 1e-3


def test_the_held_plate_loses_and_closes_contact_as_the_1d_model():
    """A cold plate between thin steel walls whose far side follows h_T = 2 cos 3τ: it
    touches, lets go and touches again (located events), as the 1-D model does."""
    kw = {"cells": 8, "theta0": -1.0, "h_T": "2*cos(3*tau)", "Bi_gap": 8.0, "dt": 4e-3,
          **STEEL, "wall_thickness": 0.001, "heat_partition": 0.6, "wall_theta0": -1.0}  # fmt: skip
    a, m1 = _rows(SELF, kw, 2.5)
    b, m2 = _rows(SELF, {**HELD["plate2d"], **kw}, 2.5)
    c1, c2 = m1.counters, m2.counters
    assert (c2.contact_closure, c2.contact_loss) == (c1.contact_closure, c1.contact_loss) == (2, 1)
    assert _rel(a, b) < 2e-13  # measured: 1.9e-14 (the located instants, to 1e-12 in τ)
    _balanced(m2, b, 4e-13)  # measured: plate 3.7e-14, total 3.9e-15


STEPPING = {
    "set-valued-sdirk2": ({"friction": "set-valued", "scheme": "sdirk2"}, 3.0, 1.5e-12, 1e-12),
    "adaptive-sdirk2": ({"scheme": "sdirk2", "adaptive": True}, 1.0, 1e-13, 1e-13),
    "velocity-drive-be": ({"drive": "velocity", "zdot_drive": 20.0, "scheme": "be"}, 0.5, 1e-13,
                          1e-13),
}  # fmt: skip


@pytest.mark.parametrize("case", list(STEPPING))
def test_the_held_plate_with_layers_steps_as_the_1d_model(case):
    """Perfect contact with steel walls under set-valued friction (a located slip -> stick
    event), adaptive SDIRK2 (the same accepted and rejected steps: the error filter takes
    Bi's operator, as the 1-D model's does) and the velocity drive with backward Euler."""
    extra, tau_end, tol, etol = STEPPING[case]
    kw = {"cells": 8, "contact": "bilateral", **STEEL, "heat_partition": "contact", **extra}
    a, m1 = _rows(SELF, kw, tau_end)
    b, m2 = _rows(SELF, {**HELD["plate2d"], **kw}, tau_end)
    c1, c2 = m1.counters, m2.counters
    assert (c2.steps, c2.rejected, c2.slip_to_stick) == (c1.steps, c1.rejected, c1.slip_to_stick)
    if case.startswith("set-valued"):
        assert c2.slip_to_stick == 1
    # measured: 1.4e-13 (the located event), 1.1e-14 (adaptive), 9.6e-15 (drive)
    assert _rel(a, b) < tol
    # measured: total 9.4e-14 (set-valued), 9.7e-15 (adaptive), 3.8e-15 (drive); layers
    # 4.7e-14, 1.0e-14, 2.7e-15
    _balanced(m2, b, etol)


# --------------------------------------------------------------- a plate that lifts off
@pytest.mark.parametrize("partition", [0.6, "contact"])
def test_a_free_plate_with_conducting_walls_lifts_off_and_balances(partition):
    """Free ends: P(z) is not uniform and the corners lift off (the open nodes exchange
    with Bi_gap, η = 0 there); each node's layer takes its own flux, and the energy of
    plate and layers closes."""
    kw = {**LIFT, **STEEL, "heat_partition": partition, "Bi_gap": 2.0}
    b, m = _rows(SELF, kw)
    assert m.fe.contact_updates > 0  # the contact set changed (lift-off)
    # measured: plate 5.2e-15 / 3.7e-15, total 3.3e-14 / 3.0e-14, layers 3.1e-14 / 2.8e-14
    _balanced(m, b)
    # the layers differ node by node (P(z), θ(z) differ along the wall)
    lay = m.now.ext["layer"]
    assert np.ptp(lay[:, 0]) > 1e-2 * np.max(np.abs(lay[:, 0]))  # measured: 0.13, 0.14


FREE = {
    "box-free-sides": {"model": "plate3d", "plate_mesh": "structured", "cells": 4,
                       "aspect": 2.0, "width_aspect": 2.0, "mesh_ny": 4, "mesh_nz": 4,
                       "ends": "free", "sides": "free", "contact": "unilateral",
                       "h_T": "2*cos(2*tau)", **STEEL, "heat_partition": 0.6},
    "plate2d-friction-shear": {**LIFT, **STEEL, "heat_partition": "contact",
                               "friction_shear": True},
}  # fmt: skip


@pytest.mark.parametrize("case", list(FREE))
def test_a_free_box_and_a_sheared_plate_with_layers_balance(case):
    """The box with free sides and ends lifting off, and plate2d with the friction shear in
    its elastic problem: the layers behind their nodes keep both balances."""
    b, m = _rows(SELF, FREE[case])
    assert m.fe.contact_updates > 0
    _balanced(m, b)  # measured: plate 5.6e-15 / 4.1e-15, total 3.2e-14, layers 3.0e-14


# --------------------------------------------------------------- exchange laws inside the layers
LAWS = {
    "h(p)+steel": {**STEEL, "heat_partition": 0.6, "Bi_contact": "2 + 3*p"},
    "sink|steel-h(p)-table": {"heat_partition": 0.8,
                              "wall_right": {**STEEL, "heat_partition": 0.6,
                                             "Bi_contact": [[0.0, 2.0], [2.0, 8.0]]}},
    "sink-4|sink-h(p)": {"Bi_contact": 4.0, "wall_right": {"Bi_contact": "1 + 2*p"}},
}  # fmt: skip


@pytest.mark.parametrize("walls", list(LAWS))
@pytest.mark.parametrize("model", ["plate2d", "plate3d"])
def test_the_held_plate_with_exchange_laws_in_its_wall_models_is_the_1d_model(model, walls):
    """A law with a conducting wall, and a law on one face only (wall_right, behind a layer
    or a sink): h_i = Bi_contact(P_i) inside each node's wall model, 250 BDF2 steps."""
    kw = {"cells": 8, "contact": "bilateral", **LAWS[walls]}
    a, _ = _rows(SELF, kw)
    b, m = _rows(SELF, {**HELD[model], **kw})
    assert m.fe.layers is not None and m.fe.node_exchange is not None
    assert m.fe.node_exchange.iterations > 0  # h was iterated (measured: 767 .. 968)
    # measured: 2.7e-15 .. 5.7e-15 (plate2d), 6.4e-15 .. 1.2e-14 (plate3d)
    assert _rel(a, b) < 1.5e-13
    # measured: plate ≤ 1.3e-14, total ≤ 3.3e-14, layers ≤ 2.5e-14
    _balanced(m, b)


def test_the_held_plate_with_laws_loses_and_closes_contact_as_the_1d_model():
    """h(P) in contact and the gas gap's h(gap) = 4/(g + 0.5) while open, behind thin
    steel walls: two closures and a loss, located as the 1-D model locates them."""
    kw = {"cells": 8, "theta0": -1.0, "h_T": "2*cos(3*tau)", "Bi_gap_law": "4/(g + 0.5)",
          "Bi_contact": "2 + 3*p", "dt": 4e-3, **STEEL, "wall_thickness": 0.001,
          "heat_partition": 0.6, "wall_theta0": -1.0}  # fmt: skip
    a, m1 = _rows(SELF, kw, 2.5)
    b, m2 = _rows(SELF, {**HELD["plate2d"], **kw}, 2.5)
    c1, c2 = m1.counters, m2.counters
    assert (c2.contact_closure, c2.contact_loss) == (c1.contact_closure, c1.contact_loss) == (2, 1)
    assert _rel(a, b) < 5e-13  # measured: 4.8e-14 (the located instants)
    _balanced(m2, b, 6e-13)  # measured: plate 5.6e-14, total 3.3e-15, layers 1.7e-15


LIFT_LAWS = {
    "h(p)+h(gap)+steel": {"heat_partition": 0.6, "Bi_contact": "2 + 3*p",
                          "Bi_gap_law": "4/(g + 0.5)"},
    "contact+h(gap)": {"heat_partition": "contact", "Bi_gap_law": "4/(g + 0.5)"},
}  # fmt: skip


@pytest.mark.parametrize("case", list(LIFT_LAWS))
def test_a_free_plate_with_laws_and_layers_lifts_off_and_balances(case):
    """Free ends, corners lifting off: h(P_i) at the nodes in contact, h(gap_i) at the open
    ones, each inside its node's layer model; plate and layers keep their energy."""
    b, m = _rows(SELF, {**LIFT, **STEEL, **LIFT_LAWS[case]})
    assert m.fe.contact_updates > 0 and m.fe.node_exchange.iterations > 0
    _balanced(m, b)  # measured: plate 3.1e-15 / 4.7e-15, total 3.4e-14 / 3.2e-14
    if case.startswith("h(p)"):  # h(P_i) differs node by node along the wall (P(z))
        h = m.fe.node_exchange.dh + m.fe.node_exchange.Bi
        assert np.ptp(h) > 1e-2 * np.max(h)  # measured: 0.15


# --------------------------------------------------------------- the layer stage of many nodes
def test_the_layer_stage_of_many_nodes_is_each_nodes_own_stage():
    from fe_frog.physics.walls import WallLayer

    lay = WallLayer(0.7, 1.3, 0.4, 16)
    rng = np.random.default_rng(3)
    r = rng.normal(size=(5, 17))
    out = np.empty_like(r)
    lay.stage_hom_many(0.01, r, 0.3, out)
    one = np.empty(17)
    for k in range(5):
        lay.stage_hom(0.01, r[k], 0.3, one)
        assert np.max(np.abs(out[k] - one)) <= 1e-15 * np.max(np.abs(one))  # measured: 0
        assert lay.far_flux_many(0.01, r, out)[k] == pytest.approx(
            lay.far_flux(0.01, r[k], one), rel=1e-13, abs=1e-13)  # fmt: skip
        assert lay.heat_many(out)[k] == pytest.approx(lay.heat(one), rel=1e-14)


# --------------------------------------------------------------- restarts and ranks
@pytest.mark.mpi
@pytest.mark.parametrize("model", ["plate2d", "plate3d"])
def test_a_restart_continues_the_held_plate_bit_for_bit(comm, shared_tmp, model):
    """A checkpoint at τ = 0.25 (each node's layer gathered with its coordinates) continued
    to 0.5 is the whole run: the layers and the series bit for bit."""
    kw = {**HELD[model], "cells": 8, "contact": "bilateral", **STEEL, "heat_partition": 0.6,
          "wall_right": {**BRONZE, "heat_partition": "contact"}}  # fmt: skip

    def loaded(first, second):
        for key in ("layer", "layer_R"):
            assert np.array_equal(second.now.ext[key], first.now.ext[key])
            assert np.array_equal(second.prev.ext[key], first.prev.ext[key])

    _restarted_is_whole(comm, shared_tmp / f"layers_{model}.npz", kw, loaded)


def _restarted_is_whole(comm, ck, kw: dict, loaded) -> None:
    """The run of ``kw`` checkpointed at τ = 0.25 into ``ck`` and continued to 0.5 is the
    whole run: its series rows and layers bit for bit. ``loaded(first, second)`` checks
    the restored model against the checkpointed one before it goes on."""
    from fe_frog.engine.checkpoint import load_checkpoint, save_checkpoint

    a, whole = _rows(comm, kw)
    first = _model(comm, kw)
    for _ in first.evolve(0.25, 0.25):
        pass
    save_checkpoint(first, ck, series_rows=0)
    comm.barrier()
    second = _model(comm, kw)
    load_checkpoint(second, ck)
    loaded(first, second)
    b = _evolved(second, 0.5)
    n = len(b)
    assert np.array_equal(a[-n:, :5], b[:, :5])
    for key in ("layer", "layer_R"):
        assert np.array_equal(second.now.ext[key], whole.now.ext[key])


@pytest.mark.mpi
def test_two_ranks_are_the_serial_run(comm):
    """The free plate with a steel wall on the left and perfect contact with bronze on the
    right: every rank owns its wall nodes' layers; the series and the ledger are serial's."""
    kw = {
        **LIFT,
        **STEEL,
        "heat_partition": 0.6,
        "wall_right": {**BRONZE, "heat_partition": "contact"},
    }
    a, m = _rows(comm, kw)
    _balanced(m, a)
    b, s = _rows(SELF, kw)
    assert _rel(a, b) < 2e-14  # measured: 1.4e-15 (4 + 5 wall nodes per wall and rank)
    for k in ("friction_heat", "into_walls", "far_side_inflow", "walls_heat_change"):
        x, y = m.walls_balance()[k], s.walls_balance()[k]
        assert abs(x - y) <= 5e-15 * max(1.0, abs(y))  # measured: ≤ 3.9e-16


#: the free plate with laws on both faces, a steel layer left and bronze (laws of its own)
#: right
LAWS_LR = {**LIFT, **STEEL, "heat_partition": 0.6, "Bi_contact": "2 + 3*p",
           "Bi_gap_law": "4/(g + 0.5)",
           "wall_right": {**BRONZE, "heat_partition": 0.5, "Bi_contact": "1 + p",
                          "Bi_gap_law": "2/(g + 0.2)"}}  # fmt: skip


@pytest.mark.mpi
def test_a_restart_with_laws_continues_the_free_plate_bit_for_bit(comm, shared_tmp):
    """The checkpoint keeps each node's P/gap of its h (with its coordinates) beside the
    layers, the flux shape and the contact set: continued, the run is the whole run."""

    def loaded(first, second):
        assert np.array_equal(second.fe.node_exchange.x, first.fe.node_exchange.x)

    _restarted_is_whole(comm, shared_tmp / "layers_laws.npz", LAWS_LR, loaded)


@pytest.mark.mpi
def test_two_ranks_with_laws_are_the_serial_run(comm):
    """Laws on both faces of the free plate: each rank evaluates its own nodes' h and the
    iteration's stopping test is collective; the series and the ledger are serial's."""
    a, m = _rows(comm, LAWS_LR)
    _balanced(m, a)
    b, s = _rows(SELF, LAWS_LR)
    assert _rel(a, b) < 1e-14  # measured: 6.8e-16
    for k in ("friction_heat", "into_walls", "far_side_inflow", "walls_heat_change"):
        x, y = m.walls_balance()[k], s.walls_balance()[k]
        assert abs(x - y) <= 2e-15 * max(1.0, abs(y))  # measured: ≤ 1.7e-16


# --------------------------------------------------------------- what the plates still refuse
@pytest.mark.parametrize(
    ("kw", "expect"),
    [({**HELD["plate2d"], **STEEL, "heat_partition": "contact", "Bi_contact": "2 + 3*p"},
      "heat_partition = 'contact' is perfect thermal contact"),
     ({**HELD["plate3d"], "wall_right": {**STEEL, "heat_partition": "contact",
                                         "Bi_contact": [[0.0, 2.0], [1.0, 3.0]]}},
      "wall_right: heat_partition = 'contact' is perfect thermal contact"),
     ({**HELD["plate2d"], **STEEL, "scheme": "etd1"}, "scheme = 'etd1'")],
    ids=["h(p)-with-perfect-contact", "h(p)-with-perfect-contact-right", "etd1"],
)  # fmt: skip
def test_what_remains_unsupported_is_named(kw, expect):
    with pytest.raises(ParameterError) as exc:
        Scene.from_dict(kw)
    assert expect in str(exc.value)
