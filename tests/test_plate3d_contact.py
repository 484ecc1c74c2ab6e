"""The 3-D plate leaves both walls and comes back (docs/plate3d.md §2, "A box off both walls").

What the box must reproduce, and where each reference comes from:

* a cold box (θ0 = −1) with the walls at 0 never touches them: p = 0, no friction, and
  the drive alone accelerates it, ż = ε1 m0 τ (the free flight of the 1-D models,
  tests/test_contact.py), with a positive clearance that closes as the box warms;
* with the sides and the ends held (κ = 1) on a hexahedral tensor mesh, a field θ(x)
  stays θ(x) and u = (u_x(x), 0, 0) is exact: the box *is* the 1-D P1 model on the same
  x-nodes (docs/plate3d.md §3), so the series through a closure, a loss and a closure
  with Bi_gap ≠ Bi equals the 1-D FE model's to round-off and the event root finder's
  tolerance (as tests/test_plate2d_contact.py checks for the 2-D plate);
* Bi_gap ≠ Bi needs held sides: with free sides the active set and the open nodes'
  heat operator do not settle near a loss (measured: the run stops, "did not settle"),
  so the scene is rejected; held sides with free ends run through loss and closure;
* the free box (the x-translation and both rotations about y and z pinned while it
  floats, then centred) closes the discrete energy balance to round-off through partial
  lift-off and whole-box loss and closure, and its centred clearance is the same at both
  walls.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest
from test_plate2d_contact import CONTACT_EVENTS, SELF, _events, _run, _series

from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError

#: the held tensor box that is the 1-D model (2 × 2 cells across are enough)
BOX_1D = {"model": "plate3d", "plate_mesh": "structured", "aspect": 2.0, "width_aspect": 2.0,
          "mesh_ny": 2, "mesh_nz": 2, "sides": "constrained", "ends": "constrained",
          "cells": 16}  # fmt: skip
#: a free box (3 null modes in contact, 6 off the walls) with lift-off at the edges
BOX_FREE = {"model": "plate3d", "plate_mesh": "structured", "aspect": 2.0, "width_aspect": 2.0,
            "mesh_ny": 4, "mesh_nz": 4, "sides": "free", "ends": "free", "cells": 4}  # fmt: skip
LOSS_AND_CLOSURE = {"theta0": -1.0, "h_T": "2*cos(2*tau)", "tau_end": 6.0}


@pytest.mark.mpi
@pytest.mark.parametrize(("sides", "ends"), [("free", "free"), ("constrained", "free"),
                                             ("free", "constrained")])  # fmt: skip
def test_a_cold_box_never_touches_the_walls(comm, sides, ends):
    m, infos = _run(comm, **{**BOX_FREE, "sides": sides, "ends": ends}, theta0=-1.0, h_T="0",
                    tau_end=0.5)  # fmt: skip
    eps1, m0 = m.eps1, m.m0
    assert m.contact_open and not _events(infos)
    assert all(i.p == 0.0 and i.friction_force == 0.0 and not i.contact for i in infos)
    tau = np.array([i.tau for i in infos])
    zd = np.array([i.zdot for i in infos])
    # BDF2 integrates the free flight's velocity exactly: measured 3.5e-14 relative
    assert np.max(np.abs(zd - eps1 * m0 * tau)) <= 3e-13 * eps1 * m0 * tau[-1]
    gaps = np.array([i.gap for i in infos[1:]])
    assert np.all(gaps > 0.0) and np.all(np.diff(gaps) < 0.0)
    # centred in the slot: the same clearance at both walls (pinned at the left corners
    # alone it would be 0 there); measured 3e-15 to 8e-15 relative, serial and 2 ranks.
    # (θ stays symmetric in y and z here, so the rotations' removal is not exercised)
    st, el = m.fe._hom_state, m.fe.el
    worst = [-comm.allreduce(float(st.pen[el.sgn == s].max(initial=-np.inf)), op=MPI.MAX)
             for s in (1.0, -1.0)]  # fmt: skip
    assert abs(worst[0] - worst[1]) <= 1e-12 * abs(worst[0])
    assert abs(0.5 * (worst[0] + worst[1]) - infos[-1].gap) <= 1e-12 * infos[-1].gap


@pytest.mark.mpi
def test_a_held_box_loses_and_regains_contact_as_the_1d_model(comm):
    kw = {**LOSS_AND_CLOSURE, "Bi_gap": 1.0}  # the held box takes Bi_gap != Bi
    m, box = _run(comm, **BOX_1D, **kw)
    _, fe = _run(SELF, model="fe", cells=16, **kw)
    ev, ev_1d = _events(box), _events(fe)
    assert (
        [e for _, e in ev]
        == [e for _, e in ev_1d]
        == ["contact-closure", "contact-loss", "contact-closure"]
    )
    assert m.counters.contact_loss == 1 and m.counters.contact_closure == 2
    # the 2-D plate's measured agreement is 1.7e-13 in the instants
    assert np.max(np.abs(np.array([t for t, _ in ev]) - [t for t, _ in ev_1d])) <= 1e-11
    np.testing.assert_allclose(_series(box), _series(fe), rtol=0, atol=1e-9 * 400.0)


def test_the_free_box_energy_balance_holds_through_lift_off_loss_and_closure():
    m, infos = _run(**BOX_FREE, **LOSS_AND_CLOSURE)
    ev = _events(infos)
    assert {e for _, e in ev} == set(CONTACT_EVENTS)
    d = m.describe()
    assert d["contact_updates"] > 0  # partial lift-off at the edges before the loss
    for info in infos:
        if info.event in CONTACT_EVENTS:
            assert info.p == 0.0
        if not info.contact:
            assert info.p == 0.0 and info.friction_force == 0.0 and info.gap >= 0.0
    assert max(abs(i.energy_residual) for i in infos) <= 1e-12


@pytest.mark.parametrize("faces", [{}, {"ends": "constrained"}])
def test_bi_gap_needs_held_sides(faces):
    with pytest.raises(ParameterError, match=r"Bi_gap = 1.*sides = 'constrained'"):
        Scene.from_dict({"model": "plate3d", "Bi_gap": 1.0, **faces})
    for ends in ("constrained", "free"):
        sc = Scene.from_dict({"model": "plate3d", "Bi_gap": 1.0, "sides": "constrained",
                              "ends": ends})  # fmt: skip
        assert sc.values["Bi_gap"] == 1.0


def test_a_box_with_held_sides_and_free_ends_takes_bi_gap_through_loss_and_closure():
    kw = {**BOX_FREE, "sides": "constrained", **LOSS_AND_CLOSURE, "Bi_gap": 1.0}
    _, infos = _run(**kw)
    assert [e for _, e in _events(infos)] == ["contact-closure", "contact-loss",
                                               "contact-closure"]  # fmt: skip
    assert max(abs(i.energy_residual) for i in infos) <= 1e-12


@pytest.mark.mpi
@pytest.mark.parametrize("solver", ["mumps", "cg-gamg"])
def test_a_box_off_both_walls_is_centred_without_rotation(comm, solver):
    """θ(x, y, z) without symmetry, empty active set: ∫ u·w dΩ = 0 for the free modes w."""
    from fe_frog.fem._dolfinx import fem, ufl
    from fe_frog.models.plate2d.heat2d import Heat2D
    from fe_frog.models.plate3d.elasticity3d import PlateElasticity3D
    from fe_frog.models.plate3d.mesh import LEFT, RIGHT, structured_box

    A, Wa = 1.5, 2.0
    msh, ft = structured_box(comm, A, Wa, 4, 5, 3)
    W = fem.functionspace(msh, ("Lagrange", 1, (3,)))
    V, v_to_w = W.sub(0).collapse()
    heat = Heat2D(V, ufl.Measure("ds", domain=msh, subdomain_data=ft)((LEFT, RIGHT)), 1.0)
    el = PlateElasticity3D(W, V, np.asarray(v_to_w), ft, heat.b, aspect=A, width=Wa, nu=0.3,
                           contact="unilateral", solver=solver, rtol=1e-13)  # fmt: skip
    theta = fem.Function(V)
    theta.interpolate(lambda x: -1.0 - 0.4 * x[0] * x[2] + 0.3 * x[1] * x[0] + 0.2 * x[1] ** 2)
    el.active[:] = False
    u_vec, st = el.solve(theta.x.petsc_vec)
    u = fem.Function(W)
    u.x.petsc_vec.array[:] = u_vec.array_r
    u.x.scatter_forward()
    x = ufl.SpatialCoordinate(msh)
    modes = [ufl.as_vector((1.0, 0.0, 0.0)), ufl.as_vector((x[2] - A / 2, 0.0, -x[0])),
             ufl.as_vector((-(x[1] - Wa / 2), x[0], 0.0))]  # fmt: skip
    norm = np.sqrt(comm.allreduce(fem.assemble_scalar(fem.form(ufl.inner(u, u) * ufl.dx))))
    for w in modes:
        c = comm.allreduce(fem.assemble_scalar(fem.form(ufl.inner(u, w) * ufl.dx)))
        # measured: 2e-14 (MUMPS), 1e-14 (CG); 2.1 of |u| with the pins alone
        assert abs(c) <= 1e-12 * norm, c / norm
    assert st.pbar == 0.0 and np.all(st.P == 0.0)
    el.destroy()
    heat.destroy()
