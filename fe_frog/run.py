"""Run a scene: the model's time loop feeding the writers, with restart and SIGINT.

The output directory receives ``timeseries.csv``, ``fields.xdmf``/``.h5``,
``summary.json``, ``checkpoint.npz`` and PNG plots. Rank 0 writes the small files.
A SIGINT stops every rank at the same step (the ranks agree on the flag), flushes the
files, writes the summary with ``status = "interrupted"`` and leaves the checkpoint of
the last output time; ``fe-frog run --restart DIR/checkpoint.npz`` continues it.
"""

from __future__ import annotations

import csv
import math
import signal
import sys
import time
from contextlib import ExitStack, contextmanager
from pathlib import Path

from mpi4py import MPI

import numpy as np

from fe_frog.analysis.diagnostics import diagnose
from fe_frog.config.scene import Scene
from fe_frog.engine.checkpoint import Checkpoints, check_restart_scene, load_checkpoint
from fe_frog.engine.coupler import RunStopped
from fe_frog.output.provenance import provenance
from fe_frog.output.series import SCHEMA_VERSION, SERIES_UNITS, SeriesWriter, write_json, xdmf_times

__all__ = ["Progress", "check_restart_scene", "make_model", "provenance", "run_scene"]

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


def lift_off_samples(comm, plate, layer, *, samples: int = 0, refine=None,
                     compare=None) -> dict:  # fmt: skip
    """The planner's lift-off hook (:func:`fe_frog.models.plate2d.liftoff.layer_samples`).

    Imported only when a plate scene asks for it (DOLFINx).
    """
    from fe_frog.models.plate2d.liftoff import layer_samples

    return layer_samples(comm, plate, layer, samples=samples, refine=refine, compare=compare)


def make_model(comm: MPI.Comm, scene: Scene, *, setups=None):
    """The model the scene asks for (``model`` key; ``auto`` is planned first).

    ``fe`` imports DOLFINx; ``modal`` and ``lumped`` (:mod:`fe_frog.models`) do not.
    ``setups``: the FE set-ups runs of many scenes share (:func:`fe_frog.models.make_coupler`).
    """
    from fe_frog.models import make_coupler

    if scene["model"] == "auto":  # a plate scene may be planned to a plate model
        from fe_frog.analysis.planner import plan_scene

        scene = plan_scene(scene, comm=comm, lift_off=lift_off_samples).scene
    if scene["model"] == "plate2d":  # the 2-D cross-section (DOLFINx + gmsh)
        from fe_frog.models.plate2d.model import FrogSlider2D

        return FrogSlider2D(comm, scene)
    if scene["model"] == "plate3d":  # the 3-D box (docs/plate3d.md)
        from fe_frog.models.plate3d.model import FrogSlider3D

        return FrogSlider3D(comm, scene)
    return make_coupler(comm, scene, setups=setups)


def run_scene(
    comm: MPI.Comm,
    scene: Scene,
    out_dir: str | Path,
    *,
    restart: str | Path | None = None,
    progress: bool | None = None,
    timings: dict | None = None,
    worker=None,
) -> dict:
    """Run ``scene`` and write its outputs to ``out_dir``; returns the summary (all ranks).

    Args:
        comm: communicator.
        scene: validated scene.
        out_dir: output directory (created).
        restart: checkpoint to continue from.
        progress: show a progress bar (default: when stdout is a terminal).
        timings: times measured by the caller (e.g. imports), merged into the summary.
        worker: a post-processing worker the caller started already
            (:func:`fe_frog.postprocess.fork_early`), or None: the run starts one.

    Under MPI an unexpected exception on one rank aborts the job (:mod:`fe_frog.engine.parallel`)
    rather than leaving the other ranks waiting; a ParameterError or a RunStopped
    diagnosis is raised on every rank and propagates.
    """
    from fe_frog.engine.parallel import abort_on_error

    with abort_on_error(comm, collective=(RunStopped,)):
        return _run_scene(comm, scene, out_dir, restart=restart, progress=progress,
                          timings=timings, early=worker)  # fmt: skip


def _run_scene(comm, scene, out_dir, *, restart, progress, timings, early) -> dict:
    t_start = time.perf_counter()
    out = Path(out_dir)
    rank0 = comm.rank == 0
    plan = None
    if scene["model"] == "auto":  # the planner picks model and discretization
        from fe_frog.analysis.planner import plan_scene

        plan = plan_scene(scene, comm=comm, lift_off=lift_off_samples)
        scene = plan.scene
        if rank0:
            print(plan.one_line(), file=sys.stderr)
    from fe_frog.postprocess import Worker

    # stationary states and plots in a second process, beside the run (rank 0)
    # the error estimate's companions depend on the scene alone: the worker runs them ahead
    ahead = bool(scene["error_estimate"]) and scene["model"] in ("fe", "modal", "lumped")
    worker = Worker(scene, enabled=rank0, companions=ahead, early=early)
    try:
        return _run_model(comm, scene, out, restart, progress, timings, plan, worker, t_start)
    finally:
        worker.close()


class _History:
    """The run's series in memory (rank 0), for the diagnostics, the estimate and the plots."""

    KEYS = (*_HISTORY, "stick", "dt", "contact")

    def __init__(self):
        self.cols: dict[str, list] = {k: [] for k in self.KEYS}
        self.energy_max = 0.0
        self.defect_max = 0.0

    def add(self, info, dt: float) -> None:
        """Append one row (a :class:`~fe_frog.engine.state.StepInfo`) taken with step dt."""
        for k in _HISTORY:
            self.cols[k].append(getattr(info, k))
        self.cols["stick"].append(info.stick)
        self.cols["contact"].append(info.contact)
        self.cols["dt"].append(dt)

    def add_step(self, info) -> None:
        """Append a step's row and track the largest energy residual and model defect."""
        self.add(info, info.dt)
        self.energy_max = max(self.energy_max, abs(info.energy_residual))
        self.defect_max = max(self.defect_max, abs(info.energy_defect))

    def replay(self, header: list[str], lines: list[str]) -> None:
        """Append the rows of an earlier ``timeseries.csv``, read by column name.

        Files written before the unilateral contact have no ``contact`` column: their
        rows are in contact.
        """
        col = {name: i for i, name in enumerate(header)}
        for row in csv.reader(lines):
            vals = [float(x) for x in row]
            for k in _HISTORY:
                self.cols[k].append(vals[col[k]])
            self.cols["stick"].append(vals[col["stick"]] > 0.5)
            self.cols["dt"].append(vals[col["dt"]])
            self.cols["contact"].append(vals[col["contact"]] > 0.5 if "contact" in col else True)

    def arrays(self) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
        """The series as arrays: (the _HISTORY columns, stick, contact, dt)."""
        arr = {k: np.asarray(self.cols[k], dtype=float) for k in _HISTORY}
        stick = np.asarray(self.cols["stick"], bool)
        contact = np.asarray(self.cols["contact"], bool)
        return arr, stick, contact, np.asarray(self.cols["dt"], float)


def _restart_rows(restart, meta: dict, rank0: bool) -> tuple[list[str], list[str]]:
    """The header and the rows of the restarted run's series up to its checkpoint (rank 0)."""
    src_csv = Path(restart).parent / "timeseries.csv"
    if not (rank0 and src_csv.is_file()):
        return [], []
    lines = src_csv.read_text().splitlines()
    header = next(csv.reader(lines[:1]), [])
    return header, lines[1:][: meta["series_rows"]]


def _open_fields(stack, problem, out: Path, meta, same_dir: bool, comm):
    """The field writer of the run (or None) and the name of its XDMF file.

    Appending to an existing file is valid only with the partition that wrote its mesh (the
    same rank count); otherwise a restart writes a new segment beside the old file.
    """
    fields_name = "fields.xdmf"
    if not getattr(problem, "want_fields", False):
        return None, fields_name
    times = xdmf_times(out / fields_name) if same_dir and comm.rank == 0 else []
    times = comm.bcast(times, root=0)
    append = bool(times) and meta is not None and meta.get("mpi_size") == comm.size
    if times and not append:
        fields_name = f"fields_from_tau_{problem.tau:g}.xdmf"
    from fe_frog.output.fields import FieldWriter

    writer = getattr(problem, "field_writer", FieldWriter)  # the 2-D model has its own
    fields = stack.enter_context(writer(problem, out / fields_name, append=append))
    if not append or times[-1] < problem.tau - 1e-12:
        fields.write(problem.tau)
    return fields, fields_name


def _march(comm, problem, v, series, history, fields, ckpt, prog, sigint):
    """The time loop: each step to the series, fields and checkpoint at the milestones.

    Returns (status, message, the wall and the CPU time spent writing fields and
    checkpoints [s]).
    """
    status, message, t_output, c_output = "completed", "", 0.0, 0.0
    steps = problem.counters.steps
    try:
        for info in problem.evolve():
            steps += 1
            series.write(info)
            history.add_step(info)
            if info.milestone:
                t1, c1 = time.perf_counter(), time.process_time()
                if fields is not None:
                    fields.write(info.tau)
                if ckpt is not None:  # written every 0.5 s, and fsync'd, at the end
                    last = info.tau >= v["tau_end"] * (1.0 - 1e-12)
                    ckpt.save(problem, series_rows=series.rows, last=last)
                t_output += time.perf_counter() - t1
                c_output += time.process_time() - c1
            prog.update(info, steps)
            hit = sigint["hit"]
            if comm.size > 1:
                hit = comm.allreduce(hit, op=MPI.LOR)
            if hit:
                status, message = "interrupted", f"SIGINT at tau = {info.tau:.6g}"
                break
    except RunStopped as exc:
        status, message = exc.status, str(exc)
    return status, message, t_output, c_output


def _run_model(comm, scene, out, restart, progress, timings, plan, worker, t_start) -> dict:
    rank0 = comm.rank == 0
    v = scene.values
    t0 = time.perf_counter()
    problem = make_model(comm, scene)
    t_setup = time.perf_counter() - t0
    meta, header, keep_rows = None, [], []
    if restart is not None:
        meta = load_checkpoint(problem, Path(restart))
        header, keep_rows = _restart_rows(restart, meta, rank0)
    if rank0:
        out.mkdir(parents=True, exist_ok=True)
    comm.barrier()
    history = _History()
    history.replay(header, keep_rows)
    same_dir = restart is not None and Path(restart).parent.resolve() == out.resolve()
    scales = {**scene.params.scales(), "eps1": scene.groups["eps1"]}
    with ExitStack() as stack, _sigint_flag() as sigint:
        series = stack.enter_context(SeriesWriter(
            out / "timeseries.csv", scales, every=v["series_dtau"], keep_rows=keep_rows,
            active=rank0,
        ))  # fmt: skip
        fields, fields_name = _open_fields(stack, problem, out, meta, same_dir, comm)
        ckpt = Checkpoints(out / "checkpoint.npz") if v["checkpoint"] else None
        if ckpt is not None:  # the pending one is written however the loop ends
            stack.callback(ckpt.close)
        if restart is None:
            info0 = problem.info(0.0, milestone=True)
            series.write(info0)
            history.add(info0, 0.0)
            if ckpt is not None:  # τ = 0 is an output step: an interrupt always leaves one
                ckpt.save(problem, series_rows=series.rows)
        show = sys.stdout.isatty() if progress is None else progress
        prog = Progress(v["tau_end"], enabled=show and rank0)
        stack.callback(prog.close)
        t_loop, c_loop = time.perf_counter(), time.process_time()
        status, message, t_output, c_output = _march(comm, problem, v, series, history,
                                                     fields, ckpt, prog, sigint)  # fmt: skip
        t_solve = time.perf_counter() - t_loop - t_output
        c_solve = time.process_time() - c_loop - c_output
    # a further Ctrl-C must not cost the summary of a run whose files are complete
    old_handler = signal.signal(signal.SIGINT, signal.SIG_IGN) if _is_main_thread() else None
    summary = None
    if rank0:
        run = {
            "status": status, "message": message, "restart": restart, "meta": meta,
            "fields_name": fields_name if fields is not None else None,
            "timing": {**(timings or {}), "setup_s": t_setup, "solve_s": t_solve,
                       "output_s": t_output, "solve_cpu_s": c_solve},
        }  # fmt: skip
        summary = _summary(comm, scene, problem, plan, worker, history, run, t_start)
        if v["plots"]:
            t1 = time.perf_counter()
            kept = fields.theta_history() if hasattr(fields, "theta_history") else None
            summary["files"]["plots"] = [q.name for q in _plots(problem, worker, out, history,
                                                                 summary, kept)]  # fmt: skip
            summary["timing"]["plots_s"] = time.perf_counter() - t1
        summary["timing"]["postprocess"] = worker.where
        summary["timing"]["wall_s"] = time.perf_counter() - t_start
        write_json(out / "summary.json", summary)
    summary = comm.bcast(summary, root=0)
    problem.destroy()
    if old_handler is not None:
        signal.signal(signal.SIGINT, old_handler)
    return summary


def _summary(comm, scene, problem, plan, worker, history, run: dict, t_start: float) -> dict:
    """The run's ``summary.json`` (rank 0), its warnings printed on stderr."""
    v = scene.values
    arr, stick, in_contact, dts = history.arrays()
    diag = diagnose(
        arr["tau"], arr["zdot"], arr["p"], arr["theta_wall"],
        stick if problem.set_valued else None, eps0=scene.friction.eps0,
        contact=None if in_contact.all() else in_contact,
    )  # fmt: skip
    p = scene.params
    if diag.get("period"):
        diag["period_s"] = diag["period"] * p.t_star
    final = {k: float(arr[k][-1]) for k in ("tau", "z", "zdot", "p", "theta_wall")}
    c = problem.counters
    model_desc = problem.describe()
    t_solve = run["timing"]["solve_s"]
    t_est, c_est = time.perf_counter(), time.process_time()
    est = _error_estimate(scene, model_desc, diag, final, arr, stick, problem, t_solve,
                          run["status"], worker)  # fmt: skip
    t_est, c_est = time.perf_counter() - t_est, time.process_time() - c_est
    if "seconds" in est:  # one definition: all the estimate's time over the solve's
        est["seconds"] = t_est
        est["cost_fraction"] = t_est / t_solve if t_solve > 0.0 else None
    t_diag = time.perf_counter()
    stationary = worker.stationary()
    summary = {
        "schema_version": SCHEMA_VERSION,
        "status": run["status"],
        "message": run["message"],
        "provenance": provenance(comm),
        "scene_source": scene.source,
        "scene": scene.resolved(),
        "loads": scene.describe_loads(),
        "groups": scene.groups,
        "scales": {"t_star": p.t_star, "v_star": p.v_star, "P_star": p.P_star, "L": p.L,
                   "T0": p.T0},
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
        "final_state_si": {
            "t [s]": final["tau"] * p.t_star,
            "Z [m]": final["z"] * p.L,
            "V [m/s]": final["zdot"] * p.v_star,
            "P [Pa]": final["p"] * p.P_star,
            "T_wall [K]": final["theta_wall"] * p.T0,
        },
        "diagnostics": diag,
        "stationary": stationary,
        "stepping": {**_stepping_counts(v, problem, c), **_steps_taken(dts, v, c.events)},
        "error_estimate": est,
        "energy_balance": _energy_balance(problem, history),
        "timing": {
            **run["timing"],
            "stability_s": time.perf_counter() - t_diag,
            "error_estimate_s": t_est,
            "error_estimate_cpu_s": c_est,
            "wall_s": time.perf_counter() - t_start,
        },
        "restarted_from": str(run["restart"]) if run["restart"] is not None else None,
        "series_units": SERIES_UNITS,
        "files": {
            "timeseries": "timeseries.csv",
            "fields": run["fields_name"],
            "checkpoint": "checkpoint.npz" if v["checkpoint"] else None,
        },
    }
    from fe_frog.analysis.validity import run_warnings

    summary["warnings"] = run_warnings(scene, model_desc, diag, summary["stepping"], est,
                                       summary["planner"])  # fmt: skip
    for w in summary["warnings"]:
        print(w, file=sys.stderr)
    meta = run["meta"]
    if meta is not None and not meta.get("exact_dofs", True):
        summary["restart_note"] = "checkpoint mesh differs: theta was interpolated"
    return summary


def _stepping_counts(v: dict, problem, c) -> dict:
    """The summary's ``stepping`` counters: steps, rejections, events, iterations."""
    return {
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
        # the compiled loop: steps it handed to the Python engine (models/compiled.py)
        **({"handed_over": problem.handed_over} if hasattr(problem, "handed_over") else {}),
    }  # fmt: skip


def _energy_balance(problem, history: _History) -> dict:
    """The summary's ``energy_balance``: the discrete residual and the model's energy defect."""
    return {
        "max_relative_residual": history.energy_max,
        "meaning": SERIES_UNITS["energy_residual"],
        "model_energy_defect": history.defect_max,
        "model_energy_defect_meaning": (
            "a model error, not a discrete one: the heat of the modal model's static "
            "correction, 2 R_p (q - q(0)), which follows the flux q instantly and which "
            "no flux brought in (0 for the FE and lumped models); relative as the residual"
        ),
        # the wall ledger of the thermal-contact options (docs/thermal-contact.md)
        **({"walls": problem.walls_balance()}
           if getattr(problem, "walls", None) is not None else {}),
    }  # fmt: skip


def _plots(problem, worker, out: Path, history: _History, summary: dict,
           fields=None) -> list[Path]:  # fmt: skip
    """The run's PNG figures (rank 0): drawn by the worker, or by the plate model itself.

    ``fields``: θ(x, τ) the 1-D field writer kept (``FieldWriter.theta_history``), or None.
    """
    arr, stick, in_contact, _ = history.arrays()
    series = {k: arr[k] for k in _HISTORY}
    series["stick"] = stick.astype(float)
    series["contact"] = in_contact.astype(float)
    if getattr(problem, "field_writer", None) is None:
        return [out / name for name in worker.plots(out, series, summary, fields=fields)]
    # the 2-D model draws its own profiles.png; fields.png is a 1-D plot
    from fe_frog.output.plotting import plot_phase, plot_timeseries, title_of

    plots = [plot_timeseries(series, summary, out / "timeseries.png"),
             plot_phase(series, summary, out / "phase.png")]  # fmt: skip
    plots += [out / "profiles.png"] if (out / "profiles.png").is_file() else []
    fields_name = summary["files"]["fields"]
    h5 = Path(fields_name).with_suffix(".h5").name if fields_name else None
    if h5 is not None and (out / h5).is_file():
        from fe_frog.models.plate2d.render import render_fields

        render_fields = getattr(problem, "render_fields", render_fields)  # 3-D: its own
        tau_pmax = float(arr["tau"][int(np.argmax(arr["p"]))])  # near the peak
        png = render_fields(out, h5=h5, tau=tau_pmax, title=title_of(summary))
        plots += [png] if png is not None else []  # 3-D: optional, None on failure
    return plots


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


def _error_estimate(scene, model_desc, diag, final, arr, stick, problem, solve_s, status,
                    worker):  # fmt: skip
    """The summary's ``error_estimate`` (:mod:`fe_frog.analysis.error_estimate`), or why not."""
    from fe_frog.analysis import error_estimate as ee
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
        companions=worker.companions(),
    )  # fmt: skip
