"""The converged tier study: static unilateral lift-off against W/L, H/L (docs/plate3d.md §6).

    python benchmarks/plate3d_tier_converged.py --part converged tiers2d
        [--ratios 1 2 4 8 20] [--levels 8 16 32] [--nx2d 16 32 64 128]
        [--boxes W H ...] [--zone 0.5] [--h-max 1.0] [--bulk-check 2 2]
        [--table-only [--join CSV ...] [--far-err 1e-3]]
        [--out results/benchmarks/plate3d_tier_converged]

docs/plate3d.md §6 quotes `--part converged --levels 8 16 32 --h-max 1.0` (the W = 20
boxes in a second process with `--boxes`), joined by `--table-only --join ... --far-err
1e-3`; `--bulk-check 2 2 --levels 32 --h-max 1.0`; `--zone 0.25 --levels 16 32 64`
for W = H = L and 2 L (h_zone = L/64 fits only with the smaller zone).

The static unilateral contact of θ = cosh(5x)/cosh(5) (the wall-heated shape of
``plate3d_tier_study.py --part static``), every face free, p̄ by κθ̄ (κ = 1 − 2ν).

* ``converged``: every (W/L, H/L) with W ≥ H from ``--ratios`` (the free box with θ = θ(x)
  is symmetric in W ↔ H, so (H, W) is the same box turned). Each box is solved on its
  quarter y < W/2, z < H/2 (rollers on the symmetry planes, ``quarter_tags``; the whole
  box's solution, tests/test_plate3d_tier_converged.py) on hexahedral tensor meshes
  refined toward the free edges: in y and z, cells h_zone = 1/level within 0.5 L of the
  free faces, then cells doubling per cell up to ``--h-max`` (the far field, where the
  solution depends on x only); in x, h_zone within ``--x-zone`` of each wall, then
  doubling up to ``--hx-max``. The levels halve h_zone (zone and far cells fixed). Per
  box and level: p̄/(κθ̄), the contact front at mid-edge (the side y = 0 on z = H/2, and
  the end z = 0 on y = W/2: the midpoint between the last open and the first closed node,
  resolution ± h_zone/2), the lifted-off fraction of the wall area. Then per box: the
  observed rate q = log2(|d1|/|d2|) of the last three levels and, where it is established
  (both increments of one sign, 0.5 ≤ q ≤ 4), the Richardson limit with the last
  correction as error bar; else the finest value with the last difference as error bar.
  Each box runs in its own process (``--box W H``), so its peak RSS is its own.
  ``--bulk-check W H`` reruns one box at the finest level with the far cells halved
  (h_max/2, hx_max/2): the far-field mesh error, added to the error bars as stated.
* ``tiers2d``: plate2d with free ends, plane strain (p̄ by (1 − 2ν)/(1 − ν)) and
  generalized plane strain (by 1 − 2ν), against H/L, on equal quadrilaterals with
  ``--nx2d`` cells across, extrapolated the same way.

Writes OUT/converged.csv (rows), OUT/converged_table.csv (the extrapolated table),
OUT/tiers2d.csv, OUT/tiers2d_table.csv.
"""

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

from plate3d_edges import _index, _lines, hat_weights
from plate3d_tier_study import K2, K3, NU, theta_wall_heated

from fe_frog.output.series import write_records

ROOT = Path(__file__).resolve().parents[1]
ZONE = 0.5  # the refined zone's depth at the free faces in y and z [L]


def box_mesh(comm, Wa, A, level, *, x_zone, h_max, hx_max, zone=ZONE, full=False):
    """The quarter (or whole) box's tensor mesh, refined toward the free edges, and tags."""
    import numpy as np

    from fe_frog.models.plate3d.mesh import edge_nodes, quarter_tags, tensor_box, wall_nodes

    he = 1.0 / level
    xs = wall_nodes(he, x_zone, max(hx_max, he))  # far cells never finer than the zone
    ys = edge_nodes(0.5 * Wa, he, zone, max(h_max, he))
    zs = edge_nodes(0.5 * A, he, zone, max(h_max, he))
    if full:  # mirror the quarter's lines: the whole box on the same nodes
        ys = np.concatenate([ys, (Wa - ys[::-1])[1:]])
        zs = np.concatenate([zs, (A - zs[::-1])[1:]])
        return tensor_box(comm, xs, ys, zs), (xs, ys, zs)
    msh, ft = tensor_box(comm, xs, ys, zs)
    return (msh, quarter_tags(msh, ft)), (xs, ys, zs)


def _front(s, open_):
    """The contact front along a node line from s = 0: midpoint last open / first closed."""
    import numpy as np

    o = np.argsort(s)
    s, open_ = s[o], open_[o]
    if not open_[0]:
        return 0.0
    closed = np.flatnonzero(~open_)
    if not closed.size:
        return float(s[-1])
    i = int(closed[0])
    return 0.5 * float(s[i - 1] + s[i])


def quarter_quantities(w, Yq, Zq) -> dict:
    """p̄/(κθ̄), the mid-edge fronts and the open fraction of a quarter box's right wall."""
    import numpy as np

    r = w.wall < 0
    y, z, gap = w.y[r], w.z[r], w.gap[r]
    open_ = gap > 0.0
    ys, zs = _lines(y), _lines(z)
    wy, wz = hat_weights(ys, ys[-1]), hat_weights(zs, zs[-1])
    iy, iz = _index(ys, y), _index(zs, z)
    side = np.isclose(z, Zq)  # the side y = 0 at mid-height z = H/2
    end = np.isclose(y, Yq)  # the end z = 0 at mid-width y = W/2
    return {
        "pbar": w.pbar / (K3 * w.theta_bar),
        "front_side": _front(y[side], open_[side]),
        "front_end": _front(z[end], open_[end]),
        "open_fraction": float(np.sum(wy[iy] * wz[iz] * open_) / (ys[-1] * zs[-1])),
    }


def run_box(comm, Wa, A, levels, args) -> list[dict]:
    """Every level of one box (this process): rows with the peak RSS so far."""
    import numpy as np  # noqa: F401

    from fe_frog.models.plate3d.static import StaticBox

    rows = []
    for level in levels:
        t0 = time.perf_counter()
        (msh, ft), (xs, ys, zs) = box_mesh(comm, Wa, A, level, x_zone=args.x_zone,
                                           h_max=args.h_max, hx_max=args.hx_max,
                                           zone=args.zone)  # fmt: skip
        sb = StaticBox(msh, ft, 0.5 * A, 0.5 * Wa, nu=NU, sides="constrained",
                       ends="constrained", contact="unilateral")  # fmt: skip
        w = sb.solve(theta_wall_heated)
        dofs = sb.W.dofmap.index_map.size_global * 3
        sb.destroy()
        row = {"W_over_L": Wa, "H_over_L": A, "level": level, "h_zone": 1.0 / level,
               "h_max": args.h_max, "hx_max": args.hx_max, "x_zone": args.x_zone,
               "zone": args.zone,
               "cells": (xs.size - 1) * (ys.size - 1) * (zs.size - 1), "dofs": dofs}  # fmt: skip
        row.update(quarter_quantities(w, 0.5 * Wa, 0.5 * A))
        row["seconds"] = time.perf_counter() - t0
        row["peak_rss_MB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        rows.append(row)
        if comm.rank == 0:
            print("row", json.dumps(row), flush=True)
    return rows


def extrapolate(values, quantized=False):
    """(limit, error bar, q, how) of the last three values, h halving per step.

    q = log2(|d1|/|d2|). Where the rate is established (both increments of one sign and
    1 <= q <= 4) and the value is not ``quantized``: Richardson's limit c + d2/(2^q − 1),
    its correction the error bar. Else the finest value and the last difference |d2|.
    Contact fronts and open fractions are quantized (they move by whole node spacings), so
    they get the last difference (and the fronts ± h_zone/2 besides, in the table).
    """
    import math

    if len(values) < 3:
        d = values[-1] - values[-2] if len(values) > 1 else float("nan")
        return values[-1], abs(d), float("nan"), "last difference"
    a, b, c = values[-3:]
    d1, d2 = b - a, c - b
    if d1 == 0.0 or d2 == 0.0:
        return c, abs(d2), float("nan"), "last difference"
    q = math.log2(abs(d1) / abs(d2))
    if not quantized and d1 * d2 > 0.0 and 1.0 <= q <= 4.0:
        corr = d2 / (2.0**q - 1.0)
        return c + corr, abs(corr), q, "Richardson (observed q)"
    return c, abs(d2), q, "last difference"


def table(rows, group, key) -> list[dict]:
    out = []
    for g in sorted({tuple(r[k] for k in group) for r in rows}):
        seq = sorted((r for r in rows if tuple(r[k] for k in group) == g),
                     key=lambda r: r["h_zone"], reverse=True)  # fmt: skip
        lim, err, q, how = extrapolate([r[key] for r in seq], quantized=key != "pbar")
        rec = dict(zip(group, g, strict=True))
        rec.update({f"{key}_finest": seq[-1][key], f"{key}_limit": lim, f"{key}_err": err,
                    f"{key}_q": q, f"{key}_how": how, "levels": len(seq)})  # fmt: skip
        out.append(rec)
    return out


def converged_part(args, out) -> list[dict]:
    rows = []
    boxes = [(W, H) for W in args.ratios for H in args.ratios if W >= H]
    if args.boxes:
        boxes = list(zip(args.boxes[::2], args.boxes[1::2], strict=True))
    for Wa, A in boxes:
        cmd = [sys.executable, __file__, "--box", f"{Wa:g}", f"{A:g}", "--levels",
               *map(str, args.levels), "--x-zone", str(args.x_zone), "--h-max",
               str(args.h_max), "--hx-max", str(args.hx_max), "--zone", str(args.zone)]  # fmt: skip
        t0 = time.perf_counter()
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode:
            print(f"box ({Wa:g}, {A:g}) failed: {res.stderr[-2000:]}", flush=True)
            continue
        got = [json.loads(ln[4:]) for ln in res.stdout.splitlines() if ln.startswith("row ")]
        for r in got:
            print("box", json.dumps({k: (float(f"{v:.6g}") if isinstance(v, float) else v)
                                     for k, v in r.items()}), flush=True)  # fmt: skip
        print(f"box ({Wa:g}, {A:g}): {time.perf_counter() - t0:.1f} s", flush=True)
        rows += got
        write_records(out / "converged.csv", rows)  # after every box (the runs are long)
    return rows


def tiers2d_part(comm, args) -> list[dict]:
    from fe_frog.models.plate2d.mesh import structured_plate
    from fe_frog.models.plate2d.static import StaticPlate

    rows = []
    for A in args.ratios:
        for nx in args.nx2d:
            nz = max(1, round(A * nx / 2))
            if nx * nz > args.max_cells_2d:
                continue
            for plane, k in (("strain", K2), ("generalized", K3)):
                t0 = time.perf_counter()
                sp = StaticPlate(*structured_plate(comm, A, nx, nz), A, nu=NU, ends="free",
                                 contact="unilateral", plane=plane)  # fmt: skip
                w = sp.solve(theta_wall_heated)
                sp.destroy()
                row = {"plane": plane, "H_over_L": A, "nx": nx, "h_zone": 2.0 / nx,
                       "pbar": w.pbar / (k * w.theta_bar),
                       "front_end": _front(w.z[w.z <= 0.5 * A + 1e-12],
                                           w.gap[w.z <= 0.5 * A + 1e-12] > 0.0),
                       "seconds": time.perf_counter() - t0}  # fmt: skip
                rows.append(row)
                if comm.rank == 0:
                    print("2d", json.dumps(row), flush=True)
    return rows


def _plot(out, tab) -> None:
    """p̄/(κθ̄) − 1 [%] against W/L per H/L with error bars (and the open fraction)."""
    from fe_frog.output.plotting import new_figure

    fig = new_figure(figsize=(10, 4))
    ax = fig.subplots(1, 2)
    for i, A in enumerate(sorted({t["H_over_L"] for t in tab})):
        sel = sorted((t for t in tab if t["H_over_L"] == A), key=lambda t: t["W_over_L"])
        ws = [t["W_over_L"] for t in sel]
        ax[0].errorbar(ws, [100 * (t["pbar_limit"] - 1) for t in sel], fmt="o-", ms=3,
                       yerr=[100 * t["pbar_err_total"] for t in sel], color=f"C{i}",
                       label=f"H/L = {A:g}", capsize=2)  # fmt: skip
        ax[1].errorbar(ws, [t["open_fraction_finest"] for t in sel], fmt="o-", ms=3,
                       yerr=[t["open_fraction_err"] for t in sel], color=f"C{i}", capsize=2)
    for a in ax:
        a.set_xscale("log")
        a.set_xlabel("W/L (W ≥ H)")
    ax[0].set_ylabel("p̄/(κθ̄) − 1 [%] (static lift-off)")
    ax[1].set_ylabel("lifted-off fraction of the wall (h_zone = L/32)")
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "plate3d_tier_converged.png", dpi=110)


def read_rows(path) -> list[dict]:
    """Rows of a CSV written by this benchmark (numbers as float, text kept)."""
    import csv

    def num(v):
        try:
            return float(v)
        except ValueError:
            return v

    with open(path) as f:
        return [{k: num(v) for k, v in r.items()} for r in csv.DictReader(f)]


def main(argv=None) -> int:
    from fe_frog.fem._dolfinx import MPI

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", nargs="+", default=["converged", "tiers2d"],
                    choices=["converged", "tiers2d"])  # fmt: skip
    ap.add_argument("--ratios", type=float, nargs="+", default=[1.0, 2.0, 4.0, 8.0, 20.0])
    ap.add_argument("--levels", type=int, nargs="+", default=[8, 16, 32],
                    help="1/h_zone per level (each twice the last)")  # fmt: skip
    ap.add_argument("--x-zone", type=float, default=0.25)
    ap.add_argument("--zone", type=float, default=ZONE, help="refined depth at y, z = 0 [L]")
    ap.add_argument("--h-max", type=float, default=1.0)
    ap.add_argument("--hx-max", type=float, default=0.125)
    ap.add_argument("--nx2d", type=int, nargs="+", default=[16, 32, 64, 128])
    ap.add_argument("--max-cells-2d", type=int, default=100_000)
    ap.add_argument("--join", nargs="+", default=None, metavar="CSV",
                    help="with --table-only: the converged rows of these CSVs (several runs)")
    ap.add_argument("--far-err", type=float, default=0.0,
                    help="added to p̄'s error bar: the far-cell error of --bulk-check")
    ap.add_argument("--boxes", type=float, nargs="+", default=None, metavar="W H",
                    help="converged: these (W/L, H/L) pairs instead of --ratios")  # fmt: skip
    ap.add_argument("--table-only", action="store_true",
                    help="rebuild the tables from OUT's row CSVs (no solve)")  # fmt: skip
    ap.add_argument("--box", type=float, nargs=2, default=None, help="worker: one box W H")
    ap.add_argument("--bulk-check", type=float, nargs=2, default=None, metavar=("W", "H"),
                    help="one box at the finest level with the far cells halved")  # fmt: skip
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks" /
                                         "plate3d_tier_converged"))  # fmt: skip
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    if args.box:
        run_box(comm, args.box[0], args.box[1], args.levels, args)
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.bulk_check:
        Wa, A = args.bulk_check
        rows = []
        for f in (1.0, 0.5):
            args.h_max, args.hx_max = args.h_max * f, args.hx_max * f
            rows += run_box(comm, Wa, A, args.levels[-1:], args)
        write_records(out / f"bulk_check_W{Wa:g}_H{A:g}.csv", rows)
        return 0
    if "converged" in args.part:
        if args.table_only:
            rows = [r for f in (args.join or [out / "converged.csv"]) for r in read_rows(f)]
        else:
            rows = converged_part(args, out)
        tab = []
        for key in ("pbar", "front_side", "front_end", "open_fraction"):
            for i, rec in enumerate(table(rows, ["W_over_L", "H_over_L"], key)):
                if key == "pbar":
                    tab.append(rec)
                else:
                    tab[i].update({k: v for k, v in rec.items() if k.startswith(key)})
        for rec in tab:
            sel = [r for r in rows if (r["W_over_L"], r["H_over_L"]) ==
                   (rec["W_over_L"], rec["H_over_L"])]  # fmt: skip
            rec["h_zone_finest"] = min(r["h_zone"] for r in sel)
            rec["peak_rss_MB"] = max(r["peak_rss_MB"] for r in sel)
            rec["seconds"] = sum(r["seconds"] for r in sel)
            rec["dofs_finest"] = max(r["dofs"] for r in sel)
            rec["pbar_err_total"] = rec["pbar_err"] + args.far_err
            for k in ("front_side", "front_end"):  # node quantization: at least h_zone/2
                rec[k + "_err"] = max(rec[k + "_err"], 0.5 * rec["h_zone_finest"])
            print("table", json.dumps(rec), flush=True)
        write_records(out / "converged_table.csv", tab)
        _plot(out, tab)
    if "tiers2d" in args.part:
        if args.table_only:
            rows = read_rows(out / "tiers2d.csv")
        else:
            rows = tiers2d_part(comm, args)
            write_records(out / "tiers2d.csv", rows)
        tab = []
        for rec in table(rows, ["plane", "H_over_L"], "pbar"):
            rec.update({k: v for k, v in next(t for t in table(rows, ["plane", "H_over_L"],
                        "front_end") if (t["plane"], t["H_over_L"]) == (rec["plane"],
                        rec["H_over_L"])).items() if k.startswith("front_end")})  # fmt: skip
            tab.append(rec)
            print("table2d", json.dumps(rec), flush=True)
        write_records(out / "tiers2d_table.csv", tab)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
