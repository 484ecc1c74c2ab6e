"""Friction shear in the 3-D plate and in generalized plane strain: the effect on p̄ and the regime.

    .venv/bin/python benchmarks/plate3d_friction_shear.py              # static table
    .venv/bin/python benchmarks/plate3d_friction_shear.py --transient  # case 4, coarse boxes

Static: a uniform θ = 1 in steady sliding (drive m0 h_F = F p̄, F = 0.052 as in
benchmarks/plate2d_friction_shear.py), bilateral walls, free ends, structured hexahedral
boxes (8 cells across the thickness, the same cell size along y and z); p̄ / (κ θ̄) for each
drive point, κ the box's bilateral factor (docs/plate3d.md §3), with sides free and held,
and the generalized plane strain section (W → ∞, M = 0) and plane strain (sides held) of
the same H/L for comparison. Transient: case 4 (model = plate3d, unilateral, free sides
and ends, 4 cells across, (W/L, H/L) = (1, 1), (4, 1), (1, 4), dt = 0.01, τ ∈ [0, 40])
without and with the shear.
"""

from __future__ import annotations

import argparse
import itertools
import json
import tempfile
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

NU = 0.3
F = 0.052


def _steady(el, solve, k):
    """Iterate the drive to the friction of the result: m0 h_F = F p̄ (steady sliding)."""
    pb = k
    for _ in range(50):
        el.shear_F, el.shear_drive = F, F * pb
        prof = solve()
        if abs(prof.pbar - pb) <= 1e-14 * pb:
            break
        pb = prof.pbar
    return prof.pbar / (k * prof.theta_bar)


def static_table(boxes=((1.0, 1.0), (4.0, 1.0), (1.0, 4.0), (4.0, 4.0))) -> None:
    """p̄/(κ θ̄) for each drive point, box and side condition (Markdown)."""
    from fe_frog.models.plate2d.mesh import structured_plate
    from fe_frog.models.plate2d.static import StaticPlate
    from fe_frog.models.plate3d.elasticity3d import kappa3
    from fe_frog.models.plate3d.mesh import structured_box
    from fe_frog.models.plate3d.static import StaticBox

    comm = MPI.COMM_WORLD
    nx = 8
    one = lambda x: np.ones(x.shape[1])  # noqa: E731
    print(f"F = {F}, nu = {NU}: p̄ / (κ θ̄), steady sliding, uniform θ, bilateral, free ends\n")
    print("| W/L | H/L | model | bottom (push) | top (pull) | distributed | wall s |")
    print("|---:|---:|---|---:|---:|---:|---:|")
    done_2d = set()
    for Wa, A in boxes:
        nz = max(1, round(nx * A / 2))
        if A not in done_2d:
            done_2d.add(A)
            for plane in ("strain", "generalized"):
                t0, row = time.perf_counter(), []
                k = (1.0 - 2.0 * NU) / (1.0 - NU) if plane == "strain" else 1.0 - 2.0 * NU
                for point in ("bottom", "top", "distributed"):
                    msh, ft = structured_plate(comm, A, nx, nz, cell="quadrilateral")
                    sp = StaticPlate(msh, ft, A, nu=NU, ends="free", contact="bilateral",
                                     plane=plane)  # fmt: skip
                    sp.el.enable_shear(point, ft)
                    row.append(_steady(sp.el, lambda sp=sp: sp.solve(one), k))
                    sp.destroy()
                name = "plate2d plane strain" if plane == "strain" else "plate2d generalized"
                print(f"| ∞ | {A:g} | {name} | {row[0]:.5f} | {row[1]:.5f} | {row[2]:.5f} | "
                      f"{time.perf_counter() - t0:.1f} |", flush=True)  # fmt: skip
        ny = max(1, round(nx * Wa / 2))
        for sides in ("free", "constrained"):
            t0, row = time.perf_counter(), []
            k = kappa3(NU, sides, "free")
            for point in ("bottom", "top", "distributed"):
                msh, ft = structured_box(comm, A, Wa, nx, ny, nz, cell="hexahedron")
                sb = StaticBox(msh, ft, A, Wa, nu=NU, ends="free", sides=sides)
                sb.el.enable_shear(point, ft)
                row.append(_steady(sb.el, lambda sb=sb: sb.solve(one), k))
                sb.destroy()
            print(f"| {Wa:g} | {A:g} | plate3d, sides {sides} | {row[0]:.5f} | {row[1]:.5f} | "
                  f"{row[2]:.5f} | {time.perf_counter() - t0:.1f} |", flush=True)  # fmt: skip


def transient_table(out: Path, only: list[str] | None = None,
                    boxes=((1.0, 1.0), (4.0, 1.0), (1.0, 4.0))) -> None:
    """Case 4 on a coarse box with and without the shear (Markdown)."""
    from fe_frog.config.scene import Scene
    from fe_frog.run import run_scene

    print("\ncase 4, model = plate3d, structured, 4 cells across (2 per L along y and z), "
          "unilateral, free sides and ends, dt = 0.01, tau in [0, 40]\n")
    print("| W/L | H/L | shear | regime | zdot max | zdot min | p̄ max | p̄ min | p̄ mean | wall s |")
    print("|---:|---:|---|---|---:|---:|---:|---:|---:|---:|")
    for (Wa, A), point in itertools.product(boxes, (None, "bottom", "top")):
        if only and f"{Wa:g}:{A:g}:{point or 'off'}" not in only:
            continue
        kw = {"model": "plate3d", "plate_mesh": "structured", "cells": 4, "aspect": A,
              "width_aspect": Wa, "mesh_ny": round(2 * Wa), "mesh_nz": round(2 * A),
              "dt": 0.01, "tau_end": 40.0, "fields": False, "plots": False,
              "checkpoint": False, "error_estimate": False, "outputs": ["series"]}  # fmt: skip
        if point:
            kw.update(friction_shear=True, drive_point=point)
        scene = Scene.from_toml("case4", overrides=list(kw.items()))
        d_out = out / f"box_{Wa:g}_{A:g}_{point}"
        t0 = time.perf_counter()
        run_scene(MPI.COMM_WORLD, scene, d_out, progress=False)
        wall = time.perf_counter() - t0
        d = json.loads((d_out / "summary.json").read_text())["diagnostics"]
        a = d["amplitudes"]
        print(f"| {Wa:g} | {A:g} | {point or 'off'} | {d['regime']} | {a['zdot_max']:.3f} | "
              f"{a['zdot_min']:.3f} | {a['p_max']:.4f} | {a['p_min']:.4f} | "
              f"{d['p_mean']:.4f} | {wall:.0f} |",
              flush=True)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--transient", action="store_true", help="also run case 4 (minutes)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--only", nargs="*", help="transient rows only, as W/L:H/L:point (1:4:top)")
    args = ap.parse_args()
    if not args.only:
        static_table()
    if args.transient or args.only:
        transient_table(Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="shear3d_")),
                        args.only)


if __name__ == "__main__":
    main()
