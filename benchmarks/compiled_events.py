"""Set-valued friction and adaptive stepping on the compiled loop: cost at equal accuracy.

The target: set-valued and adaptive scenes within 3x of the
fixed-step regularized ones at equal accuracy. The scene is the default stick-slip scene
of the reduced models (modal, 8 modes, the paper's loads, τ = 0 .. 120, outputs every
0.5). For each way of running it

* ``regularized, fixed``: regularized friction (44), fixed SDIRK2 steps dt;
* ``set-valued, fixed``: exact stick and located stick/slip events, fixed steps dt;
* ``set-valued, adaptive``: the same with the adaptive controller, tolerance rtol;
* ``regularized, adaptive``: regularized friction, adaptive, rtol;

a ladder of dt (or rtol) is run on the compiled loop, each run's error is the largest
|z − z_ref| over the output milestones relative to max |z_ref|, against a reference of
the same friction model (fixed dt = 1e-4 for the regularized law, adaptive rtol = 1e-9
for the set-valued one: the two laws are different models, differing by O(ε0)), and
the table gives the cheapest run reaching each target error (time: the whole ``evolve``,
best of ``--repeats``) and its cost against the fixed-step regularized one.

``--model fe``: the same for the 1-D FE model on its compiled loop (``--cells`` P1 cells,
lumped mass, the reaction pressure; :mod:`fe_frog.models.fe.banded`).

    python benchmarks/compiled_events.py [--repeats 3] [--targets 1e-2 1e-3 1e-4]
                                         [--tau-end 120] [--model fe --cells 16]
"""

from __future__ import annotations

import argparse
import time

from mpi4py import MPI

import numpy as np

from fe_frog.config.scene import Scene
from fe_frog.models import make_coupler
from fe_frog.models.compiled import CompiledCoupler

BASE = {"model": "modal", "modes": 8, "scheme": "sdirk2", "tau_end": 40.0, "output_dtau": 0.5,
        "outputs": ["series"], "plots": False, "checkpoint": False, "dt": 0.125}  # fmt: skip
WAYS = {
    "regularized, fixed": ({"friction": "regularized"}, "dt"),
    "set-valued, fixed": ({"friction": "set-valued"}, "dt"),
    "set-valued, adaptive": ({"friction": "set-valued", "adaptive": True}, "rtol"),
    "regularized, adaptive": ({"friction": "regularized", "adaptive": True}, "rtol"),
}
#: the ladders step the error by about 2x each (dt by sqrt(2) for the second-order scheme,
#: rtol by 2), so "the cheapest run reaching a target" is not decided by a coarse rung: with
#: rtol in decades an adaptive run could overshoot a target tenfold in cost
LADDER = {"dt": [0.25 * 2.0 ** (-k / 2) for k in range(0, 21)],
          "rtol": [1e-2 * 2.0**-k for k in range(0, 18)]}  # fmt: skip


def milestones(kw: dict, repeats: int = 1) -> tuple[np.ndarray, float, int]:
    """(z at the milestones, best time of evolve, steps) of one compiled run."""
    best, z, steps = np.inf, None, 0
    for _ in range(repeats):
        m = make_coupler(MPI.COMM_SELF, Scene.from_dict({**BASE, **kw, "engine": "compiled"}))
        assert isinstance(m, CompiledCoupler)
        t = time.perf_counter()
        rows = [i.z for i in m.evolve() if i.milestone]
        best = min(best, time.perf_counter() - t)
        z, steps = np.array(rows), m.counters.steps
    return z, best, steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--targets", type=float, nargs="+", default=[1e-2, 1e-3, 1e-4])
    ap.add_argument("--tau-end", type=float, default=120.0,
                    help="run length (longer: steadier timings on a shared machine)")
    ap.add_argument("--model", choices=["modal", "fe"], default="modal")
    ap.add_argument("--cells", type=int, default=16, help="P1 cells of --model fe")
    args = ap.parse_args()
    BASE["tau_end"] = args.tau_end
    if args.model == "fe":
        del BASE["modes"]
        BASE.update(model="fe", cells=args.cells, degree=1, mass="lumped", pressure="reaction")
    print(f"model {args.model}: " + ", ".join(f"{k} = {v}" for k, v in BASE.items()
                                              if k in ("modes", "cells", "tau_end")))  # fmt: skip
    refs = {
        "regularized": milestones({"friction": "regularized", "dt": 1e-4})[0],
        "set-valued": milestones({"friction": "set-valued", "adaptive": True, "rtol": 1e-9,
                                  "atol": 1e-12})[0],
    }  # fmt: skip
    runs = {}
    for way, (kw, key) in WAYS.items():
        ref = refs[kw["friction"]]
        out = []
        for val in LADDER[key]:
            extra = {key: val} if key == "dt" else {"rtol": val, "atol": 1e-3 * val}
            try:
                z, t, steps = milestones({**kw, **extra}, args.repeats)
            except Exception as exc:  # a run the ladder's coarse end cannot take
                print(f"  ({way}, {key} = {val:g}: {type(exc).__name__})")
                continue
            same = z.shape == ref.shape
            err = float(np.abs(z - ref).max() / np.abs(ref).max()) if same else np.inf
            out.append((val, err, t, steps))
        runs[way] = out
    print(f"{'way':24s} {'target':>8s} {'dt/rtol':>9s} {'error':>9s} {'steps':>7s} "
          f"{'time [s]':>9s} {'vs reg. fixed':>13s}")  # fmt: skip
    for target in args.targets:
        base = None
        for way, out in runs.items():
            ok = [r for r in out if r[1] <= target]
            if not ok:
                print(f"{way:24s} {target:8.0e} {'-':>9s} (no run of the ladder reaches it)")
                continue
            val, err, t, steps = min(ok, key=lambda r: r[2])
            base = t if way == "regularized, fixed" else base
            ratio = f"{t / base:.2f}x" if base else "-"
            print(f"{way:24s} {target:8.0e} {val:9.2e} {err:9.2e} {steps:7d} {t:9.4f} "
                  f"{ratio:>13s}")  # fmt: skip


if __name__ == "__main__":
    main()
