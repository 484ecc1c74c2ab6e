"""The ``fe-frog`` command.

    fe-frog run [SCENE.toml] [--set NAME=VALUE ...] [--out DIR] [--restart FILE]
    fe-frog stability [SCENE.toml] [--set NAME=VALUE ...] [--out DIR] [--figures]
    fe-frog scene [SCENE.toml] [--set NAME=VALUE ...]      print the resolved scene
    fe-frog plan [SCENE.toml] [--set NAME=VALUE ...] [--json]   the planner's choice
    fe-frog keys                                             list every scene key
    fe-frog mesh [SCENE.toml] [--set NAME=VALUE ...] [--out DIR] [--force]
                                      the gmsh plate (2-D) or box (plate3d) mesh files
    fe-frog sweep SWEEP.toml [--out DIR] [--resume] [--retry-failed]   a parameter sweep
                                      (exit status 4 when some point failed)
    fe-frog shoot [SCENE.toml] [--set NAME=VALUE ...] [--out DIR]   periodic orbit + Floquet

Rejected input exits with status 2 and one line naming the parameter; nothing is
written. Under MPI an unexpected error on one rank aborts all ranks instead of
leaving the others waiting in a collective.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from fe_frog.core.parameters import ParameterError
from fe_frog.engine.parallel import abort_on_error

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
    pl = sub.add_parser(
        "plan", help="show the model and discretization the planner picks (runs nothing)"
    )
    scene_args(pl)
    pl.add_argument("--json", action="store_true", help="print the plan as JSON")
    sub.add_parser("keys", help="list every scene key with its default and meaning")
    me = sub.add_parser(
        "mesh",
        help="write the scene's gmsh mesh (.msh cache + .xdmf): the 2-D plate, or the box for "
        "model = 'plate3d'; runs read it instead of meshing",
    )
    scene_args(me)
    me.add_argument(
        "--out", default=None, help="folder (default: $FE_FROG_MESH_CACHE or meshes/cache)"
    )
    me.add_argument(
        "--force", action="store_true", help="mesh again even when a valid cached file exists"
    )
    sw = sub.add_parser("sweep", help="run a parameter sweep (grid or list), resumable, MPI")
    sw.add_argument("sweep", help="sweep TOML (see docs/sweeps.md, demos/sweep_example.toml)")
    sw.add_argument("--out", help="output directory (default: the file's out, results/sweep)")
    sw.add_argument("--resume", action="store_true", help="continue a sweep in --out")
    sw.add_argument("--retry-failed", action="store_true", help="recompute failed points")
    sw.add_argument("--no-progress", action="store_true", help="no progress output")
    sh = sub.add_parser("shoot", help="the periodic orbit at the scene's eps1 by shooting")
    scene_args(sh)
    sh.add_argument("--out", default="results/shoot", help="output directory (orbit.json)")
    sh.add_argument("--tau-guess", type=float, default=60.0,
                    help="time stepping from the scene's initial state for the first guess")
    sh.add_argument("--monodromy", choices=("exact", "fd"), default="exact",
                    help="monodromy from the tangent-linear step (exact, default) or by "
                         "finite differences (fd, regularized friction only)")
    return ap


def _load_scene(args, *, restart: str | None = None, planned_default: bool = False):
    from fe_frog.config.scene import Scene, parse_set

    overrides = [parse_set(s) for s in args.sets]
    if args.scene:
        return Scene.from_toml(args.scene, overrides)
    if restart:
        from fe_frog.engine.checkpoint import read_checkpoint

        ck = Path(restart)
        try:
            found = ck.is_file()
        except (OSError, ValueError) as exc:  # a name too long, a NUL byte
            raise ParameterError(f"restart: {restart!r} is not a usable path: {exc}") from None
        if not found:
            raise ParameterError(f"restart: checkpoint not found: {ck}")
        try:
            given = read_checkpoint(ck)["scene"]
        except ParameterError:
            raise
        except Exception as exc:  # a truncated or foreign file: zip, JSON or key errors
            raise ParameterError(f"restart: cannot read checkpoint {ck}: {exc}") from None
        return Scene.from_dict(given, overrides=overrides, source=str(ck))
    if planned_default:  # the built-in default scene asks for an accuracy (model = "auto")
        return Scene.from_toml("default", overrides)
    return Scene.default(overrides)


def _cmd_keys() -> int:
    from fe_frog.config.scene import SPEC

    section = None
    for name, key in SPEC.items():
        if key.section != section:
            section = key.section
            print(f"[{section}]")
        print(f"  {name:20s} {key.default!r:26}  {key.doc}")
    return 0


def _cmd_scene(args) -> int:
    print(_load_scene(args, planned_default=True).to_toml(), end="")
    return 0


def _cmd_plan(args, comm) -> int:
    import json

    from fe_frog.analysis.planner import plan_scene
    from fe_frog.run import lift_off_samples

    plan = plan_scene(_load_scene(args, planned_default=True), comm=comm,
                      lift_off=lift_off_samples)  # fmt: skip
    if comm.rank == 0:
        if args.json:
            print(json.dumps(plan.report(), indent=1))
        else:
            print(plan.format())
            sets = " ".join(f"--set {k}={json.dumps(v)}" for k, v in plan.choice.items()
                            if v is not None)  # fmt: skip
            drop = [k for k, v in plan.choice.items() if v is None]  # a plate tier's resets
            gone = f" (with {', '.join(drop)} removed from the scene)" if drop else ""
            print(f"equivalent run: fe-frog run {args.scene or ''} {sets}{gone}".replace("  ", " "))
    return 0


def _cmd_mesh(args, comm) -> int:
    from fe_frog.models.plate2d.mesh import default_cache_dir, spec_from_scene, write_mesh_files

    scene = _load_scene(args)
    v = scene.values
    if v["plate_mesh"] != "gmsh" and v["model"] in ("plate2d", "plate3d"):
        raise ParameterError(
            f"mesh: plate_mesh = {v['plate_mesh']!r} (model = {v['model']!r}) is built in "
            "memory at every run, not a gmsh mesh; fe-frog mesh needs plate_mesh = 'gmsh'"
        )
    if v["model"] == "plate3d":
        from fe_frog.models.plate3d.model import box_spec

        spec = box_spec(scene)
    else:  # plate2d, and any other model: the 2-D plate of its [plate] keys
        spec = spec_from_scene(scene)
    out = args.out or default_cache_dir() or "meshes/cache"
    if comm.rank == 0:  # gmsh meshes serially; the runs read the .msh on rank 0
        msh, xdmf, stats = write_mesh_files(spec, out, force=args.force)
        what = "read the cached" if stats.pop("cached") else "wrote"
        print(f"{what} {msh}, wrote {xdmf}: {stats}")
    return 0


def _cmd_stability(args, comm) -> int:
    from fe_frog.analysis import stability
    scene = _load_scene(args)
    from fe_frog.physics.walls import walls_active

    if walls_active(scene.values):
        raise ParameterError(
            "stability: section 5's stationary states and characteristic function are those "
            "of the paper's walls (constant Bi, sinks at h_T, all the heat in the plate); the "
            "thermal-contact options (Bi_contact, Bi_gap_law, heat_partition, wall) are not in them"
        )
    if comm.rank == 0:
        report = stability.report_for_scene(scene)
        print(stability.format_table(report))
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        stability.write_stability(report, out)
        if args.figures:
            from fe_frog.analysis.stability_figures import make_figures

            paths = make_figures(out, friction=scene.friction, gamma=scene.groups["gamma"])
            for p in paths.values():
                print(f"wrote {p}")
        print(f"wrote {out / 'stability.json'}")
    return 0


def _cmd_shoot(args, comm) -> int:
    import json

    from fe_frog.analysis.shooting import ShootingProblem

    scene = _load_scene(args)
    pb = ShootingProblem(comm, scene, monodromy=args.monodromy)
    eps1 = scene.groups["eps1"]
    x0, T0 = pb.guess_from_run(eps1, tau=args.tau_guess)
    orb = pb.solve(x0, T0, eps1)
    if comm.rank == 0:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "orbit.json").write_text(json.dumps(orb.to_dict(), indent=1))
        lead = orb.leading
        print(f"periodic orbit at eps1 = {eps1:g}: T = {orb.T:.7g} ({orb.iterations} Newton "
              f"iterations), {'stable' if orb.stable else 'unstable'}: leading multiplier "
              f"{lead.real:.4g}{lead.imag:+.3g}i (|mu| = {abs(lead):.3g}), trivial "
              f"{orb.trivial.real:.6f} (|mu - 1| = {orb.trivial_distance:.2e}, "
              f"{orb.monodromy} monodromy); zdot {orb.stats['zdot_min']:.4g}..."
              f"{orb.stats['zdot_max']:.4g}, stick fraction {orb.stats['stick_fraction']:.3f}"
              f" -> {out / 'orbit.json'}")
    return 0


def _cmd_sweep(args, comm) -> int:
    from fe_frog.studies.sweep import load_sweep, run_sweep

    spec = load_sweep(args.sweep, comm=comm)
    res = run_sweep(
        comm,
        spec,
        args.out,
        resume=args.resume,
        retry_failed=args.retry_failed,
        progress=False if args.no_progress else None,
    )
    if comm.rank == 0:
        print(
            f"sweep: {res['completed']} completed, {res['failed']} failed, {res['missing']} "
            f"missing of {res['total']} ({res['computed_now']} computed now, "
            f"{res['wall_s']:.1f} s) -> {res['table']}"
        )
    return 4 if res["failed"] else 0


def _cmd_run(args, comm, worker=None) -> int:
    scene = _load_scene(args, restart=args.restart, planned_default=True)
    out = Path(args.out)
    try:
        not_a_dir = out.exists() and not out.is_dir()
    except (OSError, ValueError) as exc:  # a name too long, a NUL byte
        raise ParameterError(f"--out {args.out!r} is not a usable path: {exc}") from None
    if not_a_dir:
        raise ParameterError(f"--out {out} exists and is not a directory")
    if args.restart:
        from fe_frog.engine.checkpoint import check_restart_scene

        check_restart_scene(scene, Path(args.restart))
    t_imp = time.perf_counter()
    from fe_frog.run import run_scene  # the FE model imports DOLFINx only when built

    timings = {"import_s": time.perf_counter() - t_imp, "startup_s": t_imp - _T_START}
    summary = run_scene(
        comm,
        scene,
        args.out,
        restart=args.restart,
        progress=False if args.no_progress else None,
        timings=timings,
        worker=worker,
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
        est = summary.get("error_estimate") or {}
        if est.get("method", "none") != "none":
            from fe_frog.analysis.error_estimate import format_estimate, quantities_of

            q = quantities_of(d, summary["final_state"])
            print(f"error estimate ({100 * (est['cost_fraction'] or 0):.0f} % of the solve): "
                  + format_estimate(q, est))  # fmt: skip
    codes = {"completed": 0, "interrupted": 130}
    return codes.get(summary["status"], 3)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``fe-frog`` in-process: the exit status (:func:`entry` is the script)."""
    return _dispatch(_parser().parse_args(argv))


def _dispatch(args) -> int:
    if args.command == "keys":
        return _cmd_keys()
    worker = None
    if args.command == "run":  # forked before MPI starts its threads (fe_frog.postprocess)
        from fe_frog.postprocess import fork_early

        worker = fork_early()
    try:
        return _main(args, worker)
    finally:
        if worker is not None:  # the run closed it; not when it failed before that
            _close_forked(worker)


def _close_forked(proc) -> None:
    """End a forked worker the run did not take over and close (rejected input, an error).

    It has written nothing (it writes only what a run asks for), so it is killed, not
    waited for: a rejected scene exits at once.
    """
    import contextlib

    with contextlib.suppress(OSError, ValueError):
        proc.stdin.close()
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def _main(args, worker) -> int:
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    commands = {"scene": lambda: _cmd_scene(args), "mesh": lambda: _cmd_mesh(args, comm),
                "stability": lambda: _cmd_stability(args, comm),
                "plan": lambda: _cmd_plan(args, comm), "sweep": lambda: _cmd_sweep(args, comm),
                "shoot": lambda: _cmd_shoot(args, comm)}  # fmt: skip
    try:
        with abort_on_error(comm):  # an error on one rank ends the job, never a hang
            return commands.get(args.command, lambda: _cmd_run(args, comm, worker))()
    except ParameterError as exc:  # raised identically on every rank, before collectives
        if comm.rank == 0:
            print(f"fe-frog: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # before the time loop took over SIGINT: nothing to continue
        if comm.rank == 0:
            print("fe-frog: interrupted during set-up; no checkpoint written", file=sys.stderr)
        return 130


def entry() -> None:
    """The console script ``fe-frog``: :func:`main`, then a quick exit after ``run``.

    A run has closed and flushed its files when :func:`main` returns. Without DOLFINx and
    PETSc loaded (a reduced or cached run), the interpreter's teardown of NumPy, h5py and
    the rest would only keep the user waiting (about 0.05 s here), so the process
    finalizes MPI and leaves with ``os._exit``. With PETSc loaded it exits normally:
    ``PetscFinalize`` prints what ``-log_view`` and similar options ask for.
    """
    args = _parser().parse_args()
    code = _dispatch(args)
    if args.command == "run" and not ({"petsc4py", "dolfinx"} & set(sys.modules)):
        import os

        sys.stdout.flush()
        sys.stderr.flush()
        mpi = sys.modules.get("mpi4py.MPI")
        if mpi is not None and mpi.Is_initialized() and not mpi.Is_finalized():
            mpi.Finalize()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
