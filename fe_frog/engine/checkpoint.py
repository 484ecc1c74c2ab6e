"""Checkpoints of a coupler run: its :class:`~fe_frog.engine.coupler.State`, to go on bit for bit.

A checkpoint holds the State (θ at the current and the previous time level, gathered
with their coordinates so a restart may use another number of ranks; the scalars of
both levels; the body mode, step sizes, counters and monitor bounds), the number of
CSV rows written so far, and the scene. Rank 0 writes it to a temporary file and
renames it. No DOLFINx here: the backend gathers and scatters its own vectors.
"""

from __future__ import annotations

import json
import math
import time
from io import BytesIO
from pathlib import Path

import numpy as np

from fe_frog.config.spec import SPEC
from fe_frog.core.parameters import ParameterError
from fe_frog.output.series import CHECKPOINT_VERSION, atomic_write

__all__ = ["Checkpoints", "check_restart_scene", "checkpoint_bytes", "load_checkpoint",
           "read_checkpoint", "save_checkpoint"]  # fmt: skip



def _checkpoint_parts(model, *, series_rows: int, extra: dict | None = None):
    """The checkpoint of a coupler ``model`` now as (meta, now, prev), not yet serialized.

    Collective (the θ levels are gathered, as copies); None off rank 0.
    """
    st = model.state()
    now = model.th.gather(st.now.theta)
    prev = model.th.gather(st.prev.theta)
    for snap in (st.now, st.prev):
        if hasattr(snap.theta, "destroy"):
            snap.theta.destroy()
    if model.comm.rank != 0:
        return None
    meta = {
        "version": CHECKPOINT_VERSION,
        "model": model.model_name,
        "state": st.scalars(),
        "series_rows": series_rows,
        "mpi_size": model.comm.size,
        "discretization": {
            k: model.scene[k] for k in ("model", "cells", "degree", "mass", "modes", "scheme")
        },
        "scene": model.scene.given(),
        **(extra or {}),
    }
    meta["tau"] = st.tau
    return meta, now, prev


def _npz(parts) -> bytes:
    """The checkpoint file's bytes of :func:`_checkpoint_parts`' result."""
    meta, now, prev = parts
    buf = BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta)), x=now[0], theta=now[1], theta_prev=prev[1])
    return buf.getvalue()


def checkpoint_bytes(model, *, series_rows: int, extra: dict | None = None) -> bytes | None:
    """The checkpoint file's bytes for a coupler ``model`` now (collective; None off rank 0)."""
    parts = _checkpoint_parts(model, series_rows=series_rows, extra=extra)
    return None if parts is None else _npz(parts)


def save_checkpoint(model, path: Path, *, series_rows: int, extra: dict | None = None,
                    durable: bool = True) -> None:  # fmt: skip
    """Write the :class:`~fe_frog.engine.coupler.State` of a coupler ``model`` (collective).

    ``durable``: fsync the file (see :func:`fe_frog.output.series.atomic_write`); it is atomic
    anyway.
    """
    data = checkpoint_bytes(model, series_rows=series_rows, extra=extra)
    if data is not None:
        atomic_write(Path(path), data, durable=durable)


class Checkpoints:
    """A run's checkpoint file, taken at every output time and written at most every EVERY_S.

    :meth:`save` takes the checkpoint (collective: the state is gathered then) and writes
    the file when EVERY_S seconds of wall time passed since the last write, or when told
    it is the last; :meth:`close` writes the one still pending, fsync'd. So a run that
    ends, stops or is interrupted (SIGINT) leaves the checkpoint of its last output time,
    as with a write per output time, and a process killed outright leaves one at most
    EVERY_S seconds older (its series rows and fields beyond it are written again by a
    restart). Writing it per output time cost as much as the whole solve of a planned run.

    Args:
        path: the checkpoint file (written by rank 0).
    """

    #: the longest wall time [s] between two writes of the file
    EVERY_S = 0.5

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.writes = 0
        self._pending = None  #: the checkpoint taken last and not yet written (its parts)
        self._at = -math.inf

    def save(self, model, *, series_rows: int, last: bool = False) -> None:
        """Take the checkpoint of ``model`` now (collective); write it if due.

        The state is gathered now and serialized only when the file is written: the
        serialization (np.savez) cost two thirds of taking it.
        """
        self._pending = _checkpoint_parts(model, series_rows=series_rows)
        if last or time.monotonic() - self._at >= self.EVERY_S:
            self._write(durable=last)

    def _write(self, *, durable: bool) -> None:
        if self._pending is not None:
            atomic_write(self.path, _npz(self._pending), durable=durable)
            self._pending = None
            self.writes += 1
        self._at = time.monotonic()

    def close(self) -> None:
        """Write the pending checkpoint, fsync'd (rank 0; no collective)."""
        if self._pending is not None:
            self._write(durable=True)


def read_checkpoint(path: Path) -> dict:
    """The checkpoint's metadata with its arrays under ``_x``, ``_theta``, ``_theta_prev``."""
    path = Path(path)
    try:
        with np.load(path) as d:
            meta = json.loads(str(d["meta"]))
            meta["_x"], meta["_theta"], meta["_theta_prev"] = d["x"], d["theta"], d["theta_prev"]
    except (OSError, ValueError, KeyError) as exc:
        raise ParameterError(f"cannot read checkpoint {path}: {exc}") from None
    return meta


def load_checkpoint(model, path: Path) -> dict:
    """Restore a coupler ``model`` from a checkpoint; returns its metadata (collective)."""
    from fe_frog.engine.coupler import State

    comm = model.comm
    meta, err = None, None
    if comm.rank == 0:
        try:
            meta = read_checkpoint(path)
        except ParameterError as exc:
            err = str(exc)
    err = comm.bcast(err, root=0)
    if err:
        raise ParameterError(err)
    meta = comm.bcast(meta, root=0)
    if meta.get("version") != CHECKPOINT_VERSION or meta.get("model") != model.model_name:
        raise ParameterError(
            f"checkpoint {path} is version {meta.get('version')} of model {meta.get('model')!r};"
            f" this run needs version {CHECKPOINT_VERSION} of model {model.model_name!r}"
        )
    exact = model.th.scatter(meta["_x"], meta["_theta"], model.now.theta)
    model.th.scatter(meta["_x"], meta["_theta_prev"], model.prev.theta)
    model.set_state(State.from_scalars(meta["state"], model.now.theta, model.prev.theta))
    meta["exact_dofs"] = exact
    return meta


#: Keys a restart may not change besides the checkpoint's ``discretization``: the body
#: mode and the step history in a checkpoint belong to them (a fixed-step run keeps the
#: checkpoint's step, so a new ``dt`` would be silently ignored).
_RESTART_FIXED = ("friction", "drive", "coupling", "adaptive", "contact")
_RESTART_FIXED_STEP = {False: ("dt",), True: ("rtol", "atol", "dt_max")}


def check_restart_scene(scene, checkpoint: Path) -> None:
    """Raise when a restart would silently change the discretization or the model."""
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
