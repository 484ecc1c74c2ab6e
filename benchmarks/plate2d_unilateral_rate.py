"""Rates of the unilateral 2-D plate's p̄ and lift-off from many non-nested meshes.

    python benchmarks/plate2d_unilateral_rate.py [--nx 64] [--zone 0.5] [--h-bulk 1/32]
        [--m 8 9 10 ... 128] [--out results/benchmarks/plate2d_unilateral_rate]

The plane-strain section of docs/plate2d.md §4-5: θ = cosh(5x)/cosh(5), H/L = 2, both
ends free, unilateral walls. The mesh is a quadrilateral tensor grid: ``--nx`` equal
cells across the thickness; along z, m equal cells of size zone/m on (0, zone) and on
(H − zone, H), and bulk cells of about ``--h-bulk`` between
(:func:`fe_frog.core.grading.zone_nodes`, mirrored). One run per m: only the cells at
the ends, where the lift-off front lies, change; x and the bulk are the same on every
mesh. Per mesh, on the right wall: p̄/(κθ̄) (κ = (1 − 2ν)/(1 − ν)), the lift-off
length b at z = 0 (the midpoint between the last open and the first closed node) and
the open fraction of the wall (the Q1 interpolant of the open indicator integrated).
Then v(h) = v* + C h^q fitted to every quantity (:mod:`fe_frog.analysis.rate_fit`): q
from the ranges of v in bands of h and v* at that q, the upper-envelope slope about that
v*, the free least squares; bootstrap and leave-one-out bars. ``--from-json`` refits an
earlier run's rows.

Writes OUT.csv (rows) and OUT.json (rows, fits, command). The cross-check of the 3-D
rates of ``benchmarks/plate3d_edges.py --zone-h`` (docs/plate3d.md §5).
"""

import argparse
import json
import sys
import time
from fractions import Fraction
from pathlib import Path

import dolfinx_solver  # noqa: F401  (before dolfinx/petsc4py)

import numpy as np

from fe_frog.analysis.rate_fit import fit_rows
from fe_frog.output.series import write_records

NU = 0.3
KAPPA = (1.0 - 2.0 * NU) / (1.0 - NU)
FIT_COLS = ["quantity", "meshes", "per", "q_range", "q_range_ci_lo", "q_range_ci_hi",
            "v_star_range", "v_star_range_ci_lo", "v_star_range_ci_hi", "v_star_fine",
            "v_star_fine_bar", "q_env", "q_env_ci_lo", "q_env_ci_hi", "q", "q_ci_lo", "q_ci_hi",
            "v_star", "v_star_ci_lo", "v_star_ci_hi", "bound_share", "rms"]  # fmt: skip
KEYS = ["pbar", "liftoff", "P_mid"]  # the open fraction is 2b/H in 2-D: not fitted again


def zone_plate(comm, nx: int, aspect: float, zone: float, h_zone: float, h_bulk: float):
    """The tensor plate: nx equal cells in x, z graded by zone_nodes at both ends."""
    from fe_frog.core.grading import zone_nodes
    from fe_frog.models.plate2d.mesh import structured_plate

    half = zone_nodes(0.5 * aspect, zone, h_zone, h_bulk)
    zs = np.concatenate([half, (aspect - half[::-1])[1:]])
    msh, ft = structured_plate(comm, aspect, nx, zs.size - 1)
    g = msh.geometry.x
    g[:, 1] = np.interp(g[:, 1], np.linspace(0.0, aspect, zs.size), zs)
    return msh, ft, zs


def wall_quantities(w, aspect: float) -> dict:
    """p̄/(κθ̄), lift-off length at z = 0, open fraction, P at mid-height of a WallProfile."""
    z, P, gap = w.z, w.P / (KAPPA * w.theta_bar), w.gap
    open_ = gap > 0.0
    wts = np.zeros(z.size)
    dz = np.diff(z)
    wts[:-1] += 0.5 * dz
    wts[1:] += 0.5 * dz
    closed = np.flatnonzero(~open_)
    b = 0.5 * (z[closed[0] - 1] + z[closed[0]]) if closed.size and closed[0] > 0 else 0.0
    mid = int(np.argmin(np.abs(z - 0.5 * aspect)))
    return {"pbar": w.pbar / (KAPPA * w.theta_bar), "liftoff": float(b),
            "open_fraction": float(wts @ open_ / aspect), "P_mid": float(P[mid])}  # fmt: skip


def main(argv=None) -> int:
    from fe_frog.fem._dolfinx import MPI
    from fe_frog.models.plate2d.static import StaticPlate

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nx", type=int, default=64, help="equal cells across the thickness")
    ap.add_argument("--aspect", type=float, default=2.0, help="H/L")
    ap.add_argument("--zone", type=float, default=0.5, help="the zone's depth at each end [L]")
    ap.add_argument("--h-bulk", type=Fraction, default=Fraction(1, 32), help="bulk cell [L]")
    ap.add_argument("--m", type=int, nargs="+", default=[8, 9, 10, 11, 12, 13, 14, 16, 18,
                    20, 22, 24, 27, 30, 34, 38, 43, 48, 54, 61, 68, 77, 86, 96, 108, 121,
                    128], help="cells in the zone (h_zone = zone/m)")  # fmt: skip
    ap.add_argument("--samples", type=int, default=1000, help="bootstrap samples")
    ap.add_argument("--from-json", default=None, metavar="JSON",
                    help="fit the rows of an earlier run (no solve)")  # fmt: skip
    ap.add_argument("--out", default="results/benchmarks/plate2d_unilateral_rate")
    args = ap.parse_args(argv)
    if args.nx < 2 or not 0.0 < args.zone < 0.5 * args.aspect or min(args.m) < 1:
        ap.error("--nx >= 2, 0 < --zone < aspect/2, --m >= 1")
    comm = MPI.COMM_WORLD
    theta = lambda x: np.cosh(5.0 * x[0]) / np.cosh(5.0)  # noqa: E731
    rows = json.loads(Path(args.from_json).read_text())["rows"] if args.from_json else []
    for m in [] if args.from_json else args.m:
        t0 = time.perf_counter()
        h_zone = args.zone / m
        msh, ft, zs = zone_plate(comm, args.nx, args.aspect, args.zone, h_zone,
                                 float(args.h_bulk))  # fmt: skip
        sp = StaticPlate(msh, ft, args.aspect, nu=NU, ends="free", contact="unilateral")
        w = sp.solve(theta)
        row = {"m": m, "h_zone": h_zone, "nx": args.nx, "nz": zs.size - 1,
               "dofs": sp.W.dofmap.index_map.size_global * 2}  # fmt: skip
        row.update(wall_quantities(w, args.aspect))
        row["seconds"] = time.perf_counter() - t0
        sp.destroy()
        rows.append(row)
        if comm.rank == 0:
            print(", ".join(f"{k} = {v:.10g}" if isinstance(v, float) else f"{k} = {v}"
                            for k, v in row.items()), flush=True)  # fmt: skip
    fits = fit_rows(rows, "h_zone", KEYS, samples=args.samples)
    if comm.rank == 0:
        cols = FIT_COLS
        print("\nfits v(h) = v* + C h^q (95 % bootstrap intervals):\n" + " | ".join(cols))
        for f in fits:
            print(" | ".join(f"{f[c]:.6g}" if isinstance(f[c], float) else str(f[c])
                             for c in cols))  # fmt: skip
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        write_records(str(out) + ".csv", rows)
        cmd = "python benchmarks/plate2d_unilateral_rate.py " + " ".join(
            sys.argv[1:] if argv is None else argv
        )
        doc = {
            "command": cmd,
            "rows": rows,
            "fits": [
                {k: None if isinstance(v, float) and v != v else v for k, v in f.items()}
                for f in fits
            ],
        }  # fmt: skip  (JSON has no NaN: a rate the bands cannot give)
        Path(str(out) + ".json").write_text(json.dumps(doc, indent=1, allow_nan=False))
        print(f"\nwrote {out}.csv, {out}.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
