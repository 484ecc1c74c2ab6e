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

from fe_frog.config.scene import Scene
from fe_frog.run import make_model

SELF = MPI.COMM_SELF


def _rows(comm, kw: dict, tau_end: float = 1.0):
    m = make_model(comm, Scene.from_dict({"outputs": ["series"], "fields": False, **kw}))
    rows = np.array([(i.tau, i.z, i.zdot, i.p, i.theta_wall, i.energy_residual)
                     for i in m.evolve(tau_end, 0.25)])  # fmt: skip
    return rows, m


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
