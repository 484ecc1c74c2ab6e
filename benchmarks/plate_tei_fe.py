"""The TEI growth rate σ(k) against the code's own plate2d time stepping (a periodic layer).

    python benchmarks/plate_tei_fe.py [--k 0.355 0.785 1.5] [--v0 95.885732] [--nx 16]
        [--nz-per-L 4] [--dt 0.005] [--tau-end 4] [--out results/benchmarks]

A plate2d section in plane strain with held ends (rollers at z = 0 and z = A = π/k: the
symmetry planes of cos(k z)), bilateral walls and a prescribed velocity v0 (``drive =
"velocity"``) is the infinite layer of :mod:`fe_frog.analysis.tei` exactly: with v fixed
and the walls bilateral the problem is linear, and the z-uniform part (which the held
plate drives with κ = 1, a base state unlike the free box's) does not mix with the
cos(k z) part on a tensor mesh. θ0 = 1 + ε cosh(x) cos(k z) is put into the model after
it is built (scenes take θ0(x) only) and the state restarted from it. The amplitude of
cos(k z) in the wall pressure, A(τ) = (2/A_z) ∫ (P − p̄) cos(k z) dz on the right wall,
is fitted by log A over the second half of the run. ``shape_tol = 1e-10``: the default
1e-4 would bound the perturbation's flux error by 1e-4 p̄, not small against a small
mode (0 never settles: round-off). Writes plate_tei_fe_nx<nx>_dt<dt>.csv under
OUT/plate_tei/.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import dolfinx_solver  # noqa: F401  (before dolfinx/petsc4py)

import numpy as np

from fe_frog.analysis import tei
from fe_frog.config.scene import Scene
from fe_frog.fem._dolfinx import MPI

ROOT = Path(__file__).resolve().parents[1]
EPS = 1e-2  # the seed's amplitude (by θ of the base)
V0 = 95.88573228457275  # the case-4 box's steady sliding velocity


def run(
    comm,
    k: float,
    v0: float,
    nx: int,
    dt: float,
    tau_end: float,
    nz_per_L: float,
    shape_tol: float = 1e-10,
    eps: float = EPS,
):
    from fe_frog.models.plate2d.model import FrogSlider2D

    A = math.pi / k
    nz = max(4, round(nz_per_L * A))
    sc = Scene.from_dict({
        "model": "plate2d", "plane": "strain", "ends": "constrained", "contact": "bilateral",
        "plate_mesh": "structured", "cells": nx, "aspect": A, "mesh_nz": nz,
        "drive": "velocity", "zdot_drive": repr(v0), "theta0": 1.0, "scheme": "bdf2",
        "dt": dt, "adaptive": False, "shape_tol": shape_tol, "outputs": ["series"],
        "fields": False, "tau_end": tau_end,
    })  # fmt: skip
    m = FrogSlider2D(comm, sc)
    fe = m.fe  # seed θ0 = θ_b (1 + ε cosh(x) cos(k z)), restart from it (scenes take θ0(x))
    p, F = sc.params, sc.friction.value_and_slope(v0)[0]
    a = p.gamma * F * v0
    # the held plate's (κ = 1) stationary θ when a < Bi (then the base stays put), else 1
    th = 1.0 / (1.0 - a / p.Bi) if a < p.Bi else 1.0
    fe.theta.interpolate(lambda x: th * (1.0 + eps * np.cosh(x[0]) * np.cos(k * x[1])))
    fe.theta.x.petsc_vec.copy(m.now.theta)
    fe._reset_from(m.now.theta)
    m.reset_state(zd=v0)
    ts, amps = [], []
    for info in m.evolve(tau_end, 0.05):
        prof = m.wall_profile()
        if comm.rank == 0:
            z, P = prof["right"]["z"], prof["right"]["P"]
            f = (P - prof["pbar"]) * np.cos(k * z)
            amps.append(2.0 / A * float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(z))))
            ts.append(info.tau)
    return np.array(ts), np.array(amps), a, p, nz


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=float, nargs="+", default=[0.355, 0.785, 1.5])
    ap.add_argument("--v0", type=float, default=V0)
    ap.add_argument("--nx", type=int, default=16)
    ap.add_argument("--nz-per-L", type=float, default=4.0)
    ap.add_argument("--dt", type=float, default=0.005)
    ap.add_argument("--tau-end", type=float, default=4.0)
    ap.add_argument("--shape-tol", type=float, default=1e-10, help="the plate's shape_tol")
    ap.add_argument("--eps", type=float, default=EPS, help="the seed's amplitude")
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks"))
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    rows, hist = [], []
    for k in args.k:
        t, amp, a, p, nz = run(
            comm,
            k,
            args.v0,
            args.nx,
            args.dt,
            args.tau_end,
            args.nz_per_L,
            args.shape_tol,
            args.eps,
        )
        if comm.rank != 0:
            continue
        hist += [(k, tt, aa) for tt, aa in zip(t, amp, strict=True)]
        sel = (t >= 0.5 * args.tau_end) & (amp != 0.0)
        slope = np.polyfit(t[sel], np.log(np.abs(amp[sel])), 1)[0]
        half = t >= 0.75 * args.tau_end
        late = np.polyfit(t[half], np.log(np.abs(amp[half])), 1)[0]
        pred = tei.growth_rate(k, p.Bi, a, p.nu1).sigma
        rows.append({"k": k, "v0": args.v0, "a": a, "nx": args.nx, "nz": nz, "dt": args.dt,
                     "tau_end": args.tau_end, "shape_tol": args.shape_tol, "eps": args.eps,
                     "sigma_fe": slope, "sigma_fe_last_quarter": late, "sigma_tei": pred,
                     "diff": slope - pred})  # fmt: skip
        print(f"k = {k:g} (A = {math.pi / k:.3f} L, {args.nx} x {nz} cells, dt = {args.dt:g}): "
              f"sigma plate2d = {slope:+.5f} (last quarter {late:+.5f}), TEI = {pred:+.5f}, "
              f"diff {slope - pred:+.2e}; a = {a:.6f}")  # fmt: skip
    if comm.rank == 0 and rows:
        out = Path(args.out) / "plate_tei"
        out.mkdir(parents=True, exist_ok=True)
        tag = "" if args.v0 == V0 else f"_v{args.v0:g}"
        if args.shape_tol != 1e-10 or args.eps != EPS:
            tag += f"_st{args.shape_tol:g}_eps{args.eps:g}"
        name = out / f"plate_tei_fe_nx{args.nx}_dt{args.dt:g}{tag}.csv"
        with open(name, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        with open(name.with_name(name.stem + "_series.csv"), "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["k", "tau", "amplitude"])
            w.writerows(hist)
        print(f"wrote {name} and its _series.csv")


if __name__ == "__main__":
    main()
