"""Edge and corner wall pressures of the 3-D plate under mesh refinement (docs/plate3d.md §5).

    python benchmarks/plate3d_edges.py [--contact bilateral|unilateral] [--n 8 16 32]
        [--layers 0 4 8 12] [--full] [--out results/benchmarks/plate3d_edges_bilateral]

A wall-heated θ = cosh(5x)/cosh(5), every face free, W/L = H/L = 2 (the box
(−1, 1) × (0, 2) × (0, 2)). The meshes are hexahedral tensor boxes: ``n`` equal cells
across the thickness and along y and z (h = 2/n), the cells next to the wall edges split
geometrically ``layers`` times (ratio 2, :func:`~fe_frog.models.plate3d.mesh.graded_nodes`:
in x toward both walls, in y and z toward the free faces), so the smallest cell at the
edges is h/2^layers. ``layers = 0`` is the equal box of the first measurements; ``n`` with a
fixed ``layers`` is nested bisection of every cell.

θ depends on x only and the box is symmetric, so by default one quarter
(0, 1) × (0, 1) in (y, z) is solved, the symmetry planes y = 1, z = 1 frictionless
rollers (the same nodal solution as the whole box: ``--full`` runs the whole box,
``tests/test_plate3d_edges.py`` checks the equality). Every row checks the exact identity
p̄ = (1 − 2ν) θ̄ of the bilateral box (docs/plate3d.md §3); a bilateral row that misses it
by more than 1e-9 (the solve lost accuracy on too thin cells) is marked ``ok = False``.

Per mesh, on the right wall, pressures by κ θ̄ (κ = 1 − 2ν): p̄; P at the centre
(y, z) = (1, 1), at y = 0.25 on the mid-height line z = 1, the band mean over
y ∈ (0, 0.25) (the Q1 interpolant of the nodal P integrated exactly when y = 0.25 is a
node line, i.e. n a multiple of 8; NaN in P columns: no node there), the mid-edge (0, 1)
and the corner (0, 0); unilateral: the open fraction of the wall area and the lift-off
width b on the line z = 1 (the midpoint between the last open and the first closed node).
Then the observed rates: per ``layers``, q = log2(|d1|/|d2|) from three successive n; per
``n``, the factor by which the edge values' increments shrink per added layer.

Writes ``OUT.csv`` (the rows) and ``OUT.json`` (rows, rates, the command); ``--from-json``
joins earlier runs' rows (e.g. an n = 64 box, 3.4 GB, run alone) and tabulates them.
``--refine R --zone d`` bisects the cells within d of the wall edges R times (the
unilateral contact line lies there).

``--zone-h H [H ...]`` (values such as ``1/12`` or ``0.05``) runs a non-nested family at
fixed bulk: per H, the y and z lines of the quarter have round(d/H) equal cells in the zone
(0, d) (d = ``--zone``, the row's ``h_zone`` = d/round(d/H)) and cells of the bulk size 2/n
on (d, 1) (:func:`~fe_frog.core.grading.zone_nodes`); x keeps the ``--n``, ``--refine``
lines on every row, so only the contact line's resolution varies. The rows are fitted with
p̄(h) = p* + C h^q (:mod:`fe_frog.analysis.rate_fit`: q from the ranges of p̄ in bands
of h, the upper envelope of |p̄ − p*|, free least squares, a bootstrap over the meshes),
as are P at the centre, the lift-off width and the open fraction (docs/plate3d.md §5).
``--from-json`` with ``--zone-h`` rows refits them.
"""

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

from fe_frog.output.series import write_records

KAPPA = 1.0 - 2.0 * 0.3


def quarter_box(comm, n: int, layers: int, full: bool = False, zone: float = 0.0,
                refine: int = 0):  # fmt: skip
    """The tensor box (or its quarter y, z < 1 with rollers on y = 1, z = 1) and its tags."""
    from fe_frog.models.plate3d.mesh import graded_nodes, quarter_tags, tensor_box

    kw = {"zone": zone, "refine": refine}
    xs = graded_nodes(-1.0, 1.0, n, layers, **kw)
    if full:
        ys = graded_nodes(0.0, 2.0, n, layers, **kw)
        return tensor_box(comm, xs, ys, ys)
    ys = graded_nodes(0.0, 1.0, n // 2, layers, ends="a", **kw)
    msh, ft = tensor_box(comm, xs, ys, ys)
    return msh, quarter_tags(msh, ft)  # rollers on y = 1, z = 1 with sides = ends = "constrained"


def zone_box(comm, n: int, zone: float, refine: int, h_zone: float):
    """The quarter box of a ``--zone-h`` row: x as :func:`quarter_box`, y and z
    :func:`~fe_frog.core.grading.zone_nodes` (bulk cells 2/n), rollers on y = 1, z = 1."""
    from fe_frog.core.grading import zone_nodes
    from fe_frog.models.plate3d.mesh import graded_nodes, quarter_tags, tensor_box

    xs = graded_nodes(-1.0, 1.0, n, 0, zone=zone, refine=refine)
    ys = zone_nodes(1.0, zone, h_zone, 2.0 / n)
    msh, ft = tensor_box(comm, xs, ys, ys)
    return msh, quarter_tags(msh, ft)


def _fraction(text: str) -> float:
    """A ``--zone-h`` value: a float or a fraction such as ``1/12``."""
    from fractions import Fraction

    try:
        v = float(Fraction(text))
    except (ValueError, ZeroDivisionError) as exc:
        raise argparse.ArgumentTypeError(f"not a number or fraction: {text!r}") from exc
    if v <= 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0: {text!r}")
    return v


def hat_weights(nodes, upto: float):
    """∫_0^upto φ_j for the hat functions on ``nodes`` (``upto`` a node): trapezoid weights."""
    import numpy as np

    t = np.minimum(np.asarray(nodes), upto)
    w = np.zeros(t.size)
    dt = np.diff(t)
    w[:-1] += 0.5 * dt
    w[1:] += 0.5 * dt
    return w


def _lines(v, tol: float = 1e-10):
    """The distinct node coordinates of ``v`` (values closer than ``tol`` are one)."""
    import numpy as np

    v = np.sort(np.asarray(v))
    return v[np.concatenate([[True], np.diff(v) > tol])]


def _index(lines, v):
    """The index in ``lines`` of each value of ``v`` (the nearest line)."""
    import numpy as np

    i = np.clip(np.searchsorted(lines, v), 1, lines.size - 1)
    return np.where(np.abs(lines[i - 1] - v) < np.abs(lines[i] - v), i - 1, i)


def wall_quantities(w, full: bool, contact: str) -> dict:
    """The right wall's pressures (by κθ̄) and lift-off of a :class:`WallMap`."""
    import numpy as np

    r = w.wall < 0
    y, z, P, gap = w.y[r], w.z[r], w.P[r] / (KAPPA * w.theta_bar), w.gap[r]

    def at(yy, zz):
        i = np.argmin((y - yy) ** 2 + (z - zz) ** 2)
        return float(P[i]) if abs(y[i] - yy) + abs(z[i] - zz) < 1e-9 else float("nan")

    ys, zs = _lines(y), _lines(z)
    zmax = 2.0 if full else 1.0
    band = 0.25
    wy, wz = hat_weights(ys, band), hat_weights(zs, zmax)
    iy, iz = _index(ys, y), _index(zs, z)
    band_mean = float(np.sum(wy[iy] * wz[iz] * P) / (band * zmax))
    ay, az = hat_weights(ys, ys[-1]), hat_weights(zs, zs[-1])
    open_ = gap > 0.0
    q = {
        "pbar": w.pbar / (KAPPA * w.theta_bar),
        "P_centre": at(1.0, 1.0),
        "P_y025": at(0.25, 1.0),
        "P_band": band_mean,
        "P_mid_edge": at(0.0, 1.0),
        "P_corner": at(0.0, 0.0),
        "open_fraction": float(np.sum(ay[iy] * az[iz] * open_) / (ys[-1] * zs[-1])),
    }
    line = np.isclose(z, 1.0)
    yl, ol = y[line], open_[line]
    order = np.argsort(yl)
    yl, ol = yl[order], ol[order]
    closed = np.flatnonzero(~ol)
    if contact == "unilateral" and closed.size and closed[0] > 0:
        q["liftoff_width"] = 0.5 * float(yl[closed[0] - 1] + yl[closed[0]])
    else:
        q["liftoff_width"] = 0.0 if closed.size and closed[0] == 0 else float("nan")
    return q


def _family(r: dict) -> tuple:
    """The mesh family of a row: (refine, zone) -- rows of one family differ by n, layers.

    ``--zone-h`` rows (many h_zone at one n) are a family of their own per h_zone."""
    k = r.get("refine", 0)
    fam = (k, r.get("zone", 0.0) if k or r.get("zone_h") else 0.0)
    return (*fam, r["h_zone"]) if r.get("zone_h") else fam


def observed_rates(rows: list[dict], keys: list[str]) -> list[dict]:
    """q = log2(|d1|/|d2|) for three successive n (each twice the last), per family, layers."""
    import numpy as np

    out = []
    for fam, k in sorted({(_family(r), r["layers"]) for r in rows}):
        seq = sorted((r for r in rows if (_family(r), r["layers"]) == (fam, k)),
                     key=lambda r: r["n"])  # fmt: skip
        for a, b, c in zip(seq, seq[1:], seq[2:], strict=False):
            if b["n"] != 2 * a["n"] or c["n"] != 2 * b["n"]:
                continue
            rec = {"refine": fam[0], "zone": fam[1], "layers": k,
                   "n": f"{a['n']}-{b['n']}-{c['n']}"}  # fmt: skip
            for key in keys:
                d1, d2 = b[key] - a[key], c[key] - b[key]
                rec[key] = float(np.log2(abs(d1) / abs(d2))) if d1 and d2 else float("nan")
                # Aitken's limit of the three values (geometric increments assumed)
                rec[key + "_aitken"] = float(c[key] - d2**2 / (d2 - d1)) if d2 != d1 else c[key]
            out.append(rec)
    return out


def layer_factors(rows: list[dict], keys: list[str]) -> list[dict]:
    """Per family and n: the increments of the values between successive layers."""
    out = []
    for fam, n in sorted({(_family(r), r["n"]) for r in rows}):
        seq = sorted((r for r in rows if (_family(r), r["n"]) == (fam, n)),
                     key=lambda r: r["layers"])  # fmt: skip
        for a, b in itertools.pairwise(seq):
            rec = {"refine": fam[0], "zone": fam[1], "n": n,
                   "layers": f"{a['layers']}-{b['layers']}"}  # fmt: skip
            for key in keys:
                rec[key] = b[key] - a[key]
            out.append(rec)
    return out


def zone_fits(rows: list[dict], contact: str, samples: int = 1000) -> list[dict]:
    """The ``--zone-h`` rows' fits in h_zone per (n, refine, zone) family with at least 4
    distinct h_zone (:func:`fe_frog.analysis.rate_fit.fit_rows`)."""
    from fe_frog.analysis.rate_fit import fit_rows

    keys = ["pbar", "P_centre"]
    if contact == "unilateral":
        keys += ["liftoff_width", "open_fraction"]
    out = []
    for fam in sorted({(r["n"], r["refine"], r["zone"]) for r in rows if r.get("zone_h")}):
        sel = [r for r in rows if r.get("zone_h") and (r["n"], r["refine"], r["zone"]) == fam]
        for rec in fit_rows(sel, "h_zone", keys, samples=samples):
            out.append({"n": fam[0], "refine": fam[1], "zone": fam[2], **rec})
    return out


def _no_nan(v):
    """``v`` with NaN floats as None (JSON has no NaN): a value the mesh does not have."""
    if isinstance(v, dict):
        return {k: _no_nan(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_no_nan(x) for x in v]
    return None if isinstance(v, float) and v != v else v


def _table(rows: list[dict], cols: list[str]) -> str:
    def fmt(v):
        if isinstance(v, float):
            return f"{v:.6g}"
        return str(v)

    lines = [" | ".join(cols)]
    lines += [" | ".join(fmt(r.get(c, "")) for c in cols) for r in rows]
    return "\n".join(lines)


def main(argv=None) -> int:
    import numpy as np

    from fe_frog.fem._dolfinx import MPI
    from fe_frog.models.plate3d.static import StaticBox

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--contact", default="bilateral", choices=["bilateral", "unilateral"])
    ap.add_argument("--n", type=int, nargs="+", default=[8, 16, 32])
    ap.add_argument("--layers", type=int, nargs="+", default=[0])
    ap.add_argument(
        "--refine",
        type=int,
        default=0,
        help="bisect the cells within --zone of the wall edges this many times",
    )
    ap.add_argument("--zone", type=float, default=0.5, help="the refined zone's depth [L]")
    ap.add_argument(
        "--zone-h",
        type=_fraction,
        nargs="+",
        default=[],
        metavar="H",
        help="a non-nested family: y, z cells d/round(d/H) in the zone d, 2/n beyond "
        "(x from --n, --refine); then the fits p(h) = p* + C h^q",
    )
    ap.add_argument("--samples", type=int, default=1000, help="--zone-h fits: bootstrap samples")
    ap.add_argument(
        "--from-json",
        nargs="+",
        default=[],
        metavar="JSON",
        help="tabulate the rows of earlier runs (no solve), e.g. to join an n = 64 run",
    )
    ap.add_argument("--full", action="store_true", help="the whole box, not the quarter")
    ap.add_argument("--out", default=None, help="OUT.csv, OUT.json (default results/benchmarks/"
                    "plate3d_edges_<contact>)")  # fmt: skip
    args = ap.parse_args(argv)
    if any(n < 2 or n % 2 for n in args.n) or any(k < 0 for k in args.layers):
        ap.error(
            "--n: even integers >= 2 (a multiple of 8 for the node at y = 0.25); --layers >= 0"
        )
    if args.zone_h and (args.full or args.layers != [0] or not 0.0 < args.zone < 1.0
                        or any(h > args.zone for h in args.zone_h)):  # fmt: skip
        ap.error("--zone-h: the quarter only, --layers 0, 0 < --zone < 1, every H <= --zone")
    comm = MPI.COMM_WORLD
    out = Path(args.out or f"results/benchmarks/plate3d_edges_{args.contact}")
    held = "free" if args.full else "constrained"
    size = 2.0 if args.full else 1.0
    rows = []
    for name in args.from_json:  # earlier runs' rows, tabulated with this run's
        rows += [{k: float("nan") if v is None else v for k, v in r.items()}
                 for r in json.loads(Path(name).read_text())["rows"]]  # fmt: skip
    runs = [(n, k, None) for n in args.n for k in args.layers]
    if args.zone_h:
        runs = [(n, 0, h) for n in args.n for h in args.zone_h]
    for n, k, hz in [] if args.from_json else runs:
        t0 = time.perf_counter()
        if hz is None:
            msh, ft = quarter_box(comm, n, k, args.full, args.zone, args.refine)
            h_f = 2.0 / n / 2**args.refine
        else:
            msh, ft = zone_box(comm, n, args.zone, args.refine, hz)
            h_f = args.zone / max(1, round(args.zone / hz))
        sb = StaticBox(msh, ft, size, size, sides=held, ends=held, contact=args.contact)
        w = sb.solve(lambda x: np.cosh(5.0 * x[0]) / np.cosh(5.0))
        dofs = sb.W.dofmap.index_map.size_global * 3
        row = {"n": n, "refine": args.refine,
               "zone": args.zone if args.refine or hz else 0.0,
               "layers": k, "h": 2.0 / n, "h_zone": h_f,
               "h_min": h_f / 2**k, "dofs": dofs}  # fmt: skip
        if hz is not None:
            row["zone_h"] = True
            row["h_x"] = 2.0 / n / 2**args.refine
        row.update(wall_quantities(w, args.full, args.contact))
        row["ok"] = bool(args.contact == "unilateral" or abs(row["pbar"] - 1.0) < 1e-9)
        row["seconds"] = time.perf_counter() - t0
        rows.append(row)
        if comm.rank == 0:
            print(", ".join(f"{a} = {v:.10g}" if isinstance(v, float) else f"{a} = {v}"
                            for a, v in row.items()), flush=True)  # fmt: skip
        sb.destroy()
    good = [r for r in rows if r["ok"]]
    keys = ["pbar", "P_centre", "P_y025", "P_band", "P_mid_edge", "P_corner"]
    if args.contact == "unilateral":
        keys += ["open_fraction", "liftoff_width"]
    # p̄ of the bilateral box is exact (round-off has no rate)
    rates = observed_rates(good, keys[1:] if args.contact == "bilateral" else keys)
    factors = layer_factors(good, keys)
    fits = zone_fits(good, args.contact, args.samples)
    if comm.rank == 0:
        cols = ["n", "refine", "zone", "layers", "h_zone", "h_min", "dofs", *keys, "ok", "seconds"]
        print("\nrows (pressures by kappa theta_bar, right wall):\n" + _table(rows, cols))
        if rates:
            rk = [k for k in keys if k in rates[0]]
            print("\nobserved rates q = log2(|d1|/|d2|), successive n at fixed layers:\n"
                  + _table(rates, ["refine", "zone", "layers", "n", *rk]))  # fmt: skip
            print("\nAitken limits of those triples:\n"
                  + _table(rates, ["refine", "zone", "layers", "n",
                                   *(k + "_aitken" for k in rk)]))  # fmt: skip
        if factors:
            print("\nincrements between successive layers at fixed n:\n"
                  + _table(factors, ["refine", "zone", "n", "layers", *keys]))  # fmt: skip
        if fits:
            cols = ["n", "refine", "zone", "quantity", "meshes", "per", "q_range",
                    "q_range_ci_lo", "q_range_ci_hi", "v_star_range", "v_star_range_ci_lo",
                    "v_star_range_ci_hi", "v_star_fine", "v_star_fine_bar", "q_env",
                    "q_env_ci_lo", "q_env_ci_hi", "q", "q_ci_lo", "q_ci_hi", "v_star",
                    "v_star_ci_lo", "v_star_ci_hi", "bound_share", "rms"]  # fmt: skip
            print("\n--zone-h fits v(h_zone) = v* + C h_zone^q (95 % bootstrap intervals):\n"
                  + _table(fits, cols))  # fmt: skip
        out.parent.mkdir(parents=True, exist_ok=True)
        write_records(str(out) + ".csv", rows)
        doc = {"command": "python benchmarks/plate3d_edges.py " + " ".join(sys.argv[1:]
               if argv is None else argv), "rows": rows, "rates": rates,
               "layer_increments": factors, "fits": fits}  # fmt: skip
        Path(str(out) + ".json").write_text(json.dumps(_no_nan(doc), indent=1, allow_nan=False))
        print(f"\nwrote {out}.csv, {out}.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
