"""The lift-off samples behind the planner's error estimate of the 1-D layer (docs/plate3d.md §6).

The planner (:mod:`fe_frog.analysis.tier_error`, DOLFINx-free) receives
:func:`layer_samples` as a hook: it runs a 1-D scene (the κ-scaled layer, or the same
layer with a perturbed κ) and, when asked, solves the plate's *static* unilateral contact
for the layer's θ(x) at a few output times, on the plate scene's own mesh. The
difference p̄_plate(θ) − κ θ̄ at those times is the lift-off term of §3, the layer's error
in p̄ for that θ. This module only computes the samples; the estimate, its safety factor
and the decision are the planner's.
"""

from __future__ import annotations

import time

import numpy as np

from fe_frog.config.scene import Scene

__all__ = ["layer_samples"]


def _theta_profile(comm, model) -> tuple[np.ndarray, np.ndarray]:
    """(x, θ) of a 1-D FE model's current state, sorted by x, on every rank (collective)."""
    V = model.V
    n = V.dofmap.index_map.size_local
    rows = np.column_stack([V.tabulate_dof_coordinates()[:n, 0], model.now.theta.array[:n]])
    rows = np.concatenate(comm.allgather(rows))
    rows = rows[np.argsort(rows[:, 0], kind="stable")]
    return rows[:, 0], rows[:, 1]


def _wall_pressure(st, x: np.ndarray, th: np.ndarray) -> np.ndarray:
    """This rank's wall-node pressures of a static solve for θ(x) (both walls)."""
    st.theta.interpolate(lambda X: np.interp(X[0], x, th))
    st.el.set_all_active()
    return np.array(st.el.solve_contact(st.theta.x.petsc_vec).P, dtype=float)


def _tension(comm, plate: Scene, x: np.ndarray, thetas: np.ndarray) -> np.ndarray:
    """max(0, −min P) of the *bilateral* plate for each θ(x) row of ``thetas`` (collective).

    The bilateral P is linear in the nodal θ: one bilateral solve per node of x gives the
    matrix G, and G θ at every step costs a mat-vec. A θ whose bilateral P ≥ 0 on both
    walls does not lift off (the bilateral solution is the unilateral one, p̄ = κ θ̄):
    only steps with tension need a unilateral solve.
    """
    st, _ = _static_solver(comm, plate, "bilateral")
    try:
        G = np.column_stack([_wall_pressure(st, x, np.eye(x.size)[i]) for i in range(x.size)])
    finally:
        st.destroy()
    from mpi4py import MPI

    low = (G @ thetas.T).min(axis=0) if G.shape[0] else np.full(len(thetas), np.inf)
    low = np.ascontiguousarray(low, dtype=float)
    out = np.empty_like(low)
    comm.Allreduce(low, out, op=MPI.MIN)
    return np.maximum(-out, 0.0)


def _static_solver(comm, plate: Scene, contact: str = "unilateral"):
    """The plate's static contact on the plate scene's own mesh, and its cells."""
    v = plate.values
    nu = plate.params.nu1
    if plate["model"] == "plate3d":
        from fe_frog.models.plate3d.model import box_mesh, plate_aspect, plate_width
        from fe_frog.models.plate3d.static import StaticBox

        msh, tags = box_mesh(comm, plate)
        st = StaticBox(msh, tags, plate_aspect(plate), plate_width(plate), nu=nu,
                       ends=v["ends"], sides=v["sides"] or "free",
                       contact=contact)  # fmt: skip
    else:
        from fe_frog.models.plate2d.model import plate_aspect, plate_mesh
        from fe_frog.models.plate2d.static import StaticPlate

        msh, tags = plate_mesh(comm, plate)
        st = StaticPlate(msh, tags, plate_aspect(plate), nu=nu, ends=v["ends"],
                         contact=contact, plane=v["plane"] or "strain")  # fmt: skip
    cells = comm.allreduce(msh.topology.index_map(msh.topology.dim).size_local)
    return st, int(cells)


def layer_samples(comm, plate: Scene, layer: Scene, *, samples: int = 0, refine=None,
                  compare: Scene | None = None) -> dict:  # fmt: skip
    """Run the 1-D scene ``layer`` and, if ``samples`` > 0, the plate's static contact.

    Collective on ``comm``.

    Args:
        comm: the communicator of the runs (None: this process alone).
        plate: the plate scene (``model`` = ``plate2d`` or ``plate3d``): its mesh, ν, faces.
        layer: a 1-D scene (``model = "fe"``, fixed steps) to run to its ``tau_end``.
        samples: at most how many steps to solve the unilateral static contact at (0: the
            run only): the steps whose θ(x) puts the *bilateral* plate in the most tension
            (max(0, −min P) over both walls, :func:`_tension`); steps without tension have
            no lift-off (exactly) and need no solve. The run takes the layer's steps and
            milestones (``output_dtau``) on the Python engine, whose state is that of
            every step it yields, and keeps θ(x) of the initial state and every step (1-D:
            small).
        refine: the in-plane sizing's callback (:mod:`fe_frog.analysis.plate_sizing`):
            called with the list of p̄ arrays solved so far (one per mesh, the same picked
            steps) and the layer's run (``tau``, ``zdot``, ``p``), it returns the next
            plate scene (a refined in-plane mesh) to solve the same steps on, or None to
            stop. Its decisions must be the same on every rank
            (they are: p̄ is global). None: ``plate`` only.
        compare: a second plate scene (the generalized plane-strain section of a box,
            :mod:`fe_frog.analysis.tier_gps`) solved at the same steps: the steps are then
            screened for tension of either plate (where neither is in tension both are
            bilateral, p̄ = κ θ̄ in each, with the same κ), and its static p̄ is returned too.

    Returns:
        ``tau``, ``zdot``, ``p`` (every step, the layer's own p), ``sample_tau``,
        ``sample_theta_bar`` (the layer's θ̄ = its p by eq. (9)), ``sample_pbar`` (the
        plate's static p̄ for the layer's θ(x), plate units), ``steps_in_tension``,
        ``static_cells``,
        ``seconds_layer``, ``seconds_static``; with ``refine`` also ``levels_pbar`` (p̄ of
        the picked steps on ``plate`` and each refined mesh) and ``levels_cells``; with
        ``compare`` also ``sample_pbar_compare`` (its static p̄ at the same steps) and
        ``compare_cells``.
    """
    from fe_frog.models import make_coupler

    if comm is None:  # the planner's "this process alone"
        from mpi4py import MPI

        comm = MPI.COMM_SELF
    v = layer.values
    tau_end, out_dt = float(v["tau_end"]), float(v["output_dtau"])
    t0 = time.perf_counter()
    model = make_coupler(comm, layer.replace(engine="python") if samples > 0 else layer)
    series, profiles = [(model.tau, model.now.zd, model.now.p)], []
    try:
        if samples > 0:  # the initial state too: θ0 may lift off by itself
            profiles.append(_theta_profile(comm, model))
        for info in model.evolve(tau_end, out_dt):
            series.append((info.tau, info.zdot, info.p))
            if samples > 0:
                profiles.append(_theta_profile(comm, model))
    finally:
        model.destroy()
    t1 = time.perf_counter()
    out = {"tau": np.array([s[0] for s in series]), "zdot": np.array([s[1] for s in series]),
           "p": np.array([s[2] for s in series]), "seconds_layer": t1 - t0}  # fmt: skip
    if samples <= 0:
        return out
    x = profiles[0][0]
    thetas = np.array([th for _, th in profiles])
    tension = _tension(comm, plate, x, thetas)
    if compare is not None:
        tension = np.maximum(tension, _tension(comm, compare, x, thetas))
    order = np.argsort(-tension, kind="stable")
    picked = sorted(int(i) for i in order[:samples] if tension[i] > 0.0)
    st, cells = _static_solver(comm, plate)
    pbar, tbar = [], []
    try:
        for i in picked:
            w = st.solve(lambda X, th=profiles[i][1]: np.interp(X[0], x, th))
            pbar.append(w.pbar)
            tbar.append(w.theta_bar)
    finally:
        st.destroy()
    if compare is not None:
        st, c = _static_solver(comm, compare)
        try:
            out["sample_pbar_compare"] = np.array([st.solve(lambda X, th=profiles[i][1]: np.interp(
                X[0], x, th)).pbar for i in picked])  # fmt: skip
        finally:
            st.destroy()
        out["compare_cells"] = c
    if refine is not None:
        levels, level_cells = [np.array(pbar)], [cells]
        nxt = refine(levels, out) if picked else None
        while nxt is not None:
            st, c = _static_solver(comm, nxt)
            try:
                levels.append(np.array([st.solve(lambda X, th=profiles[i][1]: np.interp(
                    X[0], x, th)).pbar for i in picked]))  # fmt: skip
            finally:
                st.destroy()
            level_cells.append(c)
            nxt = refine(levels, out)
        out.update({"levels_pbar": levels, "levels_cells": level_cells})
    out.update({"sample_tau": out["tau"][picked], "steps_in_tension": int(np.sum(tension > 0)),
                "sample_theta_bar": np.array(tbar), "sample_pbar": np.array(pbar),
                "static_cells": cells, "seconds_static": time.perf_counter() - t1})  # fmt: skip
    return out
