"""The case-4 regime of the unilateral box on meshes refined toward the free edges (§6).

    python benchmarks/plate3d_regime_converged.py [--boxes 1 1 2 2 4 4 1 4]
        [--levels 8 16 32] [--nx 8] [--dt 0.01] [--scheme bdf2] [--tau-end 40]
        [--zone 0.5] [--h-max 1.0] [--sized-rtol 0.02] [--stickslip]
        [--quick] [--table-only [--join DIR ...]]
        [--out results/benchmarks/plate3d_regime_converged]
    python benchmarks/plate3d_regime_converged.py --spread LEVEL --boxes W H [--map-tau T ...]
    python benchmarks/plate3d_regime_converged.py --map-profiles MAP.csv ...

The paper's case 4 (ε1 = 800, m0 = 0.14, Bi = 5, from rest) on the unilateral box, every
face free, against the κ-scaled 1-D layer (κ = 1 − 2ν) on the same x-nodes and steps (the
tier the planner rejects or takes by its estimate, docs/plate3d.md §6). Each box is run
on its quarter y < W/2, z < H/2 with rollers on the symmetry planes (``quarter_tags``;
θ, u and P stay symmetric, so the quarter is the whole box, as in the static study
``plate3d_tier_converged.py``), on hexahedral tensor meshes: x uniform with ``nx``
cells (the layer's FE nodes, so p̄ − κ p_1D is the in-plane lift-off term only), y and
z refined toward the free faces as the converged static study does (``edge_nodes``:
h_zone = 1/level within ``zone`` of y = 0, z = 0, then doubling up to ``h_max``). The
levels halve h_zone.

Per run (rows.csv): the regime of the run's diagnosis, the period if any, the final ż
and p̄ (and p̄/κ, the layer's units), the transient error of the layer
e = max_τ |p̄ − κ p_1D| / max_τ κ p_1D (the layer interpolated to the box's steps, which
are the same steps), the time of that maximum, p_max, dofs, seconds. Per box
(table.csv): e and p_max extrapolated over the last three levels as in
``plate3d_tier_converged.extrapolate`` (Richardson at the observed rate where it is
established, else the finest value with the last difference).

``--sized-rtol``: the planner's sizing (``plan_scene`` with ``accuracy.rtol``, ``p_max``,
the lift-off hook; nx, scheme and dt given) picks the equal in-plane cells of the whole
box for the first box; that mesh is run (as its quarter) and its p̄ series compared with
the finest graded level: max_τ |p̄_sized − p̄_finest| / max p̄_finest against rtol.
``--stickslip``: the boxes (instead of case 4) with ε1, γ, m0 given so that the κ-scaled
layer *is* case 4 (ε1 = 800/κ, γ = γ4/κ, m0 = 0.14 κ): the layer sticks and slips, the
box lifts off.
``--quick``: one small box, two coarse levels, τ ≤ 2 (a smoke run, not a result).
``--uniform-flux``, ``--flux-gain G`` (with ``--spread``; an experiment, not a scene key):
the frictional flux shape P/p̄ replaced by 1 + G (P/p̄ − 1) (``flux_gain``; G = 0: uniform).
``--spread LEVEL``: one run of the first box at that level, the right wall's min and max
P/p̄ (and where the max sits) and its open fraction every unit τ (spread_*.csv: the
non-uniform pressure p̄ does not see while the wall is closed); with ``--map-tau`` the
whole wall map at those τ (map_*_tau*.csv), which ``--map-profiles`` reads back as lines.
Run rows carry ``tau_depart``, the first τ ≥ 5 where |p̄ − κ p_1D| passes 1e-4 of max p.
"""

import argparse
import json
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from plate3d_tier_converged import extrapolate, read_rows
from plate3d_tier_study import K3

from fe_frog.output.series import write_records

ROOT = Path(__file__).resolve().parents[1]
G4 = 1.8683333333333334  # the default γ (Scene.from_dict({}).groups), as plate_layer_error.py


@contextmanager
def quarter_mesh(xs, ys, zs):
    """Make the plate3d model build the quarter box on these node lines (collective)."""
    import fe_frog.models.plate3d.model as pm
    from fe_frog.models.plate3d.mesh import quarter_tags, tensor_box

    old = pm.box_mesh

    def make(comm, scene):
        msh, ft = tensor_box(comm, xs, ys, zs)
        return msh, quarter_tags(msh, ft)

    pm.box_mesh = make
    try:
        yield
    finally:
        pm.box_mesh = old


@contextmanager
def flux_gain(gain=1.0):
    """The origin experiment (``--uniform-flux``, ``--flux-gain``; benchmark only, not a
    scene key): the frictional flux shape s = P/p̄ replaced by 1 + gain (P/p̄ − 1), so its
    non-uniform part is scaled by ``gain`` and the mean kept (the wall mean of P/p̄ is 1).
    gain = 0 (``--uniform-flux``): s ≡ 1, the frictional heat κ p̄ spread evenly over the
    walls whatever P(y, z) is, which cuts the only path from P(y, z) back to θ while the
    wall is closed; gain = 1: the model as it is (nothing patched). Collective."""
    from fe_frog.models.plate2d.model import PlateThermal

    old = PlateThermal._shape_of

    def scaled(self, st):
        s = old(self, st)
        return None if s is None else 1.0 + gain * (s - 1.0)

    if gain != 1.0:
        PlateThermal._shape_of = scaled
    try:
        yield
    finally:
        PlateThermal._shape_of = old


def nodes(Wa, A, level, args):
    import numpy as np

    from fe_frog.models.plate3d.mesh import edge_nodes

    he = 1.0 / level
    xs = np.linspace(-1.0, 1.0, args.nx + 1)
    ys = edge_nodes(0.5 * Wa, he, args.zone, max(args.h_max, he))
    zs = edge_nodes(0.5 * A, he, args.zone, max(args.h_max, he))
    return xs, ys, zs


def base(args, stickslip=False):
    d = {"contact": "unilateral", "plate_mesh": "structured", "tau_end": args.tau_end,
         "cells": args.nx, "dt": args.dt, "scheme": args.scheme, "adaptive": False,
         "outputs": ["series"], "fields": False, "plots": False, "checkpoint": False,
         "error_estimate": False}  # fmt: skip
    if getattr(args, "shape_tol", None) is not None:
        d["shape_tol"] = args.shape_tol
    if stickslip:
        d.update({"eps1": 800.0 / K3, "gamma": G4 / K3, "m0": 0.14 * K3})
    return d


def series(comm, scene, run_dir):
    import numpy as np

    from fe_frog.run import run_scene

    s = run_scene(comm, scene, run_dir, progress=False)
    data = np.genfromtxt(run_dir / "timeseries.csv", delimiter=",", names=True)
    return s, data["tau"], data["p"], data["zdot"]


def layer_run(comm, args, out, stickslip):
    """The κ-scaled 1-D layer on the box's x-nodes and steps: (τ, κ p_1D, diagnostics)."""
    from fe_frog.analysis.tiers import cheapest_tier
    from fe_frog.config.scene import Scene

    one = Scene.from_dict({**base(args, stickslip), "model": "plate3d", "sides": "free",
                           "contact": "bilateral", "width_aspect": 1.0, "aspect": 1.0,
                           "mesh_ny": 1, "mesh_nz": 1})  # fmt: skip
    layer = cheapest_tier(one)
    tag = "_ss" if stickslip else ""
    s, t, p, _ = series(comm, layer.scene.replace(contact="unilateral"),
                        out / f"layer_nx{args.nx}_dt{args.dt:g}{tag}")  # fmt: skip
    return t, layer.p_factor * p, s["diagnostics"]


def run_name(Wa, A, label, nx, dt, stickslip) -> str:
    return f"box_W{Wa:g}_H{A:g}_{label}_nx{nx:g}_dt{dt:g}" + ("_ss" if stickslip else "")


#: the departure from the layer: |p̄ − κ p_1D| above this share of max κ p_1D after DEPART_T0
#: (the lift-off transient before it reaches 3e-4 at W = H = L; after τ = 5 a run that
#: follows the layer stays below 3e-5)
DEPART_E, DEPART_T0 = 1e-4, 5.0


def departure(t, p, q) -> float | None:
    """The first τ ≥ DEPART_T0 where |p − q| passes DEPART_E × max q (None: never)."""
    import numpy as np

    hit = np.flatnonzero((t >= DEPART_T0) & (np.abs(p - q) > DEPART_E * np.abs(q).max()))
    return float(t[hit[0]]) if hit.size else None


def fill_departures(rows) -> None:
    """``tau_depart`` for rows written before it existed, from their ``*_p.csv`` if kept
    ("never": the run stays with the layer; left empty where the series is not kept)."""
    import numpy as np

    for r in rows:
        if r.get("tau_depart") not in (None, ""):
            continue
        name = run_name(r["W_over_L"], r["H_over_L"], r["level"], r["nx"], r["dt"],
                        bool(r["stickslip"]))  # fmt: skip
        path = Path(r["run_dir"]) / f"{name}_p.csv"
        if path.exists():
            t, p, q = np.loadtxt(path, delimiter=",", skiprows=1).T
            r["tau_depart"] = departure(t, p, q) or "never"


def box_run(comm, args, out, Wa, A, ys, zs, label, lay, stickslip=False):
    import numpy as np

    from fe_frog.config.scene import Scene

    xs = np.linspace(-1.0, 1.0, args.nx + 1)
    scene = Scene.from_dict({**base(args, stickslip), "model": "plate3d",
                             "width_aspect": 0.5 * Wa, "aspect": 0.5 * A,
                             "sides": "constrained", "ends": "constrained",
                             "mesh_ny": ys.size - 1, "mesh_nz": zs.size - 1})  # fmt: skip
    name = run_name(Wa, A, label, args.nx, args.dt, stickslip)
    t0 = time.perf_counter()
    with quarter_mesh(xs, ys, zs):
        s, t, p, zd = series(comm, scene, out / name)
    t1, p1, d1 = lay
    d = s["diagnostics"]
    q1 = np.interp(t, t1, p1)
    diff = np.abs(p - q1)
    i = int(diff.argmax())
    row = {"W_over_L": Wa, "H_over_L": A, "level": label, "stickslip": int(stickslip),
           "h_zone_y": float(ys[1] - ys[0]), "h_zone_z": float(zs[1] - zs[0]),
           "ny_q": ys.size - 1, "nz_q": zs.size - 1, "nx": args.nx, "dt": args.dt,
           "scheme": args.scheme, "tau_end": args.tau_end,
           "dofs_elastic": s.get("model", {}).get("dofs_elastic"),
           "regime": d.get("regime"), "period": d.get("period"),
           "regime_layer": d1.get("regime"), "period_layer": d1.get("period"),
           "zdot_end": float(zd[-1]), "p_end": float(p[-1]), "p_end_over_kappa": float(p[-1] / K3),
           "p_max": float(p.max()), "p_max_layer": float(p1.max()),
           "e_layer": float(diff[i] / p1.max()), "tau_at_e": float(t[i]),
           "tau_depart": departure(t, p, q1) or "never",
           "steps": int(t.size - 1), "seconds": time.perf_counter() - t0,
           "run_dir": str(out)}  # fmt: skip
    np.savetxt(out / f"{name}_p.csv", np.column_stack([t, p, q1]), delimiter=",",
               header="tau,p,kappa_p_layer", comments="")  # fmt: skip
    if comm.rank == 0:
        print("row", json.dumps({k: (float(f"{v:.6g}") if isinstance(v, float) else v)
                                 for k, v in row.items()}), flush=True)  # fmt: skip
    return row


def write_map(out, Wa, A, level, args, tau, w):
    """The wall map of one state (rank 0): per node of the quarter's walls y, z (y = 0, z = 0
    the free faces, y = W/2, z = H/2 the symmetry planes), P by p̄ and the gap on both
    walls, θ on the right wall. Writes map_*_tau*.csv."""
    import numpy as np

    r, left = w["right"], w["left"]
    if not (np.allclose(r["y"], left["y"]) and np.allclose(r["z"], left["z"])):
        raise RuntimeError("the two walls' nodes differ: not a tensor box")
    rows = [{"tau": tau, "y": float(r["y"][i]), "z": float(r["z"][i]),
             "P_over_p_right": float(r["P"][i] / w["pbar"]),
             "P_over_p_left": float(left["P"][i] / w["pbar"]),
             "gap_right": float(r["gap"][i]), "gap_left": float(left["gap"][i]),
             "theta_right": float(r["theta"][i])} for i in range(r["P"].size)]  # fmt: skip
    write_records(out / f"map_W{Wa:g}_H{A:g}_L{level}_nx{args.nx}_tau{tau:g}.csv", rows)


def map_profiles(path) -> dict:
    """One wall map (:func:`write_map`) read back as lines: the right wall's P/p̄ and θ along
    the centre plane z = H/2, along the free face z = 0 (both against y), the extremes and
    where they sit, and the right wall against the left."""
    import numpy as np

    d = np.genfromtxt(path, delimiter=",", names=True)
    y, z = np.round(d["y"], 9) + 0.0, np.round(d["z"], 9) + 0.0
    ys, zs = np.unique(y), np.unique(z)
    order = np.lexsort((z, y))
    P = d["P_over_p_right"][order].reshape(ys.size, zs.size)
    th = d["theta_right"][order].reshape(ys.size, zs.size)
    i, j = np.unravel_index(P.argmax(), P.shape)
    k, m = np.unravel_index(P.argmin(), P.shape)
    r = lambda a: [float(f"{v:.4g}") for v in a]  # noqa: E731
    return {
        "file": Path(path).name,
        "tau": float(d["tau"][0]),
        "y": r(ys),
        "P_max": float(P.max()),
        "at_max": [float(ys[i]), float(zs[j])],
        "P_min": float(P.min()),
        "at_min": [float(ys[k]), float(zs[m])],
        "P_centre_plane": r(P[:, -1]),
        "P_free_face": r(P[:, 0]),
        "theta_centre_plane": r(th[:, -1]),
        "theta_spread": float(th.max() - th.min()),
        "left_vs_right": float(np.abs(d["P_over_p_right"] - d["P_over_p_left"]).max()),
    }


def spread_run(comm, args, out, Wa, A, level, every=1.0):
    """The wall pressure map's spread along one run (the mode p̄ does not see while the wall
    is closed: p̄ = κ θ̄ for any θ in full contact): every ``every`` in τ, p̄, min and max
    of P on the right wall by p̄ (and where the max sits), P at the box's centre by p̄
    (the quarter's corner y = W/2, z = H/2), and the open fraction of its nodes. Writes
    spread_*.csv; at the τ of ``args.map_tau`` (multiples of ``every``) the whole wall map
    (:func:`write_map`). Also p̄ at every step against the κ-scaled layer's on the same
    steps (spread_*_p.csv) and its ``tau_depart`` (printed)."""
    import numpy as np

    from fe_frog.config.scene import Scene
    from fe_frog.run import make_model

    xs, ys, zs = nodes(Wa, A, level, args)
    scene = Scene.from_dict({**base(args), "model": "plate3d", "width_aspect": 0.5 * Wa,
                             "aspect": 0.5 * A, "sides": "constrained", "ends": "constrained",
                             "mesh_ny": ys.size - 1, "mesh_nz": zs.size - 1})  # fmt: skip
    rows, steps = [], []
    gain = 0.0 if getattr(args, "uniform_flux", False) else getattr(args, "flux_gain", 1.0)
    tag = "_uniform" if gain == 0.0 else ("" if gain == 1.0 else f"_gain{gain:g}")
    with quarter_mesh(xs, ys, zs), flux_gain(gain):
        m = make_model(comm, scene)
        for info in m.evolve(args.tau_end, every):
            steps.append((info.tau, info.p))
            if not info.milestone:
                continue
            w = m.wall_profile()
            if comm.rank == 0:
                P, y, z = w["right"]["P"], w["right"]["y"], w["right"]["z"]
                k = int(P.argmax())
                c = int(np.argmin((y - y.max()) ** 2 + (z - z.max()) ** 2))  # the box's centre
                rows.append({"tau": info.tau, "p": info.p, "P_min_over_p": P.min() / w["pbar"],
                             "P_max_over_p": P.max() / w["pbar"],
                             "y_at_max": float(w["right"]["y"][k]),
                             "z_at_max": float(w["right"]["z"][k]),
                             "open_nodes": float(np.mean(w["right"]["gap"] > 0.0)),
                             "P_centre_over_p": float(P[c] / w["pbar"])})  # fmt: skip
                print("spread", json.dumps(rows[-1]), flush=True)
                if any(abs(info.tau - t) < 1e-6 * every for t in args.map_tau or ()):
                    write_map(out, Wa, A, level, args, info.tau, w)
        m.destroy()
    t, p = np.array(steps).T
    t1, p1, _ = layer_run(comm, args, out, False)
    q1 = np.interp(t, t1, p1)
    dep = departure(t, p, q1) or "never"
    stem = f"spread_W{Wa:g}_H{A:g}_L{level}_nx{args.nx}{_h_tag(args)}{tag}"
    if comm.rank == 0:
        write_records(out / f"{stem}.csv", rows)
        np.savetxt(out / f"{stem}_p.csv", np.column_stack([t, p, q1]), delimiter=",",
                   header="tau,p,kappa_p_layer", comments="")  # fmt: skip
        print("tau_depart", json.dumps({"file": stem, "tau_depart": dep,
                                        "e_layer": float(np.abs(p - q1).max() / p1.max())}),
              flush=True)  # fmt: skip


def _h_tag(args) -> str:
    """The far-cell size and step in a spread file's name where they are not the defaults."""
    tol = getattr(args, "shape_tol", None)
    return (f"_hmax{args.h_max:g}" if args.h_max != 1.0 else "") + (
        f"_dt{args.dt:g}" if args.dt != 0.01 else "") + (
        f"_stol{tol:g}" if tol is not None else "")


def sized_mesh(comm, args, Wa, A):
    """The planner's in-plane cells for the whole box (nx, scheme, dt given): (ny, nz, plan)."""
    from fe_frog.analysis.planner import plan_scene
    from fe_frog.config.scene import Scene
    from fe_frog.run import lift_off_samples

    sc = {**base(args), "model": "auto", "width_aspect": Wa, "aspect": A, "sides": "free",
          "ends": "free", "outputs": ["series", "fields"], "fields": True,
          "accuracy_rtol": args.sized_rtol, "accuracy_quantities": ["p_max"]}  # fmt: skip
    t0 = time.perf_counter()
    plan = plan_scene(Scene.from_dict(sc), comm=comm, lift_off=lift_off_samples)
    s = plan.scene
    info = {"plan_seconds": time.perf_counter() - t0, "one_line": plan.one_line(),
            "levels": plan.tier.get("sizing", {}).get("levels"), "warnings": plan.warnings}
    return s["mesh_ny"], s["mesh_nz"], info


def compare(out, a, b):
    """max_τ |p_a − p_b| / max p_b on a's steps (the same steps)."""
    import numpy as np

    pa = np.loadtxt(out / a, delimiter=",", skiprows=1)
    pb = np.loadtxt(out / b, delimiter=",", skiprows=1)
    q = np.interp(pa[:, 0], pb[:, 0], pb[:, 1])
    return float(np.abs(pa[:, 1] - q).max() / pb[:, 1].max())


#: what a study varies, its size (halved per level) and the row keys it keeps fixed
STUDIES = {"level": ("h_zone_y", ("nx", "dt")), "nx": ("h_x", ("h_zone_y", "dt")),
           "dt": ("dt", ("h_zone_y", "nx"))}


def _depart(r) -> str:
    """A row's ``tau_depart`` as text: the τ, "never", or "-" where it is not known."""
    v = r.get("tau_depart")
    return f"{v:.4g}" if isinstance(v, float) else str(v or "-")


def make_table(rows, vary="level"):
    """Per box and fixed other keys: e and p_max extrapolated over the ``vary`` sequence."""
    size, fixed = STUDIES[vary]
    seen, runs = set(), []
    for r in rows:  # one row per run (joined folders may repeat one: the same numbers)
        k = (r["W_over_L"], r["H_over_L"], r["stickslip"], r["level"], r["nx"], r["dt"])
        if str(r["level"]).startswith("L") and k not in seen:
            seen.add(k)
            runs.append(dict(r, h_x=2.0 / r["nx"]))
    rows = runs
    tab = []
    key = ("W_over_L", "H_over_L", "stickslip", *fixed)
    for g in sorted({tuple(r[k] for k in key) for r in rows}):
        seq = sorted((r for r in rows if tuple(r[k] for k in key) == g),
                     key=lambda r: r[size], reverse=True)  # fmt: skip
        if len(seq) < 2:
            continue
        rec = dict(zip(key, g, strict=True))
        rec.update({"vary": vary, "levels": len(seq),
                    "sizes": " ".join(f"{r[size]:.6g}" for r in seq),
                    "regimes": "/".join(sorted({str(r["regime"]) for r in seq})),
                    "periods": " ".join(f"{r['period']:.6g}" if isinstance(r["period"], float)
                                        else "-" for r in seq),
                    "tau_depart": " ".join(_depart(r) for r in seq),
                    "zdot_end": seq[-1]["zdot_end"], "p_end": seq[-1]["p_end"],
                    "dofs_finest": seq[-1]["dofs_elastic"],
                    "seconds": sum(r["seconds"] for r in seq)})  # fmt: skip
        for q in ("e_layer", "p_max"):
            vals = [r[q] for r in seq]
            lim, err, rate, how = extrapolate(vals)
            rec.update({f"{q}_levels": " ".join(f"{v:.6g}" for v in vals),
                        f"{q}_limit": lim, f"{q}_err": err, f"{q}_q": rate,
                        f"{q}_how": how})  # fmt: skip
        tab.append(rec)
        print("table", json.dumps(rec), flush=True)
    return tab


def _plot(out, rows, tab):
    """Left: e against h_zone per box (dotted: the limit). Right: the error for τ ≤ 2."""
    import numpy as np

    from fe_frog.output.plotting import new_figure

    fig = new_figure(figsize=(10, 4))
    ax = fig.subplots(1, 2)
    key = ("W_over_L", "H_over_L", "stickslip", "nx", "dt")
    for i, t in enumerate(tab):
        sel = sorted((r for r in rows if str(r["level"]).startswith("L")
                      and tuple(r[k] for k in key) == tuple(t[k] for k in key)),
                     key=lambda r: r["h_zone_y"])  # fmt: skip
        lab = (f"W/L = {t['W_over_L']:g}, H/L = {t['H_over_L']:g}, nx = {t['nx']:g}, "
               f"dt = {t['dt']:g}" + (" (stick-slip groups)" if t["stickslip"] else ""))
        ax[0].loglog([r["h_zone_y"] for r in sel], [r["e_layer"] for r in sel], "o-",
                     color=f"C{i}", ms=3, label=lab)  # fmt: skip
        ax[0].axhline(t["e_layer_limit"], color=f"C{i}", lw=0.6, ls=":")
        f = sel[0]  # the finest level
        name = run_name(f["W_over_L"], f["H_over_L"], f["level"], f["nx"], f["dt"],
                        f["stickslip"])  # fmt: skip
        path = Path(f["run_dir"]) / f"{name}_p.csv"
        if path.exists():
            d = np.loadtxt(path, delimiter=",", skiprows=1)
            m = d[:, 0] <= 2.0
            ax[1].plot(d[m, 0], (d[m, 1] - d[m, 2]) / d[:, 2].max(), color=f"C{i}", lw=0.8)
    ax[0].set_xlabel("h_zone [L] (in-plane cells at the free edges)")
    ax[0].set_ylabel("e = max |p̄ − κ p_1D| / max κ p_1D")
    ax[0].set_title("case 4, unilateral box, every face free (dotted: the limit)", fontsize=8)
    ax[0].legend(fontsize=5)
    ax[1].set_xlabel("τ")
    ax[1].set_ylabel("(p̄ − κ p_1D) / max κ p_1D, finest level")
    ax[1].set_title("τ ≤ 2 only: a later departure (W = H = 20 L, τ ≈ 26) is not drawn",
                    fontsize=8)  # fmt: skip
    fig.tight_layout()
    fig.savefig(out / "plate3d_regime_converged.png", dpi=110)


def main(argv=None) -> int:
    import numpy as np

    from fe_frog.fem._dolfinx import MPI

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--boxes", type=float, nargs="+", default=[1, 1, 2, 2, 4, 4, 1, 4],
                    metavar="W H")  # fmt: skip
    ap.add_argument("--levels", type=int, nargs="*", default=[8, 16, 32])
    ap.add_argument("--nx", type=int, default=8)
    ap.add_argument("--dt", type=float, default=0.01)
    ap.add_argument("--scheme", default="bdf2")
    ap.add_argument("--tau-end", type=float, default=40.0)
    ap.add_argument("--zone", type=float, default=0.5)
    ap.add_argument("--h-max", type=float, default=1.0)
    ap.add_argument("--sized-rtol", type=float, default=None)
    ap.add_argument("--stickslip", action="store_true")
    ap.add_argument("--shape-tol", type=float, default=None,
                    help="the plate's shape_tol (default: the scene default, 1e-4)")  # fmt: skip
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--spread", type=int, default=None, metavar="LEVEL",
                    help="only the wall-pressure spread of the first box at this level")
    ap.add_argument(
        "--map-tau",
        type=float,
        nargs="*",
        default=None,
        metavar="TAU",
        help="with --spread: write the wall map P(y, z) at these τ (whole numbers)",
    )
    ap.add_argument(
        "--map-profiles",
        nargs="+",
        default=None,
        metavar="CSV",
        help="only print these wall maps' lines (map_profiles) and stop",
    )
    ap.add_argument("--uniform-flux", action="store_true",
                    help="with --spread: the experiment s = P/p̄ ≡ 1 (flux_gain 0)")
    ap.add_argument("--flux-gain", type=float, default=1.0,
                    help="with --spread: the flux shape 1 + G (P/p̄ − 1) (flux_gain)")
    ap.add_argument("--table-only", action="store_true")
    ap.add_argument("--join", nargs="+", default=None, metavar="DIR",
                    help="with --table-only: the rows.csv of these output folders too")
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks" /
                                         "plate3d_regime_converged"))  # fmt: skip
    args = ap.parse_args(argv)
    if args.map_profiles:
        for f in args.map_profiles:
            print("map", json.dumps(map_profiles(f)), flush=True)
        return 0
    if args.quick:
        args.boxes, args.levels, args.tau_end = [1.0, 1.0], [4, 8], 2.0
    comm = MPI.COMM_WORLD
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = read_rows(out / "rows.csv") if (out / "rows.csv").exists() else []
    for d in (args.join or []) if args.table_only else []:
        rows += read_rows(Path(d) / "rows.csv")
    fill_departures(rows)
    if args.table_only and args.join:
        write_records(out / "rows_joined.csv", rows)
    if args.spread:
        spread_run(comm, args, out, args.boxes[0], args.boxes[1], args.spread)
        return 0
    if not args.table_only:
        ss = args.stickslip
        lay = layer_run(comm, args, out, ss)
        for Wa, A in zip(args.boxes[::2], args.boxes[1::2], strict=True):
            for level in args.levels:
                _, ys, zs = nodes(Wa, A, level, args)
                rows.append(box_run(comm, args, out, Wa, A, ys, zs, f"L{level}", lay, ss))
                write_records(out / "rows.csv", rows)
        if args.sized_rtol and not ss:
            Wa, A = args.boxes[0], args.boxes[1]
            ny, nz, info = sized_mesh(comm, args, Wa, A)
            if comm.rank == 0:
                print("plan", json.dumps(info, default=str), flush=True)
                (out / f"plan_W{Wa:g}_H{A:g}.json").write_text(json.dumps(info, default=str))
            if ny % 2 or nz % 2:
                print(f"sized mesh {ny} x {nz} is not a quarter's double: not run", flush=True)
            else:
                ys, zs = np.linspace(0, 0.5 * Wa, ny // 2 + 1), np.linspace(0, 0.5 * A, nz // 2 + 1)
                r = box_run(comm, args, out, Wa, A, ys, zs, "sized", lay)
                fin = min((x for x in rows if (x["W_over_L"], x["H_over_L"]) == (Wa, A)
                           and not x["stickslip"] and str(x["level"]).startswith("L")
                           and x["nx"] == args.nx and x["dt"] == args.dt),
                          key=lambda x: x["h_zone_y"])  # fmt: skip
                r["rtol"] = args.sized_rtol
                r["vs_finest"] = compare(
                    out, run_name(Wa, A, "sized", args.nx, args.dt, False) + "_p.csv",
                    run_name(Wa, A, fin["level"], args.nx, args.dt, False) + "_p.csv")
                r["p_max_vs_finest"] = abs(r["p_max"] / fin["p_max"] - 1.0)
                print("sized", json.dumps(r), flush=True)
                rows.append(r)
                write_records(out / "rows.csv", rows)
    tab = make_table(rows)
    checks = make_table(rows, "nx") + make_table(rows, "dt")
    if tab:
        write_records(out / "table.csv", tab)
        _plot(out, rows, tab)
    if checks:
        write_records(out / "checks.csv", checks)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
