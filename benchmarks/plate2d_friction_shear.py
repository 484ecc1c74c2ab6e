"""Friction shear in the 2-D plate: its effect on p̄ and on the regime against H/L.

    .venv/bin/python benchmarks/plate2d_friction_shear.py            # static table
    .venv/bin/python benchmarks/plate2d_friction_shear.py --transient  # case-4 regimes

Static: a uniform θ = 1 in steady sliding (drive m0 h_F = F p̄, F = 0.052: the coefficient
at which case 4's free plate slides) on structured quadrilateral meshes (32 cells across),
bilateral contact, free ends; p̄ by κ θ̄ for each drive point, against the estimate
1/(1 ∓ ν' F A/2) of docs/plate2d.md. Transient: case 4 (model = plate2d, H/L = 1 and 4,
structured, 8 cells across, τ ∈ [0, 40]) without and with the shear.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from mpi4py import MPI

import numpy as np

NU = 0.3
F = 0.052


def static_table(aspects=(0.5, 1.0, 2.0, 4.0, 8.0, 16.0)) -> None:
    """p̄/(κ θ̄) for each drive point and H/L (Markdown)."""
    from fe_frog.models.plate2d.mesh import structured_plate
    from fe_frog.models.plate2d.static import StaticPlate

    nup = NU / (1.0 - NU)
    kappa = 1.0 - nup
    print(f"F = {F}, nu = {NU}: p̄ / (κ θ̄), steady sliding, uniform θ, bilateral, free ends\n")
    print("| H/L | bottom (push) | estimate 1/(1 − ν'FA/2) | top (pull) | estimate 1/(1 + ν'FA/2) "
          "| distributed |")
    print("|---:|---:|---:|---:|---:|---:|")
    for A in aspects:
        nz = max(1, round(32 * A / 2))
        msh, ft = structured_plate(MPI.COMM_WORLD, A, 32, nz, cell="quadrilateral")
        row = []
        for point in ("bottom", "top", "distributed"):
            sp = StaticPlate(msh, ft, A, nu=NU, ends="free", contact="bilateral")
            sp.el.enable_shear(point, ft)
            pb = kappa
            for _ in range(50):  # the drive that balances the friction: m0 h_F = F p̄
                sp.el.shear_F, sp.el.shear_drive = F, F * pb
                prof = sp.solve(lambda x: np.ones(x.shape[1]))
                if abs(prof.pbar - pb) <= 1e-14 * pb:
                    break
                pb = prof.pbar
            row.append(prof.pbar / (kappa * prof.theta_bar))
            sp.destroy()
        est_b = 1.0 / (1.0 - nup * F * A / 2.0)
        est_t = 1.0 / (1.0 + nup * F * A / 2.0)
        print(f"| {A:g} | {row[0]:.5f} | {est_b:.5f} | {row[1]:.5f} | {est_t:.5f} | {row[2]:.5f} |",
              flush=True)


def transient_table(out: Path, only: list[str] | None = None) -> None:
    """Case 4 on the plate with and without the shear (Markdown); ``only``: "A:point" rows."""
    from fe_frog.config.scene import Scene
    from fe_frog.run import run_scene

    print("\ncase 4, model = plate2d, structured, 8 cells across, unilateral, free ends\n")
    print("| H/L | shear | regime | period | zdot max | zdot min | p̄ max | p̄ min | p̄ mean |")
    print("|---:|---|---|---:|---:|---:|---:|---:|---:|")
    for A in (1.0, 4.0):
        for point in (None, "bottom", "top"):
            if only and f"{A:g}:{point or 'off'}" not in only:
                continue
            kw = {"model": "plate2d", "plate_mesh": "structured", "cells": 8, "aspect": A,
                  "fields": False, "plots": False, "checkpoint": False,
                  "error_estimate": False, "outputs": ["series"]}  # fmt: skip
            if point:
                kw.update(friction_shear=True, drive_point=point)
            scene = Scene.from_toml("case4", overrides=list(kw.items()))
            d_out = out / f"A{A:g}_{point}"
            run_scene(MPI.COMM_WORLD, scene, d_out, progress=False)
            s = json.loads((d_out / "summary.json").read_text())
            d = s["diagnostics"]
            a = d["amplitudes"]
            per = f"{d['period']:.4f}" if d["period"] else "—"
            print(f"| {A:g} | {point or 'off'} | {d['regime']} | {per} | {a['zdot_max']:.3f} | "
                  f"{a['zdot_min']:.3f} | {a['p_max']:.4f} | {a['p_min']:.4f} | "
                  f"{d['p_mean']:.4f} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--transient", action="store_true", help="also run case 4 (minutes)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--only", nargs="*", help="transient rows only, as H/L:point (4:top)")
    args = ap.parse_args()
    if not args.only:
        static_table()
    if args.transient or args.only:
        transient_table(Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="shear_")),
                        args.only)


if __name__ == "__main__":
    main()
