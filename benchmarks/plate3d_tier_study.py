"""The tier study: which model a plate needs, against W/L and H/L.

    python benchmarks/plate3d_tier_study.py [--part static spot regime]
        [--ratios 1 2 4 8 20] [--nx 8 16 32] [--max-cells 70000] [--maps]
        [--regime-ratios 1 2 4 8 20] [--regime-cells 4 8] [--regime-max-cells 20000]
        [--out results/benchmarks/plate3d_tier_study]

Three parts, each writing a CSV (and the PNG ``plate3d_tier_study.png`` of all three):

* ``static``: the unilateral box with every face free for the wall-heated
  θ = cosh(5x)/cosh(5) (the transient's shape), hexahedra with ``nx`` cells across the
  thickness and the same size along y and z (boxes above ``max-cells`` are skipped):
  p̄/(κ θ̄) (κ = 1 − 2ν; bilateral walls give exactly 1, so the excess is the lift-off),
  the lifted-off fraction of the wall area, and the lift-off zone: how far the open
  region reaches in from the ends at mid-width (``end_zone``) and in from the sides at
  mid-height (``side_zone``), each the midpoint between the last open and the first
  closed node (± h/2). Beside it the two 2-D tiers on the same x-z grid: generalized
  plane strain (the W → ∞ limit) and plane strain with free ends (the sides-held box).
  Several ``nx`` give the mesh convergence (``static_convergence`` rows). Not converged
  on equal cells (±0.02 at h = L/8): the converged table is
  ``benchmarks/plate3d_tier_converged.py`` (quarter boxes refined toward the free edges);
* ``spot``: the 3-D spot checks where a cheaper tier is provably exact
  (docs/plate3d.md §3, §6): bilateral walls, every face combination: p̄/(κ θ̄) − 1; the
  unilateral box with the sides held against plate2d plane strain (x-z), and with the ends
  held against the rotated plate2d (x-y, aspect = W/L): the largest difference of the
  wall pressure maps, by max P;
* ``regime``: the paper's case 4 from rest to τ = 40 on the unilateral box, every face
  free, against the κ-scaled 1-D layer on the same x-nodes (the tier the planner
  rejects for this scene): the regime, ż and p̄ at the end, and the transient's peak p̄
  and largest |p̄ − κ p_1D| by the peak: the error the 1-D tier would make in the
  planner's quantity p_max.

Prints each row as it is computed; wall times are per row on this machine.
"""

import argparse
import json
import sys
import time
from pathlib import Path

from fe_frog.output.series import write_records

ROOT = Path(__file__).resolve().parents[1]
NU = 0.3
K3 = 1.0 - 2.0 * NU
K2 = (1.0 - 2.0 * NU) / (1.0 - NU)


def theta_wall_heated(x):
    import numpy as np

    return np.cosh(5.0 * x[0]) / np.cosh(5.0)


def _front(s, open_, h):
    """Distance from s = 0 to the contact front along a line of nodes sorted by s."""
    if not open_[0]:
        return 0.0
    closed = ~open_
    if not closed.any():
        return float(s[-1])
    i = int(closed.argmax())
    return float(s[i - 1]) + 0.5 * h


def _open_area(w, Wa, A, h):
    """Lifted-off fraction of the right wall's area (trapezoidal node weights of the grid)."""
    import numpy as np

    right = w.wall < 0
    y, z = w.y[right], w.z[right]
    wy = np.where(np.isclose(y, 0.0) | np.isclose(y, Wa), 0.5, 1.0)
    wz = np.where(np.isclose(z, 0.0) | np.isclose(z, A), 0.5, 1.0)
    wt = wy * wz
    return float(np.sum(wt * (w.gap[right] > 0.0)) / np.sum(wt))


def _print_map(w):
    """The right wall's contact map, ``o`` open, ``#`` in contact (z up, y across)."""
    import numpy as np

    right = w.wall < 0
    y, z, gap = np.round(w.y[right], 9), np.round(w.z[right], 9), w.gap[right]
    ys, zs = np.unique(y), np.unique(z)
    for zz in zs[::-1]:
        row = "".join("o" if gap[(y == yy) & (z == zz)][0] > 0.0 else "#" for yy in ys)
        print(f"  z = {zz:6.3f}  {row}")


def _zones(w, Wa, A, h):
    """end_zone (along z at mid-width) and side_zone (along y at mid-height), right wall."""
    import numpy as np

    right = w.wall < 0
    y, z, gap = w.y[right], w.z[right], w.gap[right]
    ym = y[np.argmin(np.abs(y - 0.5 * Wa))]
    zm = z[np.argmin(np.abs(z - 0.5 * A))]
    line = np.isclose(y, ym)
    o = np.argsort(z[line])
    end = _front(z[line][o], gap[line][o] > 0.0, h)
    line = np.isclose(z, zm)
    o = np.argsort(y[line])
    side = _front(y[line][o], gap[line][o] > 0.0, h)
    return end, side


def static_part(comm, args):
    from fe_frog.models.plate2d.mesh import structured_plate
    from fe_frog.models.plate2d.static import StaticPlate
    from fe_frog.models.plate3d.mesh import structured_box
    from fe_frog.models.plate3d.static import StaticBox

    rows = []
    for nx in args.nx:
        h = 2.0 / nx
        for A in args.ratios:
            nz = max(1, round(A / h))
            tier2 = {}
            for name, plane in (("gps", "generalized"), ("ps", "strain")):
                sp = StaticPlate(*structured_plate(comm, A, nx, nz), A, nu=NU, ends="free",
                                 contact="unilateral", plane=plane)  # fmt: skip
                w2 = sp.solve(theta_wall_heated)
                sp.destroy()
                tier2[name] = w2.pbar / ((K3 if plane == "generalized" else K2) * w2.theta_bar)
            for Wa in args.ratios:
                ny = max(1, round(Wa / h))
                if nx * ny * nz > args.max_cells:
                    continue
                t0 = time.perf_counter()
                sb = StaticBox(*structured_box(comm, A, Wa, nx, ny, nz), A, Wa, nu=NU,
                               contact="unilateral")  # fmt: skip
                w = sb.solve(theta_wall_heated)
                sb.destroy()
                end, side = _zones(w, Wa, A, h)
                row = {"nx": nx, "h": h, "W_over_L": Wa, "H_over_L": A, "cells": nx * ny * nz,
                       "pbar_3d_over_kappa": w.pbar / (K3 * w.theta_bar),
                       "pbar_gps_over_kappa": tier2["gps"], "pbar_ps_over_kappa2": tier2["ps"],
                       "open_fraction": _open_area(w, Wa, A, h),
                       "end_zone": end, "side_zone": side,
                       "seconds": time.perf_counter() - t0}  # fmt: skip
                rows.append(row)
                _print(comm, "static", row)
                if args.maps and comm.rank == 0:
                    _print_map(w)
    return rows


def spot_part(comm, args):
    import numpy as np

    from fe_frog.models.plate2d.mesh import structured_plate
    from fe_frog.models.plate2d.static import StaticPlate
    from fe_frog.models.plate3d.elasticity3d import kappa3
    from fe_frog.models.plate3d.mesh import structured_box
    from fe_frog.models.plate3d.static import StaticBox

    def theta_along(i):  # heated walls, varying along coordinate i (z: 2, y: 1; 2-D z: 1)
        return lambda x: theta_wall_heated(x) * (1.0 + 0.3 * np.sin(2.0 * x[i]))

    rows = []
    nx = args.spot_nx
    h = 2.0 / nx
    for Wa, A in ((1.0, 1.0), (2.0, 1.0), (1.0, 2.0), (4.0, 2.0)):
        ny, nz = max(1, round(Wa / h)), max(1, round(A / h))
        mesh = structured_box(comm, A, Wa, nx, ny, nz)
        for sides in ("free", "constrained"):
            for ends in ("free", "constrained"):
                sb = StaticBox(*mesh, A, Wa, nu=NU, sides=sides, ends=ends, contact="bilateral")
                w = sb.solve(theta_wall_heated)
                sb.destroy()
                k = kappa3(NU, sides, ends)
                row = {"check": "bilateral: pbar = kappa thetabar", "W_over_L": Wa,
                       "H_over_L": A, "sides": sides, "ends": ends, "nx": nx,
                       "value": w.pbar / (k * w.theta_bar) - 1.0}  # fmt: skip
                rows.append(row)
                _print(comm, "spot", row)
        for sides, ends in (("constrained", "free"), ("free", "constrained")):
            sb = StaticBox(*mesh, A, Wa, nu=NU, sides=sides, ends=ends, contact="unilateral")
            w = sb.solve(theta_along(2 if sides == "constrained" else 1))
            sb.destroy()
            right = w.wall < 0
            if sides == "constrained":  # x-z cross-section: P(z) along every y
                A2, n2, s3 = A, nz, w.z[right]
            else:  # x-y cross-section: P(y) along every z
                A2, n2, s3 = Wa, ny, w.y[right]
            sp = StaticPlate(*structured_plate(comm, A2, nx, n2), A2, nu=NU, ends="free",
                             contact="unilateral")  # fmt: skip
            w2 = sp.solve(theta_along(1))
            sp.destroy()
            P2 = np.interp(s3, w2.z, w2.P)  # the 2-D map at the 3-D nodes (the same nodes)
            row = {"check": f"unilateral, {'sides' if sides == 'constrained' else 'ends'} held: "
                            "3-D map vs plate2d", "W_over_L": Wa, "H_over_L": A,
                   "sides": sides, "ends": ends, "nx": nx,
                   "value": float(np.abs(w.P[right] - P2).max() / np.abs(w2.P).max()),
                   "open_fraction": _open_area(w, Wa, A, h)}  # fmt: skip
            rows.append(row)
            _print(comm, "spot", row)
    return rows


def regime_part(comm, args, out):
    import numpy as np

    from fe_frog.analysis.tiers import cheapest_tier
    from fe_frog.config.scene import Scene
    from fe_frog.run import run_scene

    base = {"contact": "unilateral", "plate_mesh": "structured", "tau_end": args.tau_end,
            "outputs": ["series"], "fields": False, "plots": False, "checkpoint": False,
            "error_estimate": False}  # fmt: skip

    def series(scene, name):
        s = run_scene(comm, scene, out / name, progress=False)
        data = np.genfromtxt(out / name / "timeseries.csv", delimiter=",", names=True)
        return s, data["tau"], data["p"], data["zdot"]

    rows = []
    for cells in args.regime_cells:
        h = 2.0 / cells
        one = Scene.from_dict({**base, "model": "plate3d", "cells": cells, "sides": "free",
                               "contact": "bilateral"})  # fmt: skip
        layer = cheapest_tier(one)  # the κ-scaled 1-D layer on the same x-nodes
        _, t1, p1, _ = series(layer.scene.replace(contact="unilateral"), f"layer_c{cells}")
        p1 = layer.p_factor * p1
        for Wa in args.regime_ratios:
            for A in args.regime_ratios:
                ny, nz = max(1, round(Wa / h)), max(1, round(A / h))
                if cells * ny * nz > args.regime_max_cells:
                    continue
                t0 = time.perf_counter()
                scene = Scene.from_dict({**base, "model": "plate3d", "cells": cells,
                                         "mesh_ny": ny, "mesh_nz": nz, "width_aspect": Wa,
                                         "aspect": A})  # fmt: skip
                s, t, p, zd = series(scene, f"box_c{cells}_W{Wa:g}_H{A:g}")
                d = s["diagnostics"]
                q1 = np.interp(t, t1, p1)  # the layer at the box's output times
                row = {"cells": cells, "W_over_L": Wa, "H_over_L": A, "regime": d.get("regime"),
                       "zdot_end": float(zd[-1]), "p_end_over_kappa": float(p[-1] / K3),
                       "p_max": float(p.max()), "p_max_layer": float(p1.max()),
                       "p_max_rel_diff": float(p.max() / p1.max() - 1.0),
                       "max_abs_p_diff_over_pmax": float(np.abs(p - q1).max() / p1.max()),
                       "seconds": time.perf_counter() - t0}  # fmt: skip
                rows.append(row)
                _print(comm, "regime", row)
    return rows


def _print(comm, part, row):
    if comm.rank == 0:
        print(part, json.dumps({k: (float(f"{v:.5g}") if isinstance(v, float) else v)
                                for k, v in row.items()}), flush=True)  # fmt: skip


def _write(out, name, rows):
    if not rows:
        return
    write_records(out / name, rows)


def _plot(out, static, regime):
    from fe_frog.output.plotting import new_figure

    fig = new_figure(figsize=(13, 4.2))
    ax = fig.subplots(1, 3)
    heights = sorted({r["H_over_L"] for r in static} | {r["H_over_L"] for r in regime})
    color = {A: f"C{i}" for i, A in enumerate(heights)}
    nxs = sorted({r["nx"] for r in static})
    styles = dict(zip(nxs, ("o:", "s--", "^-", "v-."), strict=False))
    for nx in nxs:
        for A in heights:
            sel = [r for r in static if r["nx"] == nx and r["H_over_L"] == A]
            if len(sel) < 2:
                continue
            ws = [r["W_over_L"] for r in sel]
            lab = f"H/L = {A:g}" if nx == nxs[0] else None
            for k, key in enumerate(("pbar_3d_over_kappa", "open_fraction")):
                ax[k].semilogx(ws, [r[key] for r in sel], styles[nx], color=color[A], ms=3,
                               label=lab)  # fmt: skip
    ax[0].set_xlabel("W/L")
    ax[0].set_ylabel("p̄ / ((1 − 2ν) θ̄), unilateral static")
    ax[0].set_title("every face free; nx = " + ", ".join(f"{n} ({styles[n][1:] or '-'})"
                    for n in nxs), fontsize=8)  # fmt: skip
    ax[1].set_xlabel("W/L")
    ax[1].set_ylabel("lifted-off fraction of the wall area")
    ax[0].legend(fontsize=7)
    marks = dict(zip(sorted({r["cells"] for r in regime}), ("o:", "s-", "^-"), strict=False))
    for cells, mk in marks.items():
        for A in heights:
            sel = [r for r in regime if r["cells"] == cells and r["H_over_L"] == A]
            if not sel:
                continue
            ax[2].semilogx([r["W_over_L"] for r in sel],
                           [100 * r["max_abs_p_diff_over_pmax"] for r in sel], mk, ms=3,
                           color=color[A], label=f"cells {cells}, H/L = {A:g}")  # fmt: skip
    ax[2].set_xlabel("W/L")
    ax[2].set_ylabel("max |p̄ − κ p_1D| / max p [%], case 4")
    ax[2].set_title("the 1-D tier's transient error (unilateral box)", fontsize=8)
    ax[2].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out / "plate3d_tier_study.png", dpi=110)


def main(argv=None) -> int:
    from fe_frog.fem._dolfinx import MPI

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", nargs="+", default=["static", "spot", "regime"],
                    choices=["static", "spot", "regime"])  # fmt: skip
    ap.add_argument("--ratios", type=float, nargs="+", default=[1.0, 2.0, 4.0, 8.0, 20.0])
    ap.add_argument("--nx", type=int, nargs="+", default=[8, 16, 32])
    ap.add_argument("--max-cells", type=int, default=70_000)
    ap.add_argument("--maps", action="store_true", help="static: print the contact maps")
    ap.add_argument("--spot-nx", type=int, default=8)
    ap.add_argument("--regime-ratios", type=float, nargs="+", default=[1.0, 2.0, 4.0, 8.0, 20.0])
    ap.add_argument("--regime-cells", type=int, nargs="+", default=[4, 8])
    ap.add_argument("--regime-max-cells", type=int, default=20_000)
    ap.add_argument("--tau-end", type=float, default=40.0)
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks" / "plate3d_tier_study"))
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    out = Path(args.out)
    if comm.rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    comm.barrier()
    static = static_part(comm, args) if "static" in args.part else []
    spot = spot_part(comm, args) if "spot" in args.part else []
    regime = regime_part(comm, args, out) if "regime" in args.part else []
    if comm.rank == 0:
        _write(out, "static.csv", static)
        _write(out, "spot.csv", spot)
        _write(out, "regime.csv", regime)
        if static or regime:
            _plot(out, static, regime)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
