"""Generate 2-D plate meshes (gmsh) into the cache folder that plate2d runs read.

    python meshes/plate.py [--aspect 4] [--h 0.1] [--h-corner 0.02] [--h-wall H]
                           [--cell triangle|quadrilateral] [--refine K] [--out meshes/cache]

Writes ``<key>.msh`` (read by ``model = "plate2d"`` runs with the same [plate] mesh keys
instead of meshing again) and ``<key>.xdmf`` (mesh + facet tags, for ParaView). ``--refine K``
also writes the K halvings of every size (mesh-convergence studies). The generator itself
is :mod:`fe_frog.models.plate2d.mesh` (the package needs it at run time); ``fe-frog mesh`` does
the same from a scene.
"""

import argparse
import sys

from fe_frog.models.plate2d.mesh import PlateMeshSpec, default_cache_dir, write_mesh_files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aspect", type=float, default=4.0, help="H/L")
    ap.add_argument("--h", type=float, default=0.1, help="bulk cell size (by L)")
    ap.add_argument("--h-corner", type=float, default=0.02, help="size at the wall corners")
    ap.add_argument("--h-wall", type=float, default=None, help="size along the walls")
    ap.add_argument("--cell", default="triangle", choices=["triangle", "quadrilateral"])
    ap.add_argument("--refine", type=int, default=0, help="also write K halvings")
    ap.add_argument("--out", default=None, help="folder (default: meshes/cache)")
    args = ap.parse_args(argv)
    out = args.out or default_cache_dir() or "meshes/cache"
    spec = PlateMeshSpec(args.aspect, args.h, args.h_corner, args.h_wall, args.cell)
    for k in range(args.refine + 1):
        s = spec.scaled(0.5**k)
        msh, _, stats = write_mesh_files(s, out)
        print(f"{msh.name}: {stats}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
