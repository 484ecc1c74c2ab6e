"""Run a scene: the model's time loop feeding the writers, with restart and SIGINT.

The output directory receives ``timeseries.csv``, ``fields.xdmf``/``.h5``,
``summary.json``, ``checkpoint.npz`` and PNG plots. Rank 0 writes the small files.
A SIGINT stops every rank at the same step (the ranks agree on the flag), flushes the
files, writes the summary with ``status = "interrupted"`` and leaves the checkpoint of
the last output time; ``fe-frog run --restart DIR/checkpoint.npz`` continues it.
"""

from __future__ import annotations

import math
import platform
import signal
import subprocess
import sys
import time
from contextlib import ExitStack, contextmanager
from pathlib import Path

from mpi4py import MPI

import numpy as np

import fe_frog
from fe_frog.checkpoint import load_checkpoint, read_checkpoint, save_checkpoint
from fe_frog.coupler import RunStopped
from fe_frog.diagnostics import diagnose
from fe_frog.io import SCHEMA_VERSION, SERIES_UNITS, SeriesWriter, write_json, xdmf_times
from fe_frog.parameters import ParameterError
from fe_frog.scene import Scene

__all__ = ["Progress", "make_model", "provenance", "run_scene"]

_HISTORY = ("tau", "z", "zdot", "p", "theta_wall", "friction_force", "applied_force", "F")


class Progress:
    """A one-line progress bar on rank 0 when stdout is a terminal."""

    def __init__(self, tau_end: float, *, enabled: bool) -> None:
        self.tau_end = tau_end
        self.enabled = enabled
        self._t0 = time.perf_counter()
        self._last = 0.0

    def update(self, info, steps: int, *, force: bool = False) -> None:
        """Redraw at most 10 times a second."""
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < 0.1:
            return
        self._last = now
        frac = min(info.tau / self.tau_end, 1.0)
        el = now - self._t0
        eta = el * (1.0 - frac) / frac if frac > 0 else math.nan
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        sys.stdout.write(
            f"\r[{bar}] {100 * frac:5.1f}%  tau {info.tau:8.3f}  zdot {info.zdot:9.3g}  "
            f"p {info.p:7.4f}  steps {steps:7d}  ETA {eta:6.1f}s"
        )
        sys.stdout.flush()

    def close(self) -> None:
        """End the line."""
        if self.enabled:
            sys.stdout.write("\n")
            sys.stdout.flush()


def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(fe_frog.__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def provenance(comm: MPI.Comm) -> dict:
    """Versions, commit and MPI size for summaries.

    DOLFINx and PETSc versions are reported when they were loaded (the FE model); a
    reduced model never imports them, and they are reported as ``None``.
    """
    dolfinx_v = petsc_v = None
    if "dolfinx" in sys.modules:
        from fe_frog._dolfinx import PETSc, dolfinx

        dolfinx_v = dolfinx.__version__
        petsc_v = ".".join(str(v) for v in PETSc.Sys.getVersion())
    return {
        "fe_frog": fe_frog.__version__,
        "dolfinx": dolfinx_v,
        "petsc": petsc_v,
        "python": platform.python_version(),
        "git_commit": _git_commit(),
        "mpi_size": comm.size,
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


@contextmanager
def _sigint_flag():
    """Turn SIGINT into a flag the time loop polls (main thread only)."""
    state = {"hit": False}
    if not _is_main_thread():
        yield state
        return

    def handler(signum, frame):
        state["hit"] = True

    old = signal.signal(signal.SIGINT, handler)
    try:
        yield state
    finally:
        signal.signal(signal.SIGINT, old)


def _is_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def make_model(comm: MPI.Comm, scene: Scene):
    """The model the scene asks for (``model`` key; ``auto`` is planned first).

    ``fe`` imports DOLFINx; ``modal`` and ``lumped`` (:mod:`fe_frog.models`) do not.
    """
    from fe_frog.models import make_coupler

    if scene["model"] == "auto":  # a plate scene may be planned to a plate model
        from fe_frog.planner import plan_scene

        scene = plan_scene(scene, comm=comm).scene
    if scene["model"] == "plate2d":  # the 2-D cross-section (DOLFINx + gmsh)
        from fe_frog.plate2d.model import FrogSlider2D

        return FrogSlider2D(comm, scene)
    if scene["model"] == "plate3d":  # the 3-D box (docs/plate3d.md)
        from fe_frog.plate3d.model import FrogSlider3D

        return FrogSlider3D(comm, scene)
    return make_coupler(comm, scene)


def run_scene(
    comm: MPI.Comm,
    scene: Scene,
    out_dir: str | Path,
    *,
    restart: str | Path | None = None,
    progress: bool | None = None,
    timings: dict | None = None,
) -> dict:
    """Run ``scene`` and write its outputs to ``out_dir``; returns the summary (all ranks).

    Args:
        comm: communicator.
        scene: validated scene.
        out_dir: output directory (created).
        restart: checkpoint to continue from.
        progress: show a progress bar (default: when stdout is a terminal).
        timings: times measured by the caller (e.g. imports), merged into the summary.

    Under MPI an unexpected exception on one rank aborts the job (:mod:`fe_frog.parallel`)
    rather than leaving the other ranks waiting; a ParameterError or a RunStopped
    diagnosis is raised on every rank and propagates.
    """
    from fe_frog.parallel import abort_on_error

    with abort_on_error(comm, collective=(RunStopped,)):
        return _run_scene(comm, scene, out_dir, restart=restart, progress=progress,
                          timings=timings)  # fmt: skip


def _run_scene(comm, scene, out_dir, *, restart, progress, timings) -> dict:
    t_start = time.perf_counter()
    out = Path(out_dir)
    rank0 = comm.rank == 0
    plan = None
    if scene["model"] == "auto":  # the planner picks model and discretization
        from fe_frog.planner import plan_scene

        plan = plan_scene(scene, comm=comm)
        scene = plan.scene
        if rank0:
            print(plan.one_line(), file=sys.stderr)
    from fe_frog.postprocess import Worker

    # stationary states and plots in a second process, beside the run (rank 0)
    worker = Worker(scene, enabled=rank0)
    try:
        return _run_model(comm, scene, out, restart, progress, timings, plan, worker, t_start)
    finally:
        worker.close()


def _run_model(comm, scene, out, restart, progress, timings, plan, worker, t_start) -> dict:
    rank0 = comm.rank == 0
    v = scene.values
    # ---------------------------------------------------------------- set-up
    t0 = time.perf_counter()
    problem = make_model(comm, scene)
    t_setup = time.perf_counter() - t0
    meta = None
    keep_rows: list[str] = []
    restarted_from = None
    if restart is not None:
        meta = load_checkpoint(problem, Path(restart))
        restarted_from = str(restart)
        src_csv = Path(restart).parent / "timeseries.csv"
        if rank0 and src_csv.is_file():
            lines = src_csv.read_text().splitlines()[1:]
            keep_rows = lines[: meta["series_rows"]]
    if rank0:
        out.mkdir(parents=True, exist_ok=True)
    comm.barrier()
    scales = {**scene.params.scales(), "eps1": scene.groups["eps1"]}
    history = {k: [] for k in (*_HISTORY, "stick", "dt", "contact")}
    for line in keep_rows:
        vals = [float(x) for x in line.split(",")]
        for i, k in enumerate(_HISTORY):
            history[k].append(vals[i])
        history["stick"].append(vals[8] > 0.5)
        history["dt"].append(vals[9])
        history["contact"].append(vals[18] > 0.5 if len(vals) > 18 else True)
    status, message = "completed", ""
    t_solve = t_output = 0.0
    energy_max = defect_max = 0.0
    fields_on = getattr(problem, "want_fields", False)
    same_dir = restart is not None and Path(restart).parent.resolve() == out.resolve()
    with ExitStack() as stack, _sigint_flag() as sigint:
        series = stack.enter_context(
            SeriesWriter(
                out / "timeseries.csv",
                scales,
                every=v["series_dtau"],
                keep_rows=keep_rows,
                active=rank0,
            )
        )
        fields = None
        fields_name = "fields.xdmf"
        if fields_on:
            # Appending is valid only with the partition that wrote the mesh (same rank
            # count); otherwise the restart writes a new segment beside the old file.
            times = xdmf_times(out / fields_name) if same_dir and rank0 else []
            times = comm.bcast(times, root=0)
            append = bool(times) and meta is not None and meta.get("mpi_size") == comm.size
            if times and not append:
                fields_name = f"fields_from_tau_{problem.tau:g}.xdmf"
            from fe_frog.output import FieldWriter

            writer = getattr(problem, "field_writer", FieldWriter)  # the 2-D model has its own
            fields = stack.enter_context(writer(problem, out / fields_name, append=append))
            if not append or times[-1] < problem.tau - 1e-12:
                fields.write(problem.tau)
        if restart is None:
            info0 = problem.info(0.0, milestone=True)
            series.write(info0)
            for k in _HISTORY:
                history[k].append(getattr(info0, k))
            history["stick"].append(info0.stick)
            history["contact"].append(info0.contact)
            history["dt"].append(0.0)
            if v["checkpoint"]:  # τ = 0 is an output step: an interrupt always leaves one
                save_checkpoint(problem, out / "checkpoint.npz", series_rows=series.rows)
        show = sys.stdout.isatty() if progress is None else progress
        prog = Progress(v["tau_end"], enabled=show and rank0)
        stack.callback(prog.close)
        steps = problem.counters.steps
        t_loop = time.perf_counter()
        try:
            for info in problem.evolve():
                steps += 1
                series.write(info)
                for k in _HISTORY:
                    history[k].append(getattr(info, k))
                history["stick"].append(info.stick)
                history["contact"].append(info.contact)
                history["dt"].append(info.dt)
                energy_max = max(energy_max, abs(info.energy_residual))
                defect_max = max(defect_max, abs(info.energy_defect))
                if info.milestone:
                    t1 = time.perf_counter()
                    if fields is not None:
                        fields.write(info.tau)
                    if v["checkpoint"]:  # fsync'd at the end only (atomic at every one)
                        last = info.tau >= v["tau_end"] * (1.0 - 1e-12)
                        save_checkpoint(problem, out / "checkpoint.npz", series_rows=series.rows,
                                        durable=last)  # fmt: skip
                    t_output += time.perf_counter() - t1
                prog.update(info, steps)
                hit = sigint["hit"]
                if comm.size > 1:
                    hit = comm.allreduce(hit, op=MPI.LOR)
                if hit:
                    status, message = "interrupted", f"SIGINT at tau = {info.tau:.6g}"
                    break
        except RunStopped as exc:
            status, message = exc.status, str(exc)
        t_solve = time.perf_counter() - t_loop - t_output
    # ---------------------------------------------------------------- summary
    # a further Ctrl-C must not cost the summary of a run whose files are complete
    old_handler = signal.signal(signal.SIGINT, signal.SIG_IGN) if _is_main_thread() else None
    summary = None
    if rank0:
        arr = {k: np.asarray(history[k], dtype=float) for k in _HISTORY}
        stick = np.asarray(history["stick"], bool)
        in_contact = np.asarray(history["contact"], bool)
        diag = diagnose(
            arr["tau"], arr["zdot"], arr["p"], arr["theta_wall"],
            stick if problem.set_valued else None, eps0=scene.friction.eps0,
            contact=None if in_contact.all() else in_contact,
        )
        p = scene.params
        if diag.get("period"):
            diag["period_s"] = diag["period"] * p.t_star
        final = {k: float(arr[k][-1]) for k in ("tau", "z", "zdot", "p", "theta_wall")}
        final_si = {
            "t [s]": final["tau"] * p.t_star,
            "Z [m]": final["z"] * p.L,
            "V [m/s]": final["zdot"] * p.v_star,
            "P [Pa]": final["p"] * p.P_star,
            "T_wall [K]": final["theta_wall"] * p.T0,
        }
        c = problem.counters
        stepping_dt = _steps_taken(np.asarray(history["dt"], float), v, c.events)
        t_est = time.perf_counter()
        model_desc = problem.describe()
        est = _error_estimate(scene, model_desc, diag, final, arr, stick, problem, t_solve,
                              status)  # fmt: skip
        t_est = time.perf_counter() - t_est
        t_diag = time.perf_counter()
        stationary = worker.stationary()
        summary = {
            "schema_version": SCHEMA_VERSION,
            "status": status,
            "message": message,
            "provenance": provenance(comm),
            "scene_source": scene.source,
            "scene": scene.resolved(),
            "loads": scene.describe_loads(),
            "groups": scene.groups,
            "scales": {
                "t_star": p.t_star,
                "v_star": p.v_star,
                "P_star": p.P_star,
                "L": p.L,
                "T0": p.T0,
            },
            "scale_units": {"t_star": "s", "v_star": "m/s", "P_star": "Pa", "L": "m", "T0": "K"},
            "si_inputs": p.as_dict(),
            "si_units": {
                "E1": "Pa", "nu1": "-", "alpha1": "1/K", "lambda1": "W/(m K)",
                "a1": "m^2/s", "L": "m", "T0": "K", "m": "kg/m^2", "F_star": "Pa",
                "alpha_T": "W/(m^2 K)",
            },
            "friction": scene.friction.describe(),
            "model": model_desc,
            "planner": plan.report() if plan is not None else None,
            "final_state": final,
            "final_state_si": final_si,
            "diagnostics": diag,
            "stationary": stationary,
            "stepping": {
                "scheme": v["scheme"],
                "adaptive": v["adaptive"],
                "steps": c.steps,
                "rejected": c.rejected,
                "events": c.events,
                "event_trials": c.event_trials,
                "stick_to_slip": c.stick_to_slip,
                "slip_to_stick": c.slip_to_stick,
                "contact_loss": c.contact_loss,
                "contact_closure": c.contact_closure,
                "operators_built": problem.operators_built(),
                "monotone_fallbacks": c.extra.get("monotone_fallbacks", 0),
                "coupling_iterations": c.extra.get("coupling_iterations", 0),
                **({"exchange_iterations": c.extra["exchange_iterations"]}
                   if "exchange_iterations" in c.extra else {}),
                "newton_iterations": problem.body.newton_iterations,
                **stepping_dt,
            },
            "error_estimate": est,
            "energy_balance": {
                "max_relative_residual": energy_max,
                "meaning": SERIES_UNITS["energy_residual"],
                "model_energy_defect": defect_max,
                "model_energy_defect_meaning": (
                    "a model error, not a discrete one: the heat of the modal model's static "
                    "correction, 2 R_p (q - q(0)), which follows the flux q instantly and which "
                    "no flux brought in (0 for the FE and lumped models); relative as the residual"
                ),
                # the wall ledger of the thermal-contact options (docs/thermal-contact.md)
                **({"walls": problem.walls_balance()}
                   if getattr(problem, "walls", None) is not None else {}),
            },
            "timing": {
                **(timings or {}),
                "setup_s": t_setup,
                "solve_s": t_solve,
                "output_s": t_output,
                "stability_s": time.perf_counter() - t_diag,
                "error_estimate_s": t_est,
                "wall_s": time.perf_counter() - t_start,
            },
            "restarted_from": restarted_from,
            "series_units": SERIES_UNITS,
            "files": {
                "timeseries": "timeseries.csv",
                "fields": fields_name if fields_on else None,
                "checkpoint": "checkpoint.npz" if v["checkpoint"] else None,
            },
        }
        from fe_frog.validity import run_warnings

        summary["warnings"] = run_warnings(scene, model_desc, diag, summary["stepping"], est,
                                           summary["planner"])  # fmt: skip
        for w in summary["warnings"]:
            print(w, file=sys.stderr)
        if meta is not None and not meta.get("exact_dofs", True):
            summary["restart_note"] = "checkpoint mesh differs: theta was interpolated"
        if v["plots"]:
            t1 = time.perf_counter()
            series_dict = {k: arr[k] for k in _HISTORY}
            series_dict["stick"] = stick.astype(float)
            series_dict["contact"] = in_contact.astype(float)
            if getattr(problem, "field_writer", None) is None:
                plots = [out / name for name in worker.plots(out, series_dict, summary)]
            else:  # the 2-D model draws its own profiles.png; fields.png is a 1-D plot
                from fe_frog.plotting import plot_phase, plot_timeseries, title_of

                plots = [plot_timeseries(series_dict, summary, out / "timeseries.png"),
                         plot_phase(series_dict, summary, out / "phase.png")]  # fmt: skip
                plots += [out / "profiles.png"] if (out / "profiles.png").is_file() else []
                h5 = Path(fields_name).with_suffix(".h5").name if fields_on else None
                if h5 is not None and (out / h5).is_file():
                    from fe_frog.plate2d.render import render_fields

                    render_fields = getattr(problem, "render_fields", render_fields)  # 3-D: own
                    tau_pmax = float(arr["tau"][int(np.argmax(arr["p"]))])  # near the peak
                    png = render_fields(out, h5=h5, tau=tau_pmax, title=title_of(summary))
                    plots += [png] if png is not None else []  # 3-D: optional, None on failure
            summary["files"]["plots"] = [q.name for q in plots]
            summary["timing"]["plots_s"] = time.perf_counter() - t1
        summary["timing"]["postprocess"] = worker.where
        summary["timing"]["wall_s"] = time.perf_counter() - t_start
        write_json(out / "summary.json", summary)
    summary = comm.bcast(summary, root=0)
    problem.destroy()
    if old_handler is not None:
        signal.signal(signal.SIGINT, old_handler)
    return summary


def _steps_taken(dts: np.ndarray, v: dict, events: int) -> dict:
    """The steps actually taken: smallest and largest, and how many a fixed step shortened.

    The last step (to tau_end) does not count as shortened, nor do the two steps a
    located event shortens (the step it ends, and the step that lands on the next output
    time again): only the steps a fixed dt that does not divide output_dtau cuts do.
    """
    taken = dts[dts > 0.0]
    if taken.size == 0:
        return {"dt_min_taken": None, "dt_max_taken": None, "dt_shortened": 0}
    short = 0
    if not v["adaptive"]:
        short = max(int(np.count_nonzero(taken[:-1] < v["dt"] * (1.0 - 1e-9))) - 2 * events, 0)
    return {"dt_min_taken": float(taken.min()), "dt_max_taken": float(taken.max()),
            "dt_shortened": short}  # fmt: skip


def _error_estimate(scene, model_desc, diag, final, arr, stick, problem, solve_s, status):
    """The summary's ``error_estimate`` (:mod:`fe_frog.error_estimate`), or why there is none."""
    from fe_frog import error_estimate as ee

    if not scene["error_estimate"]:
        return ee.unavailable("error_estimate = false")
    if status != "completed":
        return ee.unavailable(f"the run did not complete ({status})")
    if model_desc.get("name", scene["model"]) not in ("fe", "modal", "lumped"):
        return ee.unavailable(
            f"model = {scene['model']!r} has no companion model (the estimator covers the "
            "1-D models fe, modal and lumped)", warn=True,
        )
    eps0 = scene.friction.eps0
    flags = stick if problem.set_valued else None
    q = ee.quantities_of(diag, final)
    events = ee.events_per_cycle(arr["tau"], arr["zdot"], flags, diag, eps0)
    return ee.estimate_errors(
        scene, q, regime=diag.get("regime"), events=events,
        dt_fixed=None if scene["adaptive"] else scene["dt"], solve_s=solve_s,
        modes=scene["modes"] if scene["model"] == "modal" else None,
    )  # fmt: skip


#: Keys a restart may not change besides the checkpoint's ``discretization``: the body
#: mode and the step history in a checkpoint belong to them (a fixed-step run keeps the
#: checkpoint's step, so a new ``dt`` would be silently ignored).
_RESTART_FIXED = ("friction", "drive", "coupling", "adaptive", "contact")
_RESTART_FIXED_STEP = {False: ("dt",), True: ("rtol", "atol", "dt_max")}


def check_restart_scene(scene: Scene, checkpoint: Path) -> None:
    """Raise when a restart would silently change the discretization or the model."""
    from fe_frog.scene import SPEC

    try:
        meta = read_checkpoint(checkpoint)
        ck_scene = meta.get("scene", {})
        fixed = {**meta["discretization"]}
    except ParameterError:
        raise
    except Exception as exc:  # a damaged file: zip, JSON or key errors
        raise ParameterError(f"restart: cannot read checkpoint {checkpoint}: {exc}") from None
    adaptive = bool(ck_scene.get("adaptive", SPEC["adaptive"].default))
    for k in (*_RESTART_FIXED, *_RESTART_FIXED_STEP[adaptive]):
        fixed[k] = ck_scene.get(k, SPEC[k].default)
    for k, val in fixed.items():
        if scene[k] != val:
            raise ParameterError(
                f"restart changes {k} from {val!r} to {scene[k]!r}; "
                "continue with the checkpoint's discretization"
            )
