"""The 1-D FE model on the compiled loop: its cost per step, against the modal loop and PETSc.

Two tables (the target: the FE kernel per step within 3x of the modal kernel's):

1. **Compiled FE vs compiled modal at equal unknowns.** Both run the same C loop
   (``loop.c`` / ``loop_banded.c``) on the same scene for the same steps; the FE model with
   n dofs (P1: n − 1 cells, P2: (n − 1)/2 cells) against the modal model with n − 1 modes
   (its vector holds n entries: the flux and the amplitudes). Time per step of the C calls
   alone, and of the whole ``evolve`` (with the rows handed back), best of ``--repeats``,
   the two models timed alternately. Target: FE within 3x of modal.
2. **Compiled FE vs the Python (PETSc) FE loop on the default scene**:
   ``fe-frog run --set tau_end=40 --set plots=false``, with ``engine`` auto (compiled) and
   ``python``, the summary's ``timing.solve_s`` (the time loop and its consumers: series
   rows, progress; fields and checkpoints are ``output_s``), best of ``--repeats``; and the
   same with ``--set model="fe"``, since the default scene plans its model.
3. **Contact that opens, on the compiled FE loop**: the same run (:data:`CONTACT`, scenes
   whose plate leaves the walls and comes back) with the contact events and the open
   phase in C, against the old hand-over of each contact event and of the open phase to
   the Python engine (:class:`HandOver`, the loop with ``_kernel_contact`` False) and
   against the Python (PETSc) loop; time of the whole ``evolve``, best of ``--repeats``,
   the three timed alternately, and the steps the Python engine took (``handed_over``).

    python benchmarks/compiled_fe.py [--repeats 3] [--steps 20000] [--quick] [--tables 1 2 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent


def _timed_kernel(m, spent: list) -> None:
    """Accumulate the time of the C calls alone in spent[0] (wraps ``m._kernel``)."""
    make = m._kernel

    def kernel(*args):
        run = make(*args)

        def call():
            t0 = time.perf_counter()
            status = run()
            spent[0] += time.perf_counter() - t0
            return status

        return call

    m._kernel = kernel


def _model(scene_kw: dict, steps: int):
    from mpi4py import MPI

    from fe_frog.config.scene import Scene
    from fe_frog.models import make_coupler

    dt = 2e-3
    kw = {"outputs": ["series"], "plots": False, "checkpoint": False, "dt": dt,
          "tau_end": steps * dt, "output_dtau": steps * dt, **scene_kw}  # fmt: skip
    return make_coupler(MPI.COMM_SELF, Scene.from_dict(kw))


def _time_once(scene_kw: dict, steps: int) -> tuple[float, float, str]:
    """µs per step of the C loop alone and of ``evolve``, and the engine's class."""
    m = _model(scene_kw, steps)
    name = type(m).__name__
    spent = [0.0]
    _timed_kernel(m, spent)
    t0 = time.perf_counter()
    n = sum(1 for _ in m.evolve())
    total = (time.perf_counter() - t0) / n * 1e6
    m.destroy()
    return spent[0] / n * 1e6, total, name


def _pair(fe_kw: dict, modal_kw: dict, steps: int, repeats: int):
    """Best times of the two, measured alternately (the machine's load hits both alike)."""
    best = {"fe": [float("inf")] * 2, "modal": [float("inf")] * 2}
    names = {}
    for _ in range(repeats):
        for key, kw in (("modal", modal_kw), ("fe", fe_kw)):
            c, e, names[key] = _time_once(kw, steps)
            best[key] = [min(best[key][0], c), min(best[key][1], e)]
    return best, names


def equal_unknowns(sizes, steps: int, repeats: int) -> list[dict]:
    """Table 1: compiled FE (P1, P2; lumped, consistent) against compiled modal."""
    rows = []
    for n in sizes:
        for scheme in ("be", "bdf2", "sdirk2"):
            modal_kw = {"model": "modal", "modes": n - 1, "scheme": scheme, "engine": "compiled"}
            for degree, mass in ((1, "lumped"), (1, "consistent"), (2, "lumped")):
                fe_kw = {"model": "fe", "degree": degree, "cells": (n - 1) // degree,
                         "mass": mass, "scheme": scheme, "pressure": "reaction",
                         "engine": "compiled"}  # fmt: skip
                best, names = _pair(fe_kw, modal_kw, steps, repeats)
                (fe, fe_ev), (modal, modal_ev) = best["fe"], best["modal"]
                rows.append({"n": n, "scheme": scheme, "fe": f"P{degree} {mass}",
                             "fe_us": fe, "modal_us": modal, "ratio": fe / modal,
                             "fe_evolve_us": fe_ev, "modal_evolve_us": modal_ev,
                             "engines": f"{names['fe']}/{names['modal']}"})  # fmt: skip
    return rows


#: the scenes of table 2: the default scene as `fe-frog run` runs it, and with model = "fe"
#: (the default scene's own planner may pick another model; its FE resolution is then the
#: scene keys' defaults: 64 P1 cells, BDF2, dt = 2e-3)
SCENES = (("default", []), ("default, model=fe", ['model="fe"']))


def default_scene(repeats: int) -> list[dict]:
    """Table 2: the default scene with engine auto (compiled) and python."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "HYDRA"))}
    env["OMP_NUM_THREADS"] = "1"
    out = []
    for label, sets in SCENES:
        for engine in ("auto", "python"):
            best = None
            for _ in range(repeats):
                with tempfile.TemporaryDirectory() as tmp:
                    cmd = [str(BIN / "fe-frog"), "run", "--out", tmp, "--no-progress"]
                    for kv in ("tau_end=40", "plots=false", f'engine="{engine}"', *sets):
                        cmd += ["--set", kv]
                    subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
                    s = json.loads((Path(tmp) / "summary.json").read_text())
                t, md = s["timing"], s["model"]
                if best is None or t["solve_s"] < best["solve_s"]:
                    best = {"scene": label, "engine": engine, "solve_s": t["solve_s"],
                            "output_s": t["output_s"], "setup_s": t["setup_s"],
                            "steps": s["stepping"]["steps"], "final_p": s["final_state"]["p"],
                            "model": f"{md['name']} {md.get('dofs', md.get('modes', ''))}",
                            "compiled": md["engine"].startswith("compiled")}  # fmt: skip
            out.append(best)
    return out


#: the scenes of table 3 (64 P1 cells, BDF2, dt = 2e-3): walls that cool and heat the plate
#: in turn (two losses, two closures; Bi_gap = 0.5 against Bi = 5), and a plate cooling
#: off the walls for good (one loss)
CONTACT = (
    ("wave, Bi_gap 0.5", {"h_T": "1.5*cos(2*tau)", "h_F": 0.5, "tau_end": 6.0, "Bi_gap": 0.5}),
    ("cools off", {"theta0": "0.5 + 0.2*x", "h_T": -0.5, "tau_end": 6.0, "Bi_gap": 0.5}),
)


def _hand_over_class():
    """The compiled FE loop that hands the contact events and the open phase to Python."""
    from fe_frog.models.fe.banded import CompiledFrogSlider1D

    class HandOver(CompiledFrogSlider1D):
        _kernel_contact = False

    return HandOver


def contact_open(repeats: int) -> list[dict]:
    """Table 3: C contact against the old hand-over and the Python loop, same runs."""
    from mpi4py import MPI

    from fe_frog.config.scene import Scene
    from fe_frog.models import make_coupler

    hand_over = _hand_over_class()
    rows = []
    for label, kw in CONTACT:
        scene = Scene.from_dict({"outputs": ["series"], "plots": False, "checkpoint": False,
                                 "model": "fe", "cells": 64, "dt": 2e-3, "scheme": "bdf2",
                                 "output_dtau": 0.25, **kw})  # fmt: skip
        makers = {"C contact": lambda s=scene: make_coupler(MPI.COMM_SELF, s),
                  "hand-over": lambda s=scene: hand_over(MPI.COMM_SELF, s),
                  "python": lambda s=scene: make_coupler(MPI.COMM_SELF,
                                                         s.replace(engine="python"))}  # fmt: skip
        best = dict.fromkeys(makers, float("inf"))
        info = {}
        for _ in range(repeats):
            for key, make in makers.items():
                m = make()
                t0 = time.perf_counter()
                for _ in m.evolve():
                    pass
                best[key] = min(best[key], time.perf_counter() - t0)
                c = m.counters
                info[key] = (c.steps, c.contact_loss, c.contact_closure,
                             getattr(m, "handed_over", c.steps), m.now.z)  # fmt: skip
                m.destroy()
        rows.append({"scene": label, "best": best, "info": info})
    return rows


def _print_contact(repeats: int) -> None:
    print(f"\n3. contact that opens, compiled FE (64 P1 cells, bdf2, dt = 2e-3; evolve, s, "
          f"best of {repeats})")  # fmt: skip
    print(f"{'scene':>17} {'loop':>10} {'steps':>6} {'loss':>5} {'closure':>8} "
          f"{'by Python':>10} {'evolve_s':>9} {'/ C contact':>12} {'final z':>20}")  # fmt: skip
    for r in contact_open(repeats):
        base = r["best"]["C contact"]
        for key, t in r["best"].items():
            steps, loss, closure, handed, z = r["info"][key]
            print(f"{r['scene']:>17} {key:>10} {steps:>6} {loss:>5} {closure:>8} {handed:>10} "
                  f"{t:>9.4f} {t / base:>12.1f} {z!r:>20}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--quick", action="store_true", help="fewer sizes and steps")
    ap.add_argument("--tables", type=int, nargs="+", default=[1, 2, 3], choices=[1, 2, 3])
    a = ap.parse_args()
    if 1 in a.tables:
        _print_equal_unknowns(a)
    if 2 in a.tables:
        _print_default_scene(a.repeats)
    if 3 in a.tables:
        _print_contact(a.repeats)


def _print_equal_unknowns(a) -> None:
    sizes = (17, 65) if a.quick else (17, 65, 257, 1025)
    steps = 2000 if a.quick else a.steps
    print(f"1. compiled FE vs compiled modal at equal unknowns n ({steps} steps, "
          f"µs per step, best of {a.repeats})")  # fmt: skip
    print("   C loop: the kernel calls alone; evolve: with the StepInfo rows handed back")
    print(f"{'n':>6} {'scheme':>7} {'FE':>14} {'C FE':>8} {'C modal':>8} {'FE/modal':>9} "
          f"{'evolve FE':>10} {'evolve modal':>13}")  # fmt: skip
    worst = 0.0
    for r in equal_unknowns(sizes, steps, a.repeats):
        worst = max(worst, r["ratio"])
        print(f"{r['n']:>6} {r['scheme']:>7} {r['fe']:>14} {r['fe_us']:>8.3f} "
              f"{r['modal_us']:>8.3f} {r['ratio']:>9.2f} {r['fe_evolve_us']:>10.2f} "
              f"{r['modal_evolve_us']:>13.2f}")  # fmt: skip
    print(f"   worst FE/modal (C loop): {worst:.2f} (target: within 3)")


def _print_default_scene(repeats: int) -> None:
    print("\n2. default scene (fe-frog run --set tau_end=40 --set plots=false), "
          f"best of {repeats}")  # fmt: skip
    rows = default_scene(repeats)
    print(f"{'scene':>18} {'model dofs':>11} {'engine':>8} {'compiled':>8} {'steps':>6} "
          f"{'solve_s':>8} {'µs/step':>8} {'output_s':>9} {'final p':>20}")  # fmt: skip
    for r in rows:
        print(f"{r['scene']:>18} {r['model']:>11} {r['engine']:>8} {r['compiled']!s:>8} "
              f"{r['steps']:>6} {r['solve_s']:>8.3f} {1e6 * r['solve_s'] / r['steps']:>8.1f} "
              f"{r['output_s']:>9.3f} {r['final_p']!r:>20}")  # fmt: skip
    for k in range(0, len(rows), 2):
        ratio = rows[k + 1]["solve_s"] / rows[k]["solve_s"]
        print(f"   {rows[k]['scene']}: python / auto solve_s = {ratio:.1f}x")


if __name__ == "__main__":
    main()
