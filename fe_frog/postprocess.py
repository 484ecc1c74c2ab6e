"""The run's post-processing in a second process: companions, stationary states, plots.

The error estimate's companion runs (:func:`fe_frog.analysis.error_estimate.run_companions`)
depend on the scene alone; the stationary analysis of section 5 and the plots need
modules the run itself does not (Pillow's fonts, or Matplotlib with ``output.plotter =
"matplotlib"``). ``fe-frog run`` therefore forks this worker first thing, before it loads
its scene or imports MPI (:func:`fork_early`; rank 0 only, by the launcher's
environment): the worker imports what the companions need (:func:`_preload`) while the
run loads and plans its scene, then runs the companions and the stationary states, each
in a forked child of its own (:func:`_fork`), and warms up the scene's plotter; when the
run ends it draws the PNGs from the run's series, each but the last in a forked child
(the run waits then, so a core is free). The machine has two cores, so the work
overlaps. Where no early fork is possible (``run_scene`` called from Python, a process
with threads or MPI already up) :class:`Worker` starts ``python -m fe_frog.postprocess``
instead: the same loop (:func:`_serve`), the same replies. Forking needs a
single-threaded process: the worker stays one, as it imports no MPI (the companions run
on :class:`~fe_frog.core.selfcomm.SelfComm`). Every process of it dies with its parent
(:func:`fe_frog.output.forking.die_with_parent`): a killed run leaves nothing computing.

The protocol is JSON lines over the worker's stdin and stdout; each reply names its kind:

* ``{"scene": ..., "source": ..., "companions": bool}`` →
  ``{"kind": "companions", "companions": [[key, result], ...]}`` (when asked), then
  ``{"kind": "stationary", "stationary": [...] | null}``
* ``{"plot": {"dir": ..., "series": path.npz, "summary": {...}}}`` →
  ``{"kind": "plots", "plots": [names]}``

(each with ``"seconds"``, or ``"error"`` instead of the result).

Anything that goes wrong in the worker (it cannot start, dies, answers with an error)
makes the run do the same work in its own process, so the files are the same either
way; ``summary.json`` says where it ran (``timing.postprocess``). No DOLFINx, no MPI:
the worker is started without the MPI launcher's environment.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["Worker", "plot_series", "stationary_states"]


def stationary_states(scene) -> list[dict] | None:
    """Section-5 stationary states of ``scene`` with their verdicts (None if unavailable)."""
    from fe_frog.physics.walls import walls_active

    if walls_active(scene.values):  # section 5 is the paper's walls' (docs/thermal-contact.md)
        return None
    try:
        from fe_frog.analysis import stability
    except ImportError:
        return None
    g = scene.groups
    try:
        states = stability.stationary_solutions(
            scene.friction, m0=g["m0"], Bi=g["Bi"], gamma=g["gamma"]
        )
    except Exception:
        return None
    out = []
    for s in states:
        try:
            st = stability.analyse_state(s, eps1=g["eps1"], Bi=g["Bi"])
            verdict = "stable" if st.stable else "unstable"
        except Exception:
            verdict = "unknown"
        out.append({"v_st": s.v_st, "p_st": s.p_st, "verdict": verdict,
                    "in_contact": s.in_contact})  # fmt: skip
    return out


def plot_series(run_dir: Path, series_npz: Path, summary: dict) -> list[str]:
    """The 1-D PNGs of a run directory from a series file; returns their names."""
    import numpy as np

    from fe_frog.output.plotting import plot_run

    with np.load(series_npz) as d:
        series = {k: d[k] for k in d.files}
    fields = tuple(series.pop(k, None) for k in FIELDS_KEYS)
    fields = None if fields[0] is None else fields
    return [p.name for p in plot_run(Path(run_dir), series, summary, fork=True, fields=fields)]


#: the keys of θ(x, τ) (times, x, θ) in a plot request's series file
FIELDS_KEYS = ("_fields_times", "_fields_x", "_fields_theta")


def _plots_reply(p: dict) -> dict:
    """The PNGs of a plot request, and whether a forked child drew one of them."""
    from fe_frog.output.forking import can_fork

    forked = can_fork()
    return {"plots": plot_series(Path(p["dir"]), Path(p["series"]), p["summary"]),
            "forked": forked}  # fmt: skip


def _warm_up(plotter: str | None = None) -> None:
    """Ready the plotter before the series comes.

    "matplotlib": import it (fonts loaded by a first text layout); "pillow" (the default,
    also for None): load its fonts, and import no Matplotlib. No h5py: the run sends the
    fields figure's θ(x, τ) with the series (it reads ``fields.h5`` only when the run
    could not keep it: a restart appended to the file).
    """
    try:
        if plotter == "matplotlib":
            from fe_frog.output.plotting import new_figure

            fig = new_figure(figsize=(1, 1))
            fig.text(0.5, 0.5, "θ ż")
            fig.canvas.draw()
        else:
            from fe_frog.output.plotting_pil import warm_up

            warm_up()
    except Exception:  # the real plot will raise it again, in the run
        pass


def _reply(kind: str, work) -> None:
    """Do ``work()`` (a dict) and write its reply line, or the error it raised."""
    t0 = time.perf_counter()
    try:
        reply = work()
    except Exception as exc:
        reply = {"error": f"{type(exc).__name__}: {exc}"}
    reply.update(kind=kind, seconds=time.perf_counter() - t0)
    sys.stdout.write(json.dumps(reply) + "\n")
    sys.stdout.flush()


def _companions(scene) -> dict:
    from fe_frog.analysis.error_estimate import run_companions

    return {"companions": [[k, c] for k, c in run_companions(scene).items()]}


def _scene_replies(req: dict, Scene, warm_up) -> None:
    """The replies to a scene: its companions (when asked) and its stationary states.

    Each runs in a forked child of its own (:func:`_fork`) while this process calls
    ``warm_up(plotter)`` (:func:`_warm_up`); then the replies are written, companions first.
    """
    try:
        scene = Scene.from_dict(req["scene"], source=req.get("source", "worker"))
    except Exception as exc:
        error = {"error": f"{type(exc).__name__}: {exc}"}
        kinds = ("companions", "stationary") if req.get("companions") else ("stationary",)
        for kind in kinds:
            _reply(kind, lambda: dict(error))
        warm_up(None)
        return
    jobs = [("companions", lambda: _companions(scene))] if req.get("companions") else []
    jobs.append(("stationary", lambda: {"stationary": stationary_states(scene)}))
    pending = [(kind, work, _fork(work)) for kind, work in jobs]
    warm_up(scene["plotter"])
    for kind, work, child in pending:
        _reply(kind, lambda work=work, child=child: _collect(child, work))


def _fork(work) -> tuple[int, int] | None:
    """Start ``work()`` (a dict for a reply) in a forked child: (pid, pipe), or None.

    The companions initialize MPI (their models run on COMM_SELF), whose library starts a
    thread, and the stationary states import SciPy: in children, this process stays
    single-threaded and lean, and may fork again for the plots
    (:func:`fe_frog.output.plotting.plot_run`). Called before the plotter's warm-up, so
    the children start at once (:mod:`fe_frog.output.forking` imports nothing heavy).
    None: no fork here (:func:`_collect` then runs ``work`` itself).
    """
    import fe_frog.output.forking as forking

    if not forking.can_fork():
        return None
    r, w = os.pipe()

    def child() -> int:  # the reply as JSON into the pipe
        os.close(r)
        with os.fdopen(w, "w") as out:
            json.dump(work(), out)
        return 0

    pid = forking.start(child)
    os.close(w)
    return pid, r


def _collect(child: tuple[int, int] | None, work) -> dict:
    """The forked child's reply (:func:`_fork`); ``work()`` here if there is none or it failed."""
    if child is None:
        return work()
    import fe_frog.output.forking as forking

    pid, r = child
    with os.fdopen(r) as f:
        text = f.read()
    return json.loads(text) if forking.exit_code(pid) == 0 else work()


#: the worker's niceness: the run's own process is the critical path (its solve and output;
#: the worker's replies are needed only after them), so on a machine with as many cores as
#: runnable processes the worker and its forked children take what the run leaves
NICE = 5


def _serve(inp=None, out=None, *, preload: bool = False) -> int:
    """The worker's loop: requests from ``inp``, replies to ``out`` (default: stdin, stdout).

    ``preload``: import what the first request needs before reading it (:func:`_preload`).
    """
    if out is not None:
        sys.stdout = out
    try:
        os.nice(int(os.environ.get("FE_FROG_WORKER_NICE", NICE)))
    except (OSError, ValueError):
        pass
    if preload:
        _preload()
    from fe_frog.config.scene import Scene

    warmed = []

    def warm_up(plotter) -> None:  # once per worker
        if not warmed:
            _warm_up(plotter)
            warmed.append(True)

    for line in inp if inp is not None else sys.stdin:
        req = json.loads(line)
        if "scene" in req:
            _scene_replies(req, Scene, warm_up)
        elif "plot" in req:
            p = req["plot"]
            _reply("plots", lambda p=p: _plots_reply(p))
        else:
            _reply("error", lambda req=req: {"error": f"unknown request {sorted(req)}"})
    return 0


#: the variables by which MPI launchers tell a process its rank (MPICH/Hydra and PMI-2,
#: PMIx, Open MPI, MVAPICH, Slurm)
RANK_VARIABLES = ("PMI_RANK", "PMIX_RANK", "OMPI_COMM_WORLD_RANK", "MV2_COMM_WORLD_RANK",
                  "SLURM_PROCID")  # fmt: skip
#: the prefixes of the launchers' variables, which a worker must not see
LAUNCHER_PREFIXES = ("PMI_", "PMIX_", "HYDRA", "OMPI_")


def _rank_zero_by_environment() -> bool:
    """Whether the launcher's environment makes this process rank 0 (no launcher: yes)."""
    for name in RANK_VARIABLES:
        if name in os.environ:
            return os.environ[name].strip() == "0"
    return True


def _worker_environment(env: dict) -> dict:
    """``env`` without the MPI launcher's variables, one thread for BLAS and OpenMP."""
    env = {k: v for k, v in env.items() if not k.startswith(LAUNCHER_PREFIXES)}
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    return env


class _Forked:
    """The handle of a worker forked from this process (the parts of ``Popen`` Worker uses)."""

    def __init__(self, pid: int, stdin, stdout) -> None:
        self.pid, self.stdin, self.stdout = pid, stdin, stdout
        self.returncode = None

    def poll(self):
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        end = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if end is not None and time.monotonic() > end:
                raise subprocess.TimeoutExpired("fe_frog worker", timeout)
            time.sleep(0.001)
        return self.returncode

    def kill(self) -> None:
        import signal

        if self.poll() is None:
            os.kill(self.pid, signal.SIGKILL)


def _preload() -> None:
    """What the first request will need (the companions' modal model, the stationary states).

    Imported while the run imports and plans, on the other core; the jobs forked for the
    scene then start with it in memory.
    """
    try:
        import fe_frog.analysis.error_estimate
        import fe_frog.analysis.stability
        import fe_frog.config.scene
        import fe_frog.models  # noqa: F401
    except Exception:  # the request will raise it again, and the run falls back
        pass


def fork_early():
    """The worker as a fork of this process, started before the run imports MPI; or None.

    ``fe-frog run`` calls this first: a forked worker starts with what this process has
    imported and imports the rest (:func:`_preload`) while the run loads and plans its
    scene, so the error estimate's companions start the moment the scene comes. None
    (then :class:`Worker` starts ``python -m fe_frog.postprocess``): ``FE_FROG_NO_WORKER``,
    a launcher's rank other than 0, MPI already initialized here, or a process that may not
    fork (threads, not POSIX).
    """
    import fe_frog.output.forking as forking

    if (os.environ.get("FE_FROG_NO_WORKER") or not _rank_zero_by_environment()
            or "mpi4py.MPI" in sys.modules or not forking.can_fork()):  # fmt: skip
        return None
    req_r, req_w = os.pipe()
    rep_r, rep_w = os.pipe()
    sys.stdout.flush()
    sys.stderr.flush()

    def worker() -> int:  # in the child (forking.start: it dies with the run)
        os.close(req_w)
        os.close(rep_r)
        _become_worker()
        code = _serve(os.fdopen(req_r, "r"), os.fdopen(rep_w, "w"), preload=True)
        sys.stdout.flush()
        return code

    pid = forking.start(worker)
    os.close(req_r)
    os.close(rep_w)
    return _Forked(pid, os.fdopen(req_w, "w"), os.fdopen(rep_r, "rb"))


def _become_worker() -> None:
    """The forked worker's process state: the spawned worker's environment and streams."""
    pmi_fd = os.environ.get("PMI_FD")  # the launcher's socket of the run, not the worker's
    env = _worker_environment(dict(os.environ))
    os.environ.clear()
    os.environ.update(env)
    if pmi_fd is not None and pmi_fd.isdigit():
        try:
            os.close(int(pmi_fd))
        except OSError:
            pass
    null = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):  # stray output goes nowhere, as the spawned worker's stderr
        os.dup2(null, fd)
    os.close(null)
    sys.stdin = open(os.devnull)


class Worker:
    """The post-processing process of one run (rank 0); every method falls back in-process.

    Args:
        scene: the scene as run (its stationary states are computed at once).
        enabled: start a process (False: do everything in this one).
        companions: also run the error estimate's companions at once.
        early: a worker :func:`fork_early` started, to take over (None: start one here).
    """

    def __init__(self, scene, *, enabled: bool = True, companions: bool = False,
                 early=None) -> None:  # fmt: skip
        self.scene = scene
        self.proc = None
        self.where = "in-process"
        self._stash: dict[str, dict] = {}
        self._buf = b""
        self._asked_companions = companions
        if not enabled or os.environ.get("FE_FROG_NO_WORKER"):
            if early is not None:  # forked before the rank was known: not needed here
                self.proc = early
                self.close()
            return
        try:
            self.proc = early
            if early is None:
                self.proc = subprocess.Popen(
                    [sys.executable, "-m", "fe_frog.postprocess"], stdin=subprocess.PIPE,
                    stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                    env=_worker_environment(dict(os.environ)),
                )  # fmt: skip
            self._send({"scene": scene.given(), "source": scene.source,
                        "companions": companions})  # fmt: skip
            self.where = "worker process"
        except (OSError, ValueError):
            self.close()

    def _send(self, req: dict) -> None:
        self.proc.stdin.write(json.dumps(req, default=_json_default) + "\n")
        self.proc.stdin.flush()

    def _receive(self, kind: str, timeout: float = 300.0) -> dict | None:
        """The worker's reply of ``kind``, or None on an error of it.

        Replies of other kinds that come first are kept for their turn. A broken pipe, a
        reply that does not parse or a timeout end the worker (then None).
        """
        while kind not in self._stash:
            try:
                line = self._line(timeout)
                reply = json.loads(line) if line else None
            except (OSError, ValueError):
                reply = None
            if reply is None or "kind" not in reply:
                self.close()
                return None
            self._stash[reply["kind"]] = reply
        reply = self._stash.pop(kind)
        return None if "error" in reply else reply

    def _line(self, timeout: float) -> bytes:
        """The worker's next reply line (empty: it ended, or nothing came in ``timeout`` s).

        Read from the pipe's descriptor with a buffer of our own: one read may bring
        several lines, and a buffered reader would hide the later ones from select().
        """
        import select

        fd = self.proc.stdout.fileno()
        while b"\n" not in self._buf:
            ready, _, _ = select.select([fd], [], [], timeout)
            chunk = os.read(fd, 1 << 16) if ready else b""
            if not chunk:
                return b""
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return line

    def companions(self) -> dict | None:
        """The companions the worker ran ahead (None: none, compute them in the run)."""
        if self.proc is None or not self._asked_companions:
            return None
        reply = self._receive("companions")
        if reply is None:
            return None
        return {k if k == "space" else float(k): c for k, c in reply["companions"]}

    def stationary(self) -> list[dict] | None:
        """The stationary states (from the worker, else computed here)."""
        if self.proc is not None:
            reply = self._receive("stationary")
            if reply is not None:
                return reply["stationary"]
        self.where = "in-process"
        return stationary_states(self.scene)

    def plots(self, run_dir: Path, series: dict, summary: dict, *, fields=None) -> list[str]:
        """Draw the 1-D PNGs of ``run_dir`` (in the worker, else here); their names.

        ``fields``: θ(x, τ) as :func:`fe_frog.output.plotting.plot_jobs` takes it, or None.
        """
        import tempfile

        import numpy as np

        if self.proc is not None:
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / "series.npz"
                arrays = {k: np.asarray(v) for k, v in series.items()}
                arrays.update(zip(FIELDS_KEYS, fields or (), strict=False))
                np.savez(path, **arrays)
                try:
                    self._send({"plot": {"dir": str(run_dir), "series": str(path),
                                         "summary": summary}})  # fmt: skip
                    reply = self._receive("plots")
                except (OSError, ValueError):
                    self.close()
                    reply = None
            if reply is not None:
                if reply.get("forked"):
                    self.where = "worker process (plots in parallel processes)"
                return reply["plots"]
        self.where = "in-process"
        from fe_frog.output.plotting import plot_run

        return [p.name for p in plot_run(Path(run_dir), series, summary, fields=fields)]

    def close(self) -> None:
        """End the worker (idempotent)."""
        proc, self.proc = self.proc, None
        if proc is None:
            return
        try:
            proc.stdin.close()
        except OSError:
            pass
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()


def _json_default(obj):
    from fe_frog.output.series import json_default

    return json_default(obj)


if __name__ == "__main__":
    from fe_frog.output.forking import die_with_parent

    die_with_parent()  # spawned by the run: dies with it
    _serve()
    # every reply is written and flushed, and every file closed: the interpreter's own
    # teardown (Matplotlib's and SciPy's modules) would only keep the run waiting
    sys.stdout.flush()
    os._exit(0)
