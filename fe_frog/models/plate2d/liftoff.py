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


def _pick(tau: np.ndarray, score: np.ndarray, samples: int) -> list[int]:
    """Half the samples where the wall excess is largest, half spread evenly in time."""
    top = [int(i) for i in np.argsort(-score, kind="stable")[: samples // 2]]
    marks = tau[-1] * np.arange(1, samples - len(top) + 1) / (samples - len(top))
    even = [min(int(np.searchsorted(tau, m * (1.0 - 1e-12))), tau.size - 1) for m in marks]
    return sorted(set(top + even))


def _static_solver(comm, plate: Scene):
    """The plate's static unilateral contact on the plate scene's own mesh, and its cells."""
    v = plate.values
    nu = plate.params.nu1
    if plate["model"] == "plate3d":
        from fe_frog.models.plate3d.model import box_mesh, plate_aspect, plate_width
        from fe_frog.models.plate3d.static import StaticBox

        msh, tags = box_mesh(comm, plate)
        st = StaticBox(msh, tags, plate_aspect(plate), plate_width(plate), nu=nu,
                       ends=v["ends"], sides=v["sides"] or "free",
                       contact="unilateral")  # fmt: skip
    else:
        from fe_frog.models.plate2d.model import plate_aspect, plate_mesh
        from fe_frog.models.plate2d.static import StaticPlate

        msh, tags = plate_mesh(comm, plate)
        st = StaticPlate(msh, tags, plate_aspect(plate), nu=nu, ends=v["ends"],
                         contact="unilateral", plane=v["plane"] or "strain")  # fmt: skip
    cells = comm.allreduce(msh.topology.index_map(msh.topology.dim).size_local)
    return st, int(cells)


def layer_samples(comm, plate: Scene, layer: Scene, *, samples: int = 0) -> dict:
    """Run the 1-D scene ``layer`` and, if ``samples`` > 0, the plate's static contact.

    Collective on ``comm``.

    Args:
        comm: the communicator of the runs.
        plate: the plate scene (``model`` = ``plate2d`` or ``plate3d``): its mesh, ν, faces.
        layer: a 1-D scene (``model = "fe"``, fixed steps) to run to its ``tau_end``.
        samples: at how many steps to solve the static contact (0: the run only): half
            of them the steps where e²/θ_w is largest (θ_w = max θ(±1), the wall excess
            e = θ_w − θ̄: the lift-off term is positively homogeneous in θ, ∝ its size, and
            appears only above a wall concentration e/θ_w, e.g. in the first steps from
            rest), half the first steps at
            or after k ``tau_end``/(samples/2). The run takes the layer's steps and
            milestones (``output_dtau``) on the Python engine, whose state is that of
            every step it yields, and keeps θ(x) of every step (1-D: small).

    Returns:
        ``tau``, ``zdot``, ``p`` (every step, the layer's own p), ``sample_tau``,
        ``sample_theta_bar`` (the layer's θ̄ = its p by eq. (9)), ``sample_pbar`` (the
        plate's static p̄ for the layer's θ(x), plate units), ``static_cells``,
        ``seconds_layer``, ``seconds_static``.
    """
    from fe_frog.models import make_coupler

    v = layer.values
    tau_end, out_dt = float(v["tau_end"]), float(v["output_dtau"])
    t0 = time.perf_counter()
    model = make_coupler(comm, layer.replace(engine="python") if samples > 0 else layer)
    series, profiles = [(model.tau, model.now.zd, model.now.p)], []
    try:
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
    w = np.gradient(x) if x.size > 1 else np.ones(1)  # trapezoidal-like weights for θ̄
    tw = np.array([max(th[0], th[-1]) for _, th in profiles])
    ex = tw - np.array([np.dot(w, th) / np.sum(w) for _, th in profiles])
    score = np.where(tw > 0.0, np.maximum(ex, 0.0) ** 2 / np.where(tw > 0.0, tw, 1.0), 0.0)
    picked = _pick(out["tau"][1:], score, samples)
    st, cells = _static_solver(comm, plate)
    pbar, tbar = [], []
    try:
        for i in picked:
            xs, th = profiles[i]
            w = st.solve(lambda X, xs=xs, th=th: np.interp(X[0], xs, th))
            pbar.append(w.pbar)
            tbar.append(w.theta_bar)
    finally:
        st.destroy()
    out.update({"sample_tau": out["tau"][1:][picked],
                "sample_theta_bar": np.array(tbar), "sample_pbar": np.array(pbar),
                "static_cells": cells, "seconds_static": time.perf_counter() - t1})  # fmt: skip
    return out
