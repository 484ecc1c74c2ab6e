"""Checkpoints of a coupler run: everything needed to continue it bit for bit.

A checkpoint holds θ at the current and the previous time level (gathered with their
coordinates, so a restart may use another number of ranks), the scalars of both
levels, the body mode, the step sizes, the counters and the number of CSV rows
written so far. Rank 0 writes it to a temporary file and renames it. No DOLFINx here:
the backend gathers and scatters its own vectors.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np

from fe_frog.io import CHECKPOINT_VERSION
from fe_frog.parameters import ParameterError

__all__ = ["load_checkpoint", "read_checkpoint", "save_checkpoint"]

_SCALARS = ("z", "zd", "W", "Q", "p", "g", "F", "wall", "hF", "dG")


def save_checkpoint(model, path: Path, *, series_rows: int, extra: dict | None = None) -> None:
    """Write a checkpoint of a coupler ``model`` (collective; rank 0 writes)."""
    now = model.th.gather(model.now.theta)
    prev = model.th.gather(model.prev.theta)
    if model.comm.rank != 0:
        return
    meta = {
        "version": CHECKPOINT_VERSION,
        "model": model.model_name,
        "tau": model.tau,
        "mode": model.mode,
        "dt_prev": model.dt_prev,
        "dt_next": model.dt_next,
        "E0": model.E0,
        "counters": asdict(model.counters),
        "now": {k: getattr(model.now, k) for k in _SCALARS},
        "prev": {k: getattr(model.prev, k) for k in _SCALARS},
        "series_rows": series_rows,
        "mpi_size": model.comm.size,
        "discretization": {
            k: model.scene[k] for k in ("model", "cells", "degree", "mass", "modes", "scheme")
        },
        "scene": model.scene.given(),
        **model.checkpoint_extra(),  # energy compensations, maximum-principle bounds
        **(extra or {}),
    }
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, meta=np.array(json.dumps(meta)), x=now[0], theta=now[1], theta_prev=prev[1])
    os.replace(tmp, path)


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
    from fe_frog.coupler import Counters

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
    for snap, key in ((model.now, "now"), (model.prev, "prev")):
        for k in _SCALARS:
            setattr(snap, k, meta[key][k])
    model.tau = meta["tau"]
    model.mode = meta["mode"]
    model.dt_prev = meta["dt_prev"]
    model.dt_next = meta["dt_next"]
    model.E0 = meta["E0"]
    model.counters = Counters(**meta["counters"])
    model.restore_extra(meta)
    meta["exact_dofs"] = exact
    return meta
