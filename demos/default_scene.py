"""The paper's fourth case (stick-slip), run on all ranks of ``mpirun``.

    mpirun -n 2 python demos/default_scene.py [--out results/default] [--set NAME=VALUE ...]

Writes timeseries.csv, fields.xdmf (open with ParaView's "Xdmf3ReaderT"), summary.json
and PNG plots, then prints what a user looks at first.
"""

from __future__ import annotations

import argparse

from mpi4py import MPI

from fe_frog.config.scene import Scene, parse_set
from fe_frog.run import run_scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/default")
    ap.add_argument("--set", dest="sets", action="append", default=[])
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    scene = Scene.default([parse_set(s) for s in args.sets])
    summary = run_scene(comm, scene, args.out, progress=False)
    if comm.rank == 0:
        d, g = summary["diagnostics"], summary["groups"]
        print(f"frog-slider, case 4: eps1 = {g['eps1']:g}, Bi = {g['Bi']:g}, m0 = {g['m0']:g}, "
              f"gamma = {g['gamma']:.4f}  on {comm.size} rank(s)")
        print(f"  regime        {d['regime']}")
        if d.get("period"):
            print(f"  period        {d['period']:.4f}  (= {d['period_s']:.2f} s)")
            print(f"  stick / slip  {d['stick_durations'][-1]:.3f} / {d['slip_durations'][-1]:.3f}")
        a = d["amplitudes"]
        print(f"  zdot          {a['zdot_min']:.3g} .. {a['zdot_max']:.4g}")
        print(f"  p             {a['p_min']:.4g} .. {a['p_max']:.4g}")
        t = summary["timing"]
        print(f"  wall {t['wall_s']:.2f} s (setup {t['setup_s']:.2f}, solve {t['solve_s']:.2f}, "
              f"output {t['output_s']:.2f})")
        print(f"  outputs in {args.out}: " + ", ".join(
            [f for f in ("timeseries.csv", "fields.xdmf", "summary.json")]
            + summary["files"].get("plots", [])))


if __name__ == "__main__":
    main()
