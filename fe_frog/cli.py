"""The ``fe-frog`` command.

    fe-frog run [SCENE.toml] [--set NAME=VALUE ...] [--out DIR] [--restart FILE]
    fe-frog stability [SCENE.toml] [--set NAME=VALUE ...] [--out DIR] [--figures]
    fe-frog scene [SCENE.toml] [--set NAME=VALUE ...]      print the resolved scene
    fe-frog keys                                             list every scene key

Rejected input exits with status 2 and one line naming the parameter; nothing is
written. Under MPI an unexpected error on one rank aborts all ranks instead of
leaving the others waiting in a collective.
"""

from __future__ import annotations

import argparse
import sys
import time
import traceback
from pathlib import Path

from fe_frog.parameters import ParameterError

__all__ = ["main"]

_T_START = time.perf_counter()


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="fe-frog",
        description="FEniCSx frog-slider: frictional self-excited vibrations driven by heat",
    )
    sub = ap.add_subparsers(dest="command", required=True)

    def scene_args(p):
        p.add_argument("scene", nargs="?", help="scene TOML (default: the paper's case 4)")
        p.add_argument(
            "--set",
            dest="sets",
            action="append",
            default=[],
            metavar="NAME=VALUE",
            help="override a scene key, e.g. --set eps1=400 --set tau_end=150",
        )

    r = sub.add_parser("run", help="run a transient")
    scene_args(r)
    r.add_argument("--out", default="results/run", help="output directory")
    r.add_argument("--restart", metavar="CHECKPOINT", help="continue from a checkpoint")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    s = sub.add_parser("stability", help="stationary states and linear stability (section 5)")
    scene_args(s)
    s.add_argument("--out", default="results/stability", help="output directory")
    s.add_argument("--figures", action="store_true", help="also draw the paper's Figs. 3-5")
    sc = sub.add_parser("scene", help="print the resolved scene as TOML")
    scene_args(sc)
    sub.add_parser("keys", help="list every scene key with its default and meaning")
    return ap


def _load_scene(args, *, restart: str | None = None):
    from fe_frog.scene import Scene, parse_set

    overrides = [parse_set(s) for s in args.sets]
    if args.scene:
        return Scene.from_toml(args.scene, overrides)
    if restart:
        from fe_frog.checkpoint import read_checkpoint

        ck = Path(restart)
        if not ck.is_file():
            raise ParameterError(f"restart: checkpoint not found: {ck}")
        return Scene.from_dict(read_checkpoint(ck)["scene"], overrides=overrides, source=str(ck))
    return Scene.default(overrides)


def _cmd_keys() -> int:
    from fe_frog.scene import SPEC

    section = None
    for name, key in SPEC.items():
        if key.section != section:
            section = key.section
            print(f"[{section}]")
        print(f"  {name:12s} default {key.default!r:14}  {key.doc}")
    return 0


def _cmd_scene(args) -> int:
    print(_load_scene(args).to_toml(), end="")
    return 0


def _cmd_stability(args, comm) -> int:
    from fe_frog import stability

    scene = _load_scene(args)
    if comm.rank == 0:
        report = stability.report_for_scene(scene)
        print(stability.format_table(report))
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        stability.write_stability(report, out)
        if args.figures:
            from fe_frog.stability_figures import make_figures

            paths = make_figures(out, friction=scene.friction, gamma=scene.groups["gamma"])
            for p in paths.values():
                print(f"wrote {p}")
        print(f"wrote {out / 'stability.json'}")
    return 0


def _cmd_run(args, comm) -> int:
    scene = _load_scene(args, restart=args.restart)
    if args.restart:
        from fe_frog.run import check_restart_scene

        check_restart_scene(scene, Path(args.restart))
    t_imp = time.perf_counter()
    from fe_frog.run import run_scene  # imports DOLFINx

    timings = {"import_s": time.perf_counter() - t_imp, "startup_s": t_imp - _T_START}
    summary = run_scene(
        comm,
        scene,
        args.out,
        restart=args.restart,
        progress=False if args.no_progress else None,
        timings=timings,
    )
    if comm.rank == 0:
        d = summary["diagnostics"]
        line = f"{summary['status']}: regime {d.get('regime')}"
        if d.get("period"):
            line += f", period {d['period']:.5g} (= {d['period_s']:.4g} s)"
        line += (
            f"; {summary['stepping']['steps']} steps, "
            f"wall {summary['timing']['wall_s']:.2f} s -> {args.out}"
        )
        print(line)
        if summary["message"]:
            print(summary["message"])
    codes = {"completed": 0, "interrupted": 130}
    return codes.get(summary["status"], 3)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``fe-frog``."""
    args = _parser().parse_args(argv)
    if args.command == "keys":
        return _cmd_keys()
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    try:
        if args.command == "scene":
            return _cmd_scene(args)
        if args.command == "stability":
            return _cmd_stability(args, comm)
        return _cmd_run(args, comm)
    except ParameterError as exc:  # raised identically on every rank, before collectives
        if comm.rank == 0:
            print(f"fe-frog: error: {exc}", file=sys.stderr)
        return 2
    except Exception:
        if comm.size > 1:  # do not leave the other ranks waiting in a collective
            traceback.print_exc()
            sys.stderr.flush()
            comm.Abort(1)
        raise


if __name__ == "__main__":
    sys.exit(main())
