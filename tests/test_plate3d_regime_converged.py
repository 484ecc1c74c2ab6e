"""The dynamic quarter box of the converged case-4 regime study (§6).

benchmarks/plate3d_regime_converged.py runs the unilateral box with every face free on its
quarter y < W/2, z < H/2 (rollers on the symmetry planes, the mesh put into the plate3d
model by ``quarter_mesh``). That relies on the whole box's run staying symmetric through
the contact-set changes of the lift-off, checked here against the whole box itself, on a
run that does lift off (its p̄ departs from the bilateral box's κ θ̄).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from fe_frog.config.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
RUN = {"model": "plate3d", "plate_mesh": "structured", "cells": 4, "dt": 0.01,
       "scheme": "bdf2", "tau_end": 0.1, "output_dtau": 0.05, "fields": False,
       "outputs": ["series"]}  # fmt: skip


def _p(comm, scene: Scene) -> np.ndarray:
    from fe_frog.run import make_model

    m = make_model(comm, scene)
    p = [m.now.p] + [i.p for i in m.evolve(scene["tau_end"], scene["output_dtau"])]
    m.destroy()
    return np.array(p)


def test_the_quarter_run_is_the_whole_box_run(comm):
    """Case 4 from rest, τ ≤ 0.1 (the layer's error peaks at τ = 0.03), W = H = L, 4 cells
    in x, the whole box 4 × 4 in y, z against its quarter 2 × 2 on the benchmark's hook:
    p̄ agrees to round-off (observed 1.4e-15 of max p̄) while the lift-off moves p̄ off the
    bilateral κ θ̄ (observed 3.3e-2 of max p̄ over τ ≤ 0.1)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from plate3d_regime_converged import quarter_mesh
    finally:
        sys.path.pop(0)
    whole = Scene.from_dict({**RUN, "contact": "unilateral", "width_aspect": 1.0,
                             "aspect": 1.0, "mesh_ny": 4, "mesh_nz": 4})  # fmt: skip
    p_whole = _p(comm, whole)
    p_bil = _p(comm, whole.replace(contact="bilateral"))
    quarter = whole.replace(width_aspect=0.5, aspect=0.5, mesh_ny=2, mesh_nz=2,
                            sides="constrained", ends="constrained")  # fmt: skip
    line = np.linspace(0.0, 0.5, 3)
    with quarter_mesh(np.linspace(-1.0, 1.0, 5), line, line):
        p_quarter = _p(comm, quarter)
    scale = np.abs(p_whole).max()
    assert np.abs(p_quarter - p_whole).max() <= 1e-13 * scale
    assert np.abs(p_whole - p_bil).max() >= 3e-3 * scale  # it lifts off


def _bench(comm, tmp_path_factory, name):
    """(map_profiles, spread_run) of benchmarks/plate3d_regime_converged.py, a shared tmp dir."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from plate3d_regime_converged import map_profiles, spread_run
    finally:
        sys.path.pop(0)
    out = tmp_path_factory.mktemp(name) if comm.rank == 0 else None
    return map_profiles, spread_run, Path(comm.bcast(str(out) if out else None, root=0))


def test_the_wall_map_is_the_spread_s_wall(comm, tmp_path_factory):
    """``--spread --map-tau``: the map written at a τ is the wall the spread row of that τ
    summarizes (the same max P/p̄ and its place), on the quarter's (ny + 1)(nz + 1) nodes,
    and the two walls carry the same P (case 4 is symmetric in x)."""
    from argparse import Namespace

    map_profiles, spread_run, out = _bench(comm, tmp_path_factory, "map")
    args = Namespace(nx=4, zone=0.5, h_max=1.0, tau_end=0.1, dt=0.01, scheme="bdf2",
                     map_tau=[0.05])  # fmt: skip
    spread_run(comm, args, out, 2.0, 1.0, 4, every=0.05)
    comm.barrier()
    spread = np.genfromtxt(out / "spread_W2_H1_L4_nx4.csv", delimiter=",", names=True)
    assert not (out / "map_W2_H1_L4_nx4_tau0.1.csv").exists()  # only the τ asked for
    m = map_profiles(out / "map_W2_H1_L4_nx4_tau0.05.csv")
    row = spread[np.isclose(spread["tau"], 0.05)]
    assert m["tau"] == 0.05 and len(m["y"]) == 4 and len(m["P_centre_plane"]) == 4
    assert abs(m["P_max"] - row["P_max_over_p"][0]) <= 1e-12
    assert m["at_max"] == [round(float(row["y_at_max"][0]), 9), round(float(row["z_at_max"][0]), 9)]
    assert m["P_max"] > 1.0 > m["P_min"]  # the lift-off transient: not uniform
    assert m["left_vs_right"] <= 1e-10


def test_the_uniform_flux_experiment_cuts_the_feedback(comm, tmp_path_factory):
    """``--uniform-flux`` (the origin experiment of §6, benchmark only): the flux shape is
    frozen at s ≡ 1, so with the uniform exchange and start the wall θ stays uniform in y, z
    to round-off while P(y, z) is not (the lift-off transient); without it the local flux
    κ P(y, z) makes the wall θ non-uniform, and p̄ differs (the mean flux is the same, its
    shape is not). W = 2 L, H = L, τ ≤ 0.1, observed at τ = 0.1: P/p̄ from 0 (open edge
    nodes) to 1.76 in both runs' maps; the wall θ's spread by its max 2.0e-15 with the
    override, 3.4e-2 without; p̄ apart by 2.6e-3 of max p̄."""
    from argparse import Namespace

    map_profiles, spread_run, out = _bench(comm, tmp_path_factory, "uniform")
    res = {}
    for uni in (False, True):
        args = Namespace(nx=4, zone=0.5, h_max=1.0, tau_end=0.1, dt=0.01, scheme="bdf2",
                         map_tau=[0.1], uniform_flux=uni)  # fmt: skip
        d = out / ("u" if uni else "n")
        if comm.rank == 0:
            d.mkdir(exist_ok=True)
        comm.barrier()
        spread_run(comm, args, d, 2.0, 1.0, 4, every=0.05)
        comm.barrier()
        m = map_profiles(d / "map_W2_H1_L4_nx4_tau0.1.csv")
        theta = np.genfromtxt(d / "map_W2_H1_L4_nx4_tau0.1.csv", delimiter=",", names=True)
        tag = "_uniform" if uni else ""
        p = np.loadtxt(d / f"spread_W2_H1_L4_nx4{tag}_p.csv", delimiter=",", skiprows=1)
        res[uni] = (m, float(np.abs(theta["theta_right"]).max()), p[:, 1])
    (m0, th0, p0), (m1, th1, p1) = res[False], res[True]
    assert m1["P_max"] > 1.0 > m1["P_min"]  # P(y, z) is not uniform with the override
    assert m1["theta_spread"] <= 1e-12 * th1  # but the wall θ is
    assert m0["theta_spread"] >= 1e-4 * th0  # without it, the wall θ follows P
    assert np.abs(p1 - p0).max() >= 1e-6 * np.abs(p0).max()
