"""A 2-D plate run: the paper's case 4 on the cross-section, fields in XDMF, P(z) profiles.

    mpirun -n 2 python demos/plate2d.py [--out results/plate2d] [--set NAME=VALUE ...]

Runs the default scene with ``model = "plate2d"`` (free ends, unilateral contact, H/L = 4,
graded gmsh mesh) and writes timeseries.csv, fields.xdmf (θ, u, stresses: open with
ParaView's Xdmf3ReaderT), profiles.csv and profiles.png (P(z) and θ(1, z) at the output
times) and summary.json. It also runs the 1-D model with the paper notes §14 scaled groups
(P* → κ P*: ε1 → κ ε1, γ → κ γ, m0 → m0/κ), which a bilateral free plate reproduces, and
prints both.
"""

import argparse
import sys
import time

from fe_frog.config.scene import Scene, parse_set
from fe_frog.fem._dolfinx import MPI
from fe_frog.run import run_scene

PLATE = {
    "model": "plate2d",
    "aspect": 4.0,
    "ends": "free",
    "contact": "unilateral",
    "tau_end": 6.0,
    "output_dtau": 0.5,
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/plate2d")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE")
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    scene = Scene.from_dict(PLATE, overrides=[parse_set(s) for s in args.sets])
    t0 = time.perf_counter()
    summary = run_scene(comm, scene, args.out, progress=False)
    t_2d = time.perf_counter() - t0
    nu = scene.params.nu1
    kappa = (1 - 2 * nu) / (1 - nu)
    g = scene.groups
    scaled = scene.replace(model="fe", eps1=kappa * g["eps1"], gamma=kappa * g["gamma"],
                           m0=g["m0"] / kappa, outputs=["series"], fields=False,
                           plots=False, checkpoint=False)  # fmt: skip
    from fe_frog.models import make_coupler

    ref = make_coupler(comm, scaled)
    p1d = [kappa * i.p for i in ref.evolve()][-1]
    ref.destroy()
    if comm.rank == 0:
        d = summary["diagnostics"]
        m = summary["model"]
        f = summary["final_state"]
        print(f"plate2d: {summary['status']}, regime {d.get('regime')}, {m['dofs']} heat dofs, "
              f"{summary['stepping']['steps']} steps, {t_2d:.1f} s on {comm.size} "
              "rank(s)")  # fmt: skip
        print(f"  final p = {f['p']:.6g}; 1-D with P* -> kappa P*: kappa p = {p1d:.6g} "
              f"(equal for bilateral contact; unilateral releases the corner tension)")
        print(f"  contact set updates {m['contact_updates']}, flux-shape updates "
              f"{m['shape_updates']}; wrote {args.out}/fields.xdmf, profiles.csv, profiles.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
