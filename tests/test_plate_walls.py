"""Thermal-contact options in the 2-D and 3-D plates (docs/thermal-contact.md §2, §9).

Reference results and where they come from:

* a plate whose wall fields are uniform is the 1-D model with the same option: the
  constrained bilateral plate on a tensor mesh has p̄ = θ̄ for every θ and its
  (y, z)-average is the 1-D heat problem (docs/plate3d.md §3, the reciprocity tier), so
  with ``heat_partition`` (and, below, h(p)) it equals the 1-D FE model to round-off;
* a 3-D box with constrained sides (u_y = 0, no shear) and one cell across its width is the
  plane-strain plate of the same (x, z) mesh: every per-node option (Bi_gap, h(P), h(gap))
  of the box equals plate2d's, to round-off, through partial lift-off;
* the energy balance of the plate and of the walls' ledger closes to round-off.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest
from conftest import tracked

from fe_frog.config.scene import Scene
from fe_frog.run import make_model

SELF = MPI.COMM_SELF


def _evolved(m, tau_end: float) -> np.ndarray:
    """The rows (τ, z, ż, p, θ_wall, energy residual) of ``m`` evolved to ``tau_end``."""
    return np.array([(i.tau, i.z, i.zdot, i.p, i.theta_wall, i.energy_residual)
                     for i in m.evolve(tau_end, 0.25)])  # fmt: skip


def _rows(comm, kw: dict, tau_end: float = 1.0):
    m = tracked(make_model(comm, Scene.from_dict({"outputs": ["series"], "fields": False,
                                                  **kw})))  # fmt: skip
    return _evolved(m, tau_end), m


def _rel(a, b, cols=slice(1, 5)) -> float:
    assert a.shape == b.shape
    scale = np.maximum(np.abs(a[:, cols]).max(axis=0), 1e-300)
    return float(np.max(np.abs(a[:, cols] - b[:, cols]) / scale))


#: the constrained bilateral box on a tensor mesh: p̄ = θ̄ exactly (κ = 1)
BOX1 = {"model": "plate3d", "plate_mesh": "structured", "cells": 8, "aspect": 1.0,
        "width_aspect": 1.0, "mesh_ny": 2, "mesh_nz": 2, "sides": "constrained",
        "ends": "constrained", "contact": "bilateral"}  # fmt: skip
#: a unilateral plate with free ends that lifts off at its corners (h_T swings the wall
#: temperature), on a tensor mesh, and the same as a box with constrained sides
LIFT = {"plate_mesh": "structured", "cells": 8, "aspect": 2.0, "mesh_nz": 8, "ends": "free",
        "contact": "unilateral", "h_T": "2*cos(2*tau)"}  # fmt: skip
PLANE_BOX = {"model": "plate3d", "sides": "constrained", "width_aspect": 0.5, "mesh_ny": 1}


# ----------------------------------------------------------------------- heat_partition
def test_the_box_with_a_heat_partition_is_the_1d_model():
    """η = 0.6 scales the local flux κ P(y, z); the constrained bilateral box is the 1-D
    model with the same η (the 2-D plate: tests/test_thermal_contact.py)."""
    kw = {"cells": 8, "contact": "bilateral", "heat_partition": 0.6}
    a, _ = _rows(SELF, kw, 0.5)
    b, m = _rows(SELF, {**BOX1, **kw}, 0.5)
    # measured: 1.6e-14
    assert _rel(a, b) < 1e-11
    # and η matters: the paper's partition is another run
    c, _ = _rows(SELF, {**BOX1, "contact": "bilateral"}, 0.5)
    assert _rel(b, c) > 1e-3
    assert abs(m.walls_balance()["total_residual"]) < 1e-12


def _lift_scene(model: str, **kw) -> dict:
    out = {**LIFT, **kw}
    if model == "plate3d":
        out.update(PLANE_BOX)
    else:
        out["model"] = model
    return out


@pytest.mark.parametrize("model", ["plate2d", "plate3d"])
def test_the_energy_balance_closes_with_a_heat_partition(model):
    """Unilateral plates that lift off at their corners, η = 0.6 and a per-node Bi_gap: the
    plate's balance and the walls' ledger (plate + sinks = friction) close to round-off and
    the sinks take heat. plate2d also leaves both walls (a located contact loss: the open
    plate's Bi_gap exchange is the heat operator's, counted once)."""
    T = 2.0 if model == "plate2d" else 1.0
    a, m = _rows(SELF, _lift_scene(model, heat_partition=0.6, Bi_gap=1.0, tau_end=T), T)
    assert m.fe.contact_updates > 0 and m.fe.heat.open_builds > 0  # partial lift-off
    assert model == "plate3d" or m.counters.contact_loss == 1
    bal = m.walls_balance()
    # measured: 3e-14 (plate), 5e-15 (ledger); the ledger missed the open nodes' exchange
    # (1e-1) before it was counted
    assert np.max(np.abs(a[:, 5])) < 1e-12
    assert abs(bal["total_residual"]) < 1e-12
    assert bal["friction_heat"] > 1.0 and bal["into_walls"] > 0.0


@pytest.mark.mpi
@pytest.mark.parametrize("model", ["plate2d", "plate3d"])
def test_the_plates_options_on_several_ranks_are_the_serial_run(comm, model):
    """η = 0.6 and a per-node Bi_gap through partial lift-off: 2 ranks = serial."""
    kw = _lift_scene(model, heat_partition=0.6, Bi_gap=1.0, tau_end=1.0)
    a, m = _rows(comm, kw)
    b, _ = _rows(SELF, kw)
    # measured: 1e-14 (MUMPS's parallel round-off)
    assert _rel(a, b) < 1e-10
    assert abs(m.walls_balance()["total_residual"]) < 1e-12


# ----------------------------------------------------------------------- Bi_gap in 3-D
def test_the_box_exchanges_bi_gap_at_its_open_nodes_as_the_plane_strain_plate():
    """Bi_gap = 1 (Bi = 5) at the open wall nodes: the box with constrained sides and one
    cell across is plate2d, node for node, through the lift-off at the corners; Bi_gap
    changes the run."""
    kw = {**LIFT, "Bi_gap": 1.0}
    a, _ = _rows(SELF, {"model": "plate2d", **kw})
    b, m3 = _rows(SELF, {**PLANE_BOX, **kw})
    assert m3.fe.heat.open_builds > 0 and m3.fe.describe()["Bi_gap"] == 1.0
    # measured: 2.9e-14
    assert _rel(a, b) < 1e-11
    c, _ = _rows(SELF, {**PLANE_BOX, **LIFT})
    assert _rel(b, c) > 1e-4


# ----------------------------------------------------------------------- h(P), h(gap) per node
@pytest.mark.parametrize("model", ["plate2d", "plate3d"])
def test_a_constant_exchange_equal_to_Bi_is_todays_plate_bit_for_bit(model):
    a, _ = _rows(SELF, _lift_scene(model), 0.5)
    b, m = _rows(SELF, _lift_scene(model, Bi_contact=5.0), 0.5)
    assert m.walls is not None and m.fe.node_exchange is None
    assert np.array_equal(a, b)


def test_a_constant_contact_exchange_is_the_plate_with_that_Bi():
    """Bi_contact = 2 and Bi_gap = 2 on a scene of Bi = 5, through partial lift-off: the
    scene of Bi = 2 (one operator K + 5B + (2 − 5)B against K + 2B: round-off)."""
    a, _ = _rows(SELF, _lift_scene("plate2d", Bi=2.0))
    b, m = _rows(SELF, _lift_scene("plate2d", Bi_contact=2.0, Bi_gap=2.0))
    assert m.fe.contact_updates > 0 and m.fe.node_exchange.version == 1
    # measured: 1e-15
    assert _rel(a, b) < 1e-12


@pytest.mark.parametrize("model", ["plate2d", "plate3d"])
def test_the_plates_with_uniform_walls_take_h_of_p_as_the_1d_model(model):
    """A pressure-dependent exchange with eta = 0.7 on the constrained bilateral plate (P
    uniform, so h(P) is): the 1-D FE model with the same options, to round-off."""
    kw = {"cells": 8, "contact": "bilateral", "Bi_contact": "2 + 3*p", "heat_partition": 0.7}
    a, _ = _rows(SELF, kw, 0.5)
    plate = BOX1 if model == "plate3d" else {"model": "plate2d", "plate_mesh": "structured",
                                             "aspect": 2.0, "mesh_nz": 2,
                                             "ends": "constrained"}  # fmt: skip
    b, m = _rows(SELF, {**plate, **kw}, 0.5)
    ne = m.fe.node_exchange
    assert ne.iterations > 250  # h follows P: re-solved stages (measured 4.25 per step)
    # measured: 3.3e-15 (plate2d), 1.3e-14 (plate3d)
    assert _rel(a, b) < 1e-11
    assert abs(m.walls_balance()["total_residual"]) < 1e-12


def test_a_gap_law_closes_the_constrained_plate_when_the_1d_model_closes():
    """A cold constrained plate warming through a gas gap h = 4/(g + 0.5): the located
    closure and the series are the 1-D model's (the gap is uniform: all or nothing)."""
    kw = {"cells": 8, "theta0": -1.0, "h_T": "2*cos(2*tau)", "Bi_gap_law": "4/(g + 0.5)",
          "dt": 4e-3}  # fmt: skip
    plate = {"model": "plate2d", "plate_mesh": "structured", "aspect": 2.0, "mesh_nz": 2,
             "ends": "constrained", **kw}  # fmt: skip
    a, m1 = _rows(SELF, kw, 0.5)
    b, m2 = _rows(SELF, plate, 0.5)
    assert m1.counters.contact_closure == m2.counters.contact_closure == 1
    # measured: 4.2e-15
    assert _rel(a, b) < 1e-11
    assert m2.fe.node_exchange.iterations > 0


@pytest.mark.mpi
@pytest.mark.parametrize("model", ["plate2d", "plate3d"])
def test_h_of_p_node_by_node_converges_and_balances_and_runs_on_several_ranks(comm, model):
    """h(P) (table) in contact and a gas-gap law at the open nodes of a plate that lifts off
    at its corners (h continuous through the transition: both 5 at P = g = 0), eta = 0.8:
    every step's h is h of its own nodal P and gap to round-off, the energy closes, the box
    with held sides is plate2d, 2 ranks = serial."""
    kw = _lift_scene(model, Bi_contact=[[0.0, 5.0], [1.0, 6.0], [3.0, 8.0]],
                     Bi_gap_law="0.5/(g + 0.1)", heat_partition=0.8)  # fmt: skip
    a, m = _rows(comm, kw, 0.5)
    fe, ne = m.fe, m.fe.node_exchange
    assert fe.contact_updates > 0 and ne.iterations > 0 and fe.heat_lagged == 0
    # h of the end state's own P and gap (a fresh solve of the last θ) is the operator's
    _, st = fe.el.solve(m.now.theta)
    x = ne.state_x(st.P, st.pen, fe.el.active)
    err = comm.allreduce(float(np.max(np.abs(ne.values(fe.el.active, x) - ne.dh))), op=MPI.MAX)
    assert err < 1e-11  # measured: 1.8e-15 (plate2d), 8.9e-16 (plate3d)
    assert np.max(np.abs(a[:, 5])) < 1e-12
    assert abs(m.walls_balance()["total_residual"]) < 1e-12
    if model == "plate3d":  # the box with held sides is plate2d, node for node
        b, _ = _rows(comm, _lift_scene("plate2d", **{k: kw[k] for k in
                                                     ("Bi_contact", "Bi_gap_law",
                                                      "heat_partition")}), 0.5)  # fmt: skip
        assert _rel(a, b) < 1e-10  # measured: 5.7e-15
    if comm.size > 1:
        b, _ = _rows(SELF, kw, 0.5)
        assert _rel(a, b) < 1e-10  # measured: 1.0e-15 (plate2d), 1.6e-15 (plate3d)


def test_an_exchange_that_jumps_at_the_contact_transition_runs_and_balances():
    """h_contact(0) = 1 against h_gap(0) = 5: a node cools differently on either side of the
    transition and the set and h cycle in some stages; those keep their h (counted) while
    the elastic set settles, and the energy still closes (the operator used is counted)."""
    kw = _lift_scene("plate2d", Bi_contact=[[0.0, 1.0], [1.0, 5.0], [3.0, 8.0]],
                     Bi_gap_law="0.5/(g + 0.1)", heat_partition=0.8)  # fmt: skip
    a, m = _rows(SELF, kw, 0.5)
    # measured: 11 of 250 steps lagged; the run stopped after 30 re-solves before
    assert 0 < m.fe.heat_lagged < 50
    assert np.max(np.abs(a[:, 5])) < 1e-12
    assert abs(m.walls_balance()["total_residual"]) < 1e-12


def test_the_planner_takes_the_1d_layer_for_h_of_p_only_where_p_is_uniform():
    """fe_frog.analysis.tiers: h(P) is uniform only with every face pair held (κ = 1)."""
    from fe_frog.analysis.tiers import cheapest_tier

    law = {"Bi_contact": "2 + 3*p", "outputs": ["series"]}
    held = cheapest_tier(Scene.from_dict({**BOX1, **law}))
    assert held.scene["model"] == "fe" and held.p_factor == 1.0
    free = cheapest_tier(Scene.from_dict({**BOX1, **law, "sides": "free", "ends": "free"}))
    assert free.scene["model"] == "plate3d"
    assert any("Bi_contact" in r for r in free.rejected)
    const = cheapest_tier(Scene.from_dict({**BOX1, "Bi_contact": 2.0, "sides": "free",
                                           "outputs": ["series"]}))  # fmt: skip
    assert const.scene["model"] == "fe"  # bilateral: p̄ = κ θ̄ and h uniform


@pytest.mark.mpi
def test_a_restarted_plate_with_h_of_p_continues_the_run(comm, shared_tmp):
    """A checkpoint at τ = 0.25 continued to 0.5: the plates re-derive the contact set, the
    flux shape and now the nodal h from θ (not bit for bit, as every plate restart,
    docs/plate2d.md §8; measured 1.4e-10: the lazily kept flux shape, within shape_tol, is
    re-derived exactly)."""
    from fe_frog.engine.checkpoint import load_checkpoint, save_checkpoint

    kw = _lift_scene("plate2d", Bi_contact=[[0.0, 5.0], [1.0, 6.0], [3.0, 8.0]],
                     Bi_gap_law="0.5/(g + 0.1)", heat_partition=0.8, tau_end=0.5)  # fmt: skip
    a, _ = _rows(comm, kw, 0.5)
    first = make_model(comm, Scene.from_dict({"outputs": ["series"], "fields": False, **kw}))
    for _ in first.evolve(0.25, 0.25):
        pass
    ck = shared_tmp / "plate_h_ck.npz"
    save_checkpoint(first, ck, series_rows=0)
    comm.barrier()
    second = make_model(comm, Scene.from_dict({"outputs": ["series"], "fields": False, **kw}))
    load_checkpoint(second, ck)
    b = _evolved(second, 0.5)
    assert second.fe.node_exchange.iterations > 0
    n = len(b)
    assert _rel(a[-n:], b) < 1e-9
