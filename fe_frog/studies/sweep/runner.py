"""Running a sweep: one point, a unit of points on a group, and the whole sweep.

A point runs for its duration or, with a settle rule, in chunks until its attractor
stops changing; it is diagnosed (:mod:`fe_frog.analysis.diagnostics`) and recorded.
:func:`run_sweep` splits the communicator into groups, which claim units of points
(:mod:`fe_frog.studies.sweep.schedule`), agree on each point's success with a timeout,
and finally assembles the table (:mod:`fe_frog.studies.sweep.table`).
"""

from __future__ import annotations

import math
import os
import shutil
import sys
import time
import traceback
import uuid
from pathlib import Path

import numpy as np

from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.output.series import write_csv
from fe_frog.studies.sweep.progress import _Progress
from fe_frog.studies.sweep.records import _prepare, _read_record, _write_record
from fe_frog.studies.sweep.schedule import _claim, _pending, _Unit
from fe_frog.studies.sweep.spec import SCHEMA, Point, SettleRule, SweepSpec
from fe_frog.studies.sweep.table import assemble_table

#: what a sweep analyses of each step, as the kernel's OUT columns (fe_frog.cloop.layout);
#: stick is 1.0 for a stuck step, open 1.0 while off the walls
_COLUMNS = ("tau", "z", "zdot", "p", "theta_wall", "stick", "open")


def _row_of(info) -> tuple:
    """A StepInfo as one row of :data:`_COLUMNS`."""
    return (info.tau, info.z, info.zdot, info.p, info.theta_wall, 1.0 if info.stick else 0.0,
            0.0 if info.contact else 1.0)  # fmt: skip


def _collect(model, duration: float, tick, parts: list) -> None:
    """Advance ``model`` by ``duration``, appending its steps as arrays of :data:`_COLUMNS`.

    A compiled coupler hands them back per kernel call (``evolve_blocks``: no StepInfo
    per step); any other model through ``evolve``. The rows are the same.
    """
    n = 0
    tau_end = model.tau + duration
    if hasattr(model, "evolve_blocks"):
        from fe_frog.cloop.layout import OUT

        for block in model.evolve_blocks(tau_end, columns=[OUT.index(c) for c in _COLUMNS]):
            parts.append(block)
            k, n = n, n + block.shape[0]
            if tick is not None and n // 256 > k // 256:
                tick()
        return
    rows: list = []
    try:
        for info in model.evolve(tau_end=tau_end):
            rows.append(_row_of(info))
            n += 1
            if tick is not None and n % 256 == 0:
                tick()
    finally:
        if rows:
            parts.append(np.array(rows, dtype=float))


def _stack(parts: list) -> np.ndarray:
    """The rows of :func:`_collect`'s parts as one (steps, len(_COLUMNS)) array."""
    return np.concatenate(parts) if parts else np.empty((0, len(_COLUMNS)))


def _diagnose(rows: np.ndarray, model, scene: Scene, tail_fraction: float) -> dict:
    from fe_frog.analysis.diagnostics import diagnose

    stick = rows[:, 5] == 1.0 if model.set_valued else None
    on = rows[:, 6] != 1.0
    # (the columns as strided views: diagnose reduces only over copies it makes)
    return diagnose(rows[:, 0], rows[:, 2], rows[:, 3], rows[:, 4], stick, eps0=scene.friction.eps0,
                    tail_fraction=tail_fraction, contact=None if on.all() else on)  # fmt: skip


def _amp(d: dict) -> float:
    a = d.get("amplitudes") or {}
    return a.get("zdot_max", math.nan) - a.get("zdot_min", math.nan)


def _settled(prev: dict | None, cur: dict, rule: SettleRule) -> bool:
    A = _amp(cur)
    scale = max(1.0, abs(cur.get("zdot_mean", 0.0)))
    if cur.get("regime") == "rest":
        return True
    if A <= rule.atol * scale:
        # stationary, unless a small perturbation of an unstable state is growing: the
        # amplitude must not grow by more than 5 % from one chunk to the next (a growth
        # rate of ln(1.05)/chunk); at round-off level (1e-13) there is nothing to grow
        if A <= 1e-13 * scale:
            return True
        return prev is not None and A <= 1.05 * _amp(prev)
    if prev is None or cur.get("regime") not in ("stick-slip", "periodic oscillation"):
        return False
    if prev.get("regime") != cur["regime"]:
        return False
    Pc, Pp = cur.get("period"), prev.get("period")
    return (abs(A - _amp(prev)) <= rule.rtol * A and bool(Pc) and bool(Pp)
            and abs(Pc - Pp) <= rule.rtol * Pc)  # fmt: skip


def _run_model(
    model, pt: Point, spec: SweepSpec, tick, *, from_rest: bool
) -> tuple[dict, np.ndarray, dict]:
    """Integrate one point; returns (diagnostics, analysed rows, run info).

    A point from rest includes its initial sample in the history, as ``fe-frog run``
    does; a continued point starts after its predecessor's last sample.
    """
    from fe_frog.engine.coupler import RunStopped

    parts: list = []
    if from_rest:
        parts.append(np.array([_row_of(model.info(0.0, milestone=True))]))
    rows = _stack(parts)
    info: dict = {"tau_start": model.tau}
    steps0 = model.counters.steps
    stopped = None
    rule = spec.settle
    try:
        if rule is None:
            _collect(model, pt.scene["tau_end"], tick, parts)
            rows = _stack(parts)
            diag = _diagnose(rows, model, pt.scene, tail_fraction=0.4) if len(rows) > 2 else {}
        else:  # each chunk is analysed alone; a stopped chunk leaves the last whole one
            prev, run, settled = None, 0.0, False
            while run < rule.tau_max * (1 - 1e-12):
                chunk = min(rule.chunk, rule.tau_max - run)
                chunk_parts: list = []
                _collect(model, chunk, tick, chunk_parts)
                run += chunk
                rows_c = _stack(chunk_parts)
                cur = _diagnose(rows_c, model, pt.scene, tail_fraction=1.0)
                rows = rows_c
                if _settled(prev, cur, rule):
                    settled = True
                    break
                prev = cur
            diag = cur
            info["settle"] = {"settled": settled, "tau_run": run, "chunks": round(run / rule.chunk)}
    except RunStopped as exc:
        stopped = exc
        if rule is None:
            rows = _stack(parts)
        diag = _diagnose(rows, model, pt.scene, 0.4) if len(rows) > 2 else {}
    info["tau_end"] = model.tau
    info["steps"] = model.counters.steps - steps0
    if stopped is not None:
        info["stopped"] = {"status": stopped.status, "message": str(stopped)}
    return diag, rows, info


def _base_record(pt: Point, spec: SweepSpec, token: str, group: int, ranks: int) -> dict:
    return {
        "schema": SCHEMA, "id": pt.id, "index": pt.index, "chain": pt.chain, "step": pt.step,
        "initial": "continue" if pt.prev else "rest", "from": pt.prev, "params": pt.params,
        "status": None, "error": None, "regime": None, "period": None,
        "model": pt.scene["model"], "planned": pt.planned, "scene": pt.scene.given(),
        "invocation": token, "group": group, "ranks": ranks,
    }  # fmt: skip


def _fill(rec: dict, diag: dict, info: dict, model) -> None:
    rec.update(info)
    stopped = info.get("stopped")
    if stopped and stopped["status"] != "runaway":
        rec["status"] = "failed"
        rec["error"] = f"{stopped['status']}: {stopped['message']}"
    else:
        rec["status"] = "completed"
    rec["regime"] = "runaway" if stopped and stopped["status"] == "runaway" else diag.get("regime")
    rec["period"] = diag.get("period")
    rec["period_std"] = diag.get("period_std")
    rec["cycles"] = diag.get("cycles")
    rec["amplitudes"] = diag.get("amplitudes")
    rec["stick_fraction"] = diag.get("stick_fraction")
    rec["zdot_mean"] = diag.get("zdot_mean")
    rec["p_mean"] = diag.get("p_mean")
    rec["diagnostics_reason"] = diag.get("reason")
    rec["model_detail"] = model.describe()


class _Agreement:
    """Group-wide success flag with a timeout (see :mod:`fe_frog.studies.sweep`)."""

    def __init__(self, gcomm, timeout: float) -> None:
        self.ctl = gcomm.Dup() if gcomm.size > 1 else None
        self.timeout = timeout

    def agree(self, ok: bool, *, on_timeout=None) -> bool:
        """True when every rank of the group succeeded; aborts on a timeout."""
        if self.ctl is None:
            return ok
        from mpi4py import MPI

        send = np.array([0 if ok else 1], dtype=np.int32)
        recv = np.zeros(1, dtype=np.int32)
        req = self.ctl.Iallreduce(send, recv, op=MPI.MAX)
        t0 = time.perf_counter()
        while not req.Test():
            if time.perf_counter() - t0 > self.timeout:
                sys.stderr.write(
                    "fe-frog sweep: a rank of this group failed while another is still inside "
                    "the model; aborting instead of hanging (the point is recorded as failed)\n"
                )
                sys.stderr.flush()
                if on_timeout is not None and not ok:
                    on_timeout()
                MPI.COMM_WORLD.Abort(3)
            time.sleep(0.01)
        return int(recv[0]) == 0

    def free(self) -> None:
        if self.ctl is not None:
            self.ctl.Free()


def _run_unit(gcomm, agree: _Agreement, unit: _Unit, spec: SweepSpec, pdir: Path, token: str,
              group: int, tick, setups=None) -> None:  # fmt: skip
    """Run the points of a unit in order on the group communicator (collective).

    ``setups``: the FE set-ups the group's points share (:class:`fe_frog.models.fe.banded.Setups`).
    """
    from fe_frog.engine.checkpoint import load_checkpoint, save_checkpoint
    from fe_frog.engine.coupler import RunStopped
    from fe_frog.run import make_model

    leader = gcomm.rank == 0
    start = pdir / f"{unit.start}.npz" if unit.start else None
    broken = unit.broken  # the chain lost its state at this point
    for pid in unit.ids:
        pt = spec.point(pid)
        t0 = time.perf_counter()
        rec = _base_record(pt, spec, token, group, gcomm.size)
        ck = pdir / f"{pid}.npz"
        has_next = bool(pt.chain in spec.chains and spec.chains[pt.chain][-1] != pid)
        if broken is not None:
            rec.update(status="failed", error=f"not run: predecessor {broken} failed", wall_s=0.0)
            if leader:
                _write_record(pdir / f"{pid}.json", rec)
            continue
        model = None
        ok, err, diag, rows, info = True, None, {}, _stack([]), {}
        try:
            model = make_model(gcomm, pt.scene, setups=setups)
            if start is not None:
                load_checkpoint(model, start)
            diag, rows, info = _run_model(model, pt, spec, tick, from_rest=start is None)
        except Exception as exc:
            ok, err = False, f"{type(exc).__name__}: {exc}"
            if not isinstance(exc, RunStopped | ParameterError):
                traceback.print_exc()
                sys.stderr.flush()

        def record_failure(rec=rec, err=err, t0=t0, pid=pid):
            rec.update(status="failed", error=err, wall_s=time.perf_counter() - t0)
            _write_record(pdir / f"{pid}.json", rec)

        all_ok = agree.agree(ok, on_timeout=record_failure)
        if all_ok:
            _fill(rec, diag, info, model)
            if spec.error_estimate and leader:
                rec["error_estimate"] = _point_estimate(pt, rec, rows, diag, info, model,
                                                        time.perf_counter() - t0)  # fmt: skip
            if rec["status"] == "completed" and has_next:
                save_checkpoint(model, ck, series_rows=0, extra={"sweep_point": pid})
        else:
            rec.update(status="failed", error=err or "failed on another rank of the group")
        if model is not None:
            model.destroy()
        rec["wall_s"] = time.perf_counter() - t0
        if leader:
            if rec["status"] == "completed" and has_next:
                with open(ck, "rb") as f:
                    os.fsync(f.fileno())
            if spec.keep_series and len(rows):
                _write_series(pdir / f"{pid}.csv", rows, pt.scene["series_dtau"])
            _write_record(pdir / f"{pid}.json", rec)
        if rec["status"] != "completed":
            broken = pid
        start = ck


def _point_estimate(pt: Point, rec: dict, rows: np.ndarray, diag: dict, info: dict, model,
                    solve_s: float) -> dict:  # fmt: skip
    """A point's ``error_estimate`` (:mod:`fe_frog.analysis.error_estimate`), from rest only."""
    from fe_frog.analysis import error_estimate as ee

    sc = pt.scene
    if rec["status"] != "completed" or not len(rows):
        return ee.unavailable(f"the point did not complete ({rec['status']})")
    if pt.prev or info.get("settle"):
        return ee.unavailable("continued or settled points have no companions from rest")
    if sc["model"] not in ("fe", "modal", "lumped"):
        return ee.unavailable(f"model = {sc['model']!r} has no companion model")
    a = np.ascontiguousarray(rows[:, :5])
    stick = rows[:, 5] == 1.0 if model.set_valued else None
    q = ee.quantities_of(diag, {"zdot": a[-1, 2], "p": a[-1, 3]})
    events = ee.events_per_cycle(a[:, 0], a[:, 2], stick, diag, sc.friction.eps0)
    return ee.estimate_errors(
        sc.replace(error_estimate=True), q, regime=diag.get("regime"), events=events,
        dt_fixed=None if sc["adaptive"] else sc["dt"], solve_s=solve_s,
    )  # fmt: skip


def _write_series(path: Path, rows: np.ndarray, every: float) -> None:
    out = []
    last = -math.inf
    for j, r in enumerate(rows.tolist()):
        if r[0] - last >= every * (1 - 1e-9) or j == len(rows) - 1:
            out.append([*r[:5], int(r[5] == 1.0)])
            last = r[0]
    write_csv(path, ["tau", "z", "zdot", "p", "theta_wall", "stick"], out)


# --------------------------------------------------------------------------- the sweep
def run_sweep(
    comm,
    spec: SweepSpec,
    out_dir: str | Path | None = None,
    *,
    resume: bool = False,
    retry_failed: bool = False,
    progress: bool | None = None,
) -> dict:
    """Run (or resume) a sweep; returns a summary, the same on every rank (collective).

    Args:
        comm: the communicator to distribute the points over.
        spec: the validated sweep (:func:`~fe_frog.studies.sweep.spec.load_sweep`).
        out_dir: output directory (default: the sweep's ``out``, else ``results/sweep``).
        resume: continue a sweep in ``out_dir`` (refused if it is a different sweep);
            without it, a directory that already holds point results is refused.
        retry_failed: recompute points recorded as failed.
        progress: progress display on rank 0 (default: a bar when stdout is a tty,
            otherwise one line per finished point); False for none.
    """
    out = Path(out_dir if out_dir is not None else (spec.out or "results/sweep"))
    g = spec.group_size or comm.size
    if comm.size % g:
        raise ParameterError(
            f"sweep: group_size = {g} does not divide the number of ranks {comm.size}"
        )
    pdir = out / "points"
    err, token, lock, units, n_done, done_ids = None, None, None, None, 0, set()
    if comm.rank == 0:
        try:
            lock = _prepare(out, spec, resume=resume)
            token = uuid.uuid4().hex[:12]
            claims = out / ".claims"
            if claims.exists():
                shutil.rmtree(claims)  # claims of earlier (killed) invocations
            (claims / token).mkdir(parents=True)
            for tmp in [*pdir.glob(".*.tmp"), *pdir.glob("*.tmp.npz")]:
                tmp.unlink()
            units, n_done = _pending(spec, pdir, retry_failed)
            pending = {i for u in units for i in u.ids}
            for pid in pending:  # results to be recomputed (retried, or their state lost)
                (pdir / f"{pid}.json").unlink(missing_ok=True)
            done_ids = {p.id for p in spec.points if p.id not in pending}
        except ParameterError as exc:
            err = str(exc)
    err = comm.bcast(err, root=0)
    if err:
        raise ParameterError(err)
    token, units, n_done = comm.bcast((token, units, n_done), root=0)
    claims = out / ".claims" / token
    t_start = time.perf_counter()
    prog = None
    if comm.rank == 0 and progress is not False:
        tty = sys.stdout.isatty() if progress is None else bool(progress and sys.stdout.isatty())
        prog = _Progress(spec, pdir, done_ids, tty=tty)
        n_all = len(spec.points)
        print(f"sweep {spec.source}: {n_all} points, {n_done} done, {n_all - n_done} to compute "
              f"on {comm.size // g} group(s) of {g} rank(s) -> {out}", flush=True)  # fmt: skip
    tick = prog.poll if prog is not None else None
    color = comm.rank // g
    gcomm = comm.Split(color, comm.rank)
    agree = _Agreement(gcomm, spec.fail_timeout)
    setups = None  # the FE points of one discretization share its set-up
    if any(p.scene["model"] == "fe" for p in spec.points):
        from fe_frog.models.fe.banded import Setups

        setups = Setups()
    # An exception escaping here is not collective (a failed write, say): it propagates
    # without freeing the communicators (that is collective) and the CLI aborts the job.
    free = iter(units)  # a unit this group could not claim is another group's for good
    while True:
        unit = None
        if gcomm.rank == 0:
            unit = next((u for u in free if _claim(claims, u)), None)
        if gcomm.size > 1:
            unit = gcomm.bcast(unit, root=0)
        if unit is None:
            break
        _run_unit(gcomm, agree, unit, spec, pdir, token, color, tick, setups)
    if setups is not None:
        setups.close()
    agree.free()
    gcomm.Free()
    req = comm.Ibarrier()
    while not req.Test():
        if prog is not None:
            prog.poll()
        time.sleep(0.05)
    summary = None
    if comm.rank == 0:
        if prog is not None:
            prog.close()
        recs = [_read_record(pdir / f"{p.id}.json") for p in spec.points]
        table = assemble_table(spec, out, recs)
        summary = {
            "out": str(out),
            "table": str(table),
            "total": len(spec.points),
            "completed": sum(1 for r in recs if r and r["status"] == "completed"),
            "failed": sum(1 for r in recs if r and r["status"] == "failed"),
            "missing": sum(1 for r in recs if r is None),
            "computed_now": sum(1 for r in recs if r and r.get("invocation") == token),
            "wall_s": time.perf_counter() - t_start,
            "invocation": token,
        }
        shutil.rmtree(out / ".claims", ignore_errors=True)
        if lock is not None:
            lock.close()
    return comm.bcast(summary, root=0)
