"""Parameter sweeps: a grid or a list of scenes, distributed over MPI groups, resumable.

A sweep file (TOML) names a base scene, the scene keys to vary and an explicit
initial-state policy for every point::

    [sweep]
    base = "scene.toml"       # optional, relative to the sweep file (default: the paper's case 4)
    out = "results/sweep"     # optional output directory (fe-frog sweep --out overrides)
    initial = "rest"          # "rest": every point from the scene's initial state;
                              # "continue": each point from its predecessor's final state
    along = "eps1"            # grid + continue: the key the chains run along (listed order)
    directions = ["forward", "backward"]   # grid + continue: listed order and/or reversed
    model = "modal"           # optional: fixes the model of every point (default "auto":
                              # the planner, unless the base scene, [sweep.set] or the grid
                              # names a model)
    tau_end = 100.0           # optional: how long each point runs (its own duration)
    settle = {chunk = 50.0, rtol = 1e-3, atol = 1e-6, tau_max = 2000.0}   # optional
    format = "csv"            # "csv" or "parquet" (needs pyarrow: pip install "fe-frog[parquet]")
    group_size = 1            # ranks per point (default 1; plate2d points: every rank)
    keep_series = false       # also write each point's analysed tail as CSV
    error_estimate = false    # measure each point's error bars (fe_frog.analysis.error_estimate)

    [sweep.set]               # scene keys shared by every point
    m0 = 0.14

    [sweep.grid]              # the Cartesian product, the first key varying slowest
    eps1 = [400.0, 500.0, 600.0]
    Bi = [4.0, 5.0]

or, instead of ``[sweep.grid]``, a list::

    [[sweep.points]]
    eps1 = 400.0
    chain = "up"              # initial = "continue": the chain this point belongs to
                              # (points of one chain continue each other in list order)

Each point gets an id ``p0000``, ``p0001``, ... in the order of the file. Everything
is checked before anything runs: an unknown key, a bad value (the scene's own
validation, naming the key and the point), a chain that changes the discretization,
a planner that cannot plan; rejected input raises :class:`ParameterError`.

**Running.** ``comm`` is split into groups of ``group_size`` ranks (``comm.Split``);
each group runs one point at a time on its sub-communicator. The work units are the
continuation chains (run sequentially inside a unit, each point from the previous
point's checkpoint file) and the independent points; the groups take units
dynamically: a group's rank 0 claims the next free unit by creating a claim file
atomically (``O_CREAT | O_EXCL``), so there is no scheduler rank and rank 0 works
too. The claim order is the file order, so the assignment is dynamic but every
point's result is deterministic (each point runs on its own communicator from a
well-defined state; continuation always goes through the checkpoint *file*, also in
an uninterrupted sweep, so a resumed sweep gives the same table bit for bit).

**Lossless and resumable.** When a point finishes, its group's rank 0 writes
``DIR/points/<id>.npz`` (its final state, for continuation) and then
``DIR/points/<id>.json`` (the result), each to a temporary file that is fsynced and
renamed. A JSON file therefore means a finished point. Started again with
``resume=True``, a sweep computes only the points without a result; a chain resumes
from the checkpoint of its last finished point. A failing point is recorded with
``status = "failed"`` and its error, and the sweep carries on (the rest of its chain
is recorded as failed too: it has no state to continue from); ``retry_failed=True``
recomputes failed points. ``DIR/sweep.csv`` (or ``.parquet``) is assembled from the
point files by rank 0 at the end. ``DIR/sweep.json`` is the manifest: a resume with
a different sweep is refused.

**Failures inside a group** (``group_size > 1``). The coupler raises
:class:`~fe_frog.engine.coupler.RunStopped` on every rank together, and most failures of a
point are collective. After each point the group agrees on success through a
non-blocking allreduce on a duplicate communicator, with a timeout
(``fail_timeout``): if one rank raised while another is still inside a collective of
the model, the agreement times out and the job aborts (``MPI.Abort``) instead of
hanging; the point is recorded as failed first, so a resumed sweep skips it.

**Progress** is shown by world rank 0: one line per finished point (any group's),
with points done/total and an ETA, or a single updating line when stdout is a tty.
"""

from __future__ import annotations

import csv
import fcntl
import itertools
import json
import math
import os
import shutil
import sys
import time
import traceback
import uuid
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fe_frog.config.scene import SPEC, Scene
from fe_frog.core.inputfiles import read_toml
from fe_frog.core.parameters import ParameterError
from fe_frog.output.series import atomic_write, json_default, write_csv

__all__ = [
    "Point",
    "SettleRule",
    "SweepSpec",
    "assemble_table",
    "load_sweep",
    "read_table",
    "run_sweep",
    "sweep_from_dict",
]

SCHEMA = 1
_SWEEP_KEYS = (
    "base", "out", "initial", "along", "directions", "model", "tau_end", "settle", "format",
    "group_size", "keep_series", "fail_timeout", "set", "grid", "points", "error_estimate",
)  # fmt: skip
#: Keys that a continuation chain must keep fixed (the checkpoint's discretization).
_CHAIN_FIXED = ("model", "cells", "degree", "mass", "modes", "scheme", "dt", "adaptive",
                "friction", "plate_mesh", "mesh_h", "mesh_h_corner", "mesh_h_wall",
                "mesh_cell", "mesh_nz", "aspect", "H")  # fmt: skip
#: Keys that every point gets: a sweep point writes no fields, plots or run checkpoints.
_POINT_FIXED = {"outputs": ["series"], "fields": False, "plots": False, "checkpoint": False}
_POINT_ONLY = ("chain", "id")  # keys of [[sweep.points]] that are not scene keys


@dataclass
class SettleRule:
    """Run a point in chunks until its attractor stops changing.

    After each chunk of ``chunk`` time units the chunk is diagnosed on its own. The
    point is settled when ż varies by less than ``atol`` · max(1, |mean ż|) over the
    chunk and by at most 5 % more than over the chunk before (a stationary state
    that is not leaving: near an unstable state a small perturbation grows, and the
    run goes on),
    when it rests, or when two consecutive chunks are periodic (stick-slip or periodic
    oscillation) with peak-to-peak ż and period equal to ``rtol``; it stops unsettled
    after ``tau_max``.
    """

    chunk: float = 50.0
    rtol: float = 1e-3
    atol: float = 1e-6
    tau_max: float = 2000.0


@dataclass
class Point:
    """One point of a sweep."""

    id: str
    index: int
    params: dict[str, Any]
    scene: Scene
    chain: str
    step: int
    prev: str | None = None  #: the point this one continues from (None: from rest)
    planned: dict | None = None  #: the planner's choice (model = "auto")

    def describe(self) -> dict:
        """The point as the manifest stores it (JSON)."""
        return {
            "id": self.id, "index": self.index, "params": self.params, "chain": self.chain,
            "step": self.step, "prev": self.prev, "scene": self.scene.given(),
        }  # fmt: skip


@dataclass
class SweepSpec:
    """A validated sweep (see the module docstring)."""

    source: str
    points: list[Point]
    names: list[str]  #: the varied scene keys (table columns)
    initial: str
    chains: dict[str, list[str]] = field(default_factory=dict)
    tau_end: float | None = None
    settle: SettleRule | None = None
    format: str = "csv"
    group_size: int = 1
    out: str | None = None
    keep_series: bool = False
    fail_timeout: float = 300.0
    error_estimate: bool = False

    def point(self, pid: str) -> Point:
        """The point with id ``pid``."""
        return self._by_id[pid]

    def __post_init__(self) -> None:
        self._by_id = {p.id: p for p in self.points}

    def manifest(self) -> dict:
        """What identifies this sweep on disk (``DIR/sweep.json``)."""
        return {
            "schema": SCHEMA,
            "source": self.source,
            "names": self.names,
            "initial": self.initial,
            "tau_end": self.tau_end,
            "settle": asdict(self.settle) if self.settle else None,
            "points": [p.describe() for p in self.points],
        }

    @property
    def table_name(self) -> str:
        """``sweep.csv`` or ``sweep.parquet``."""
        return "sweep.parquet" if self.format == "parquet" else "sweep.csv"


# --------------------------------------------------------------------------- reading
def load_sweep(path: str | Path, *, comm=None) -> SweepSpec:
    """Read and validate a sweep file (see the module docstring).

    ``comm``: the communicator the sweep runs on, for the planner (see :func:`sweep_from_dict`).
    """
    path = Path(path)
    data = read_toml(path, "sweep file")
    return sweep_from_dict(data, source=str(path), base_dir=path.parent, comm=comm)


def _err(where: str, msg: str) -> ParameterError:
    return ParameterError(f"sweep: {where}: {msg}")


def _explicit_model(data: dict) -> bool:
    m = data.get("model")
    return isinstance(m, str) or (isinstance(m, dict) and "model" in m)


def sweep_from_dict(
    data: dict, *, source: str = "<dict>", base_dir: str | Path | None = None, comm=None
) -> SweepSpec:
    """Validate a parsed sweep file (``{"sweep": {...}}``) and build its points.

    ``comm``: the communicator the sweep runs on. Points with ``model = "auto"`` are
    planned on every rank; with ``comm`` the ranks agree on whether the compiled loop can
    be built (collective), so they make the same plans (None: this process alone).
    """
    if set(data) != {"sweep"}:
        extra = sorted(set(data) - {"sweep"})
        raise _err(source, f"a sweep file has one table [sweep]; found {extra or 'none'}")
    sw = data["sweep"]
    bad = sorted(set(sw) - set(_SWEEP_KEYS))
    if bad:
        raise _err(source, f"unknown key(s) {bad} in [sweep]; allowed: {list(_SWEEP_KEYS)}")
    base_dir = Path(base_dir) if base_dir is not None else Path.cwd()
    # ------------------------------------------------------------------ base scene
    base_model_explicit = False
    if "base" in sw:
        if not isinstance(sw["base"], str):
            raise _err("[sweep] base", f"must be a scene file path, got {sw['base']!r}")
        bpath = Path(sw["base"])
        bpath = bpath if bpath.is_absolute() else base_dir / bpath
        base = Scene.from_toml(bpath)
        base_model_explicit = _explicit_model(read_toml(bpath, "scene file"))
    else:
        base = Scene.default()
    # ------------------------------------------------------------------ options
    initial = sw.get("initial", "rest")
    if initial not in ("rest", "continue"):
        raise _err("[sweep] initial", f"{initial!r} is not allowed; use 'rest' or 'continue'")
    fmt = sw.get("format", "csv")
    if fmt not in ("csv", "parquet"):
        raise _err("[sweep] format", f"{fmt!r} is not allowed; use 'csv' or 'parquet'")
    if fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise _err("[sweep] format", "'parquet' needs pyarrow (pip install pyarrow)") from None
    tau_end = sw.get("tau_end")
    if tau_end is not None:
        tau_end = SPEC["tau_end"].check("[sweep] tau_end", tau_end)
    settle = None
    if "settle" in sw:
        s = sw["settle"]
        if not isinstance(s, dict):
            raise _err("[sweep] settle", f"must be a table {{chunk, rtol, atol, tau_max}}: {s!r}")
        unknown = sorted(set(s) - {"chunk", "rtol", "atol", "tau_max"})
        if unknown:
            raise _err("[sweep] settle", f"unknown {unknown}; use chunk, rtol, atol, tau_max")
        settle = SettleRule(**{k: float(v) for k, v in s.items()})
        for k in ("chunk", "rtol", "atol", "tau_max"):
            val = getattr(settle, k)
            if not (math.isfinite(val) and val > 0):
                raise _err(f"[sweep] settle.{k}", f"must be a positive number, got {val!r}")
        if settle.tau_max < settle.chunk:
            raise _err("[sweep] settle", "tau_max must be >= chunk")
    keep_series = sw.get("keep_series", False)
    if not isinstance(keep_series, bool):
        raise _err("[sweep] keep_series", f"must be true or false, got {keep_series!r}")
    error_estimate = sw.get("error_estimate", False)
    if not isinstance(error_estimate, bool):
        raise _err("[sweep] error_estimate", f"must be true or false, got {error_estimate!r}")
    fail_timeout = sw.get("fail_timeout", 300.0)
    if isinstance(fail_timeout, bool) or not isinstance(fail_timeout, int | float) \
            or not fail_timeout > 0:  # fmt: skip
        raise _err("[sweep] fail_timeout", f"must be a number of seconds > 0, got {fail_timeout!r}")
    fail_timeout = float(fail_timeout)
    out = sw.get("out")
    if out is not None and not isinstance(out, str):
        raise _err("[sweep] out", f"must be a directory path, got {out!r}")
    if out is not None and not Path(out).is_absolute():
        out = str(base_dir / out)
    fixed = sw.get("set", {})
    if not isinstance(fixed, dict):
        raise _err("[sweep.set]", "must be a table of scene keys")
    for k in fixed:
        if k not in SPEC:
            raise _err("[sweep.set]", f"unknown scene key {k!r}")
    # ------------------------------------------------------------------ raw points
    if ("grid" in sw) == ("points" in sw):
        raise _err(source, "give exactly one of [sweep.grid] and [[sweep.points]]")
    raw: list[tuple[dict, str]] = []  # (params, chain)
    if "grid" in sw:
        grid = sw["grid"]
        if not isinstance(grid, dict) or not grid:
            raise _err("[sweep.grid]", "must be a non-empty table: key = [values]")
        for k, vals in grid.items():
            if k not in SPEC:
                raise _err("[sweep.grid]", f"unknown scene key {k!r}")
            if not isinstance(vals, list) or not vals:
                raise _err(f"[sweep.grid] {k}", f"must be a non-empty list, got {vals!r}")
            if len(set(map(repr, vals))) != len(vals):
                raise _err(f"[sweep.grid] {k}", "has repeated values")
            if k in fixed:
                raise _err(f"[sweep.grid] {k}", "is also in [sweep.set]")
        names = list(grid)
        along = sw.get("along")
        directions = sw.get("directions", ["forward"])
        if initial == "continue":
            if along not in grid:
                raise _err("[sweep] along", f"initial = 'continue' with a grid needs along = one "
                                            f"of {names}, got {along!r}")  # fmt: skip
            if (not isinstance(directions, list) or not directions
                    or any(d not in ("forward", "backward") for d in directions)
                    or len(set(directions)) != len(directions)):  # fmt: skip
                raise _err("[sweep] directions",
                           f"a list of 'forward', 'backward'; got {directions!r}")  # fmt: skip
        else:
            for k in ("along", "directions"):
                if k in sw:
                    raise _err(f"[sweep] {k}", "only applies with initial = 'continue'")
        others = [k for k in names if k != along] if initial == "continue" else names
        if initial == "continue":
            for d in directions:
                seq = grid[along] if d == "forward" else list(reversed(grid[along]))
                for combo in itertools.product(*(grid[k] for k in others)):
                    tag = ",".join(f"{k}={v}" for k, v in zip(others, combo, strict=True))
                    chain = f"{along}:{d}" + (f"|{tag}" if tag else "")
                    for v in seq:
                        raw.append(({**dict(zip(others, combo, strict=True)), along: v}, chain))
            names = [along, *others]
        else:
            for combo in itertools.product(*(grid[k] for k in names)):
                raw.append((dict(zip(names, combo, strict=True)), ""))
    else:
        pts = sw["points"]
        if not isinstance(pts, list) or not pts or not all(isinstance(p, dict) for p in pts):
            raise _err("[[sweep.points]]", "must be a non-empty array of tables")
        names = []
        for i, p in enumerate(pts):
            for k in p:
                if k not in SPEC and k not in _POINT_ONLY:
                    raise _err(f"[[sweep.points]] #{i}", f"unknown scene key {k!r}")
                if k in fixed:
                    raise _err(f"[[sweep.points]] #{i} {k}", "is also in [sweep.set]")
                if k not in _POINT_ONLY and k not in names:
                    names.append(k)
            chain = p.get("chain", "main" if initial == "continue" else "")
            if "chain" in p and (initial != "continue" or not isinstance(chain, str) or not chain):
                raise _err(f"[[sweep.points]] #{i} chain",
                           "needs initial = 'continue' and a non-empty string")  # fmt: skip
            raw.append(({k: v for k, v in p.items() if k not in _POINT_ONLY}, chain))
        ids = [p.get("id") for p in pts]
        given = [x for x in ids if x is not None]
        if len(set(given)) != len(given):
            raise _err("[[sweep.points]] id", "ids must be unique")
        for x in given:
            if not (isinstance(x, str) and x and all(c.isalnum() or c in "-_." for c in x)):
                raise _err("[[sweep.points]] id", f"{x!r}: use letters, digits, '-', '_', '.'")
    # ------------------------------------------------------------------ model policy
    model = sw.get("model")
    if model is not None:
        SPEC["model"].check("[sweep] model", model)
        if "model" in names or "model" in fixed:
            raise _err("[sweep] model", "the model is also given in [sweep.set] or the points")
    elif not ("model" in names or "model" in fixed or base_model_explicit):
        model = "auto"
    # ------------------------------------------------------------------ scenes
    points: list[Point] = []
    chains: dict[str, list[str]] = {}
    for i, (params, chain) in enumerate(raw):
        pid = f"p{i:04d}"
        if "points" in sw and sw["points"][i].get("id"):
            pid = sw["points"][i]["id"]
        changes = {**fixed, **params, **_POINT_FIXED}
        if model is not None:
            changes["model"] = model
        if tau_end is not None:
            changes["tau_end"] = tau_end
        try:
            scene = base.replace(**changes)
        except ParameterError as exc:
            raise _err(f"point {pid} ({_fmt_params(params)})", str(exc)) from None
        scene.source = f"{source}#{pid}"
        prev = None
        step = 0
        if chain:
            members = chains.setdefault(chain, [])
            prev = members[-1] if members else None
            step = len(members)
            members.append(pid)
        points.append(Point(pid, i, params, scene, chain or pid, step, prev))
    seen_ids: set[str] = set()
    for pt in points:
        if pt.id in seen_ids:
            raise _err("[[sweep.points]] id", f"{pt.id!r} is used twice (ids p0000, ... are "
                                              "taken by points without an id)")  # fmt: skip
        seen_ids.add(pt.id)
    _plan(points, chains, comm)
    _check_chains(points, chains)
    group_size = sw.get("group_size")
    if group_size is None:
        group_size = 0 if any(p.scene["model"] in ("plate2d", "plate3d") for p in points) else 1
    elif isinstance(group_size, bool) or not isinstance(group_size, int) or group_size < 1:
        raise _err("[sweep] group_size", f"must be a positive integer, got {group_size!r}")
    return SweepSpec(
        source=source, points=points, names=names, initial=initial, chains=chains,
        tau_end=tau_end, settle=settle, format=fmt, group_size=group_size, out=out,
        keep_series=keep_series, fail_timeout=fail_timeout, error_estimate=error_estimate,
    )  # fmt: skip


def _fmt_params(params: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in params.items())


def _plan(points: list[Point], chains: dict[str, list[str]], comm=None) -> None:
    """Resolve model = "auto" with the planner (a chain shares the costliest plan)."""
    auto = [p for p in points if p.scene["model"] == "auto"]
    if not auto:
        return
    from fe_frog.analysis.planner import plan_scene

    plans = {}
    for p in auto:
        try:
            plans[p.id] = plan_scene(p.scene, comm=comm)
        except ParameterError as exc:
            raise _err(f"point {p.id} ({_fmt_params(p.params)}): planner", str(exc)) from None
    by_id = {p.id: p for p in points}
    groups = [[p.id] for p in auto if p.id not in {i for c in chains.values() for i in c}]
    groups += [[i for i in ids if i in plans] for ids in chains.values()]
    for ids in groups:
        if not ids:
            continue
        choice = max((plans[i] for i in ids), key=lambda pl: pl.predicted_solve_s).choice
        for i in ids:
            pt = by_id[i]
            src = pt.scene.source
            pt.scene = pt.scene.replace(**choice)
            pt.scene.source = src
            pt.planned = dict(choice)


def _check_chains(points: list[Point], chains: dict[str, list[str]]) -> None:
    by_id = {p.id: p for p in points}
    for name, ids in chains.items():
        first = by_id[ids[0]].scene
        for i in ids[1:]:
            sc = by_id[i].scene
            for k in _CHAIN_FIXED:
                if sc[k] != first[k]:
                    raise _err(
                        f"chain {name!r}",
                        f"point {i} changes {k} from {first[k]!r} to {sc[k]!r}; a continuation "
                        "chain keeps the discretization of its checkpoints fixed",
                    )


# --------------------------------------------------------------------------- files
def _dumps(obj) -> bytes:
    return (json.dumps(obj, indent=1, default=json_default, allow_nan=True) + "\n").encode()


def _write_record(path: Path, rec: dict) -> None:
    """A point's result, atomically (resume reads it whole or not at all).

    Not fsync'd: a record lost or truncated by a crash of the machine reads as missing
    (:func:`_read_record`), and resume computes that point again. The fsyncs cost as
    much as a 50 ms point's whole overhead budget.
    """
    atomic_write(path, _dumps(rec), durable=False)


def _read_record(path: Path) -> dict | None:
    """A finished point's record, or None if missing or incomplete."""
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if rec.get("schema") != SCHEMA or rec.get("status") not in ("completed", "failed"):
        return None
    return rec


def _manifest_mismatch(old: dict, new: dict) -> str | None:
    for k in ("names", "initial", "tau_end", "settle"):
        if old.get(k) != new.get(k):
            return f"{k} was {old.get(k)!r}, is now {new.get(k)!r}"
    po, pn = old.get("points", []), new.get("points", [])
    if len(po) != len(pn):
        return f"the sweep had {len(po)} points, now {len(pn)}"
    for a, b in zip(po, pn, strict=True):
        if a != b:
            pa, pb = _fmt_params(a["params"]), _fmt_params(b["params"])
            return f"point {b['id']} differs ({pa} -> {pb})"
    return None


# --------------------------------------------------------------------------- work units
@dataclass
class _Unit:
    key: str
    ids: list[str]  #: points to compute, in order
    start: str | None  #: id whose checkpoint the first point continues from
    broken: str | None = None  #: a failed predecessor: the points are recorded as not run


def _pending(spec: SweepSpec, pdir: Path, retry_failed: bool) -> tuple[list[_Unit], int]:
    """The work still to do, as units; and how many points are done."""
    recs = {p.id: _read_record(pdir / f"{p.id}.json") for p in spec.points}

    def done(pid: str) -> bool:
        rec = recs[pid]
        return rec is not None and not (retry_failed and rec["status"] == "failed")

    units: list[_Unit] = []
    n_done = 0
    seen: set[str] = set()
    for pt in spec.points:
        if pt.id in seen:
            continue
        ids = spec.chains.get(pt.chain, [pt.id])
        seen.update(ids)
        k = 0  # the first point to compute
        while k < len(ids) and done(ids[k]):
            k += 1
        broken = None
        if 0 < k < len(ids) and recs[ids[k - 1]]["status"] == "failed":
            broken = ids[k - 1]  # killed while recording the rest of a failed chain
        else:
            # walk back while the state to continue from is missing (e.g. deleted by hand)
            while 0 < k < len(ids) and not (pdir / f"{ids[k - 1]}.npz").is_file():
                k -= 1
        n_done += k
        if k < len(ids):
            key = f"u{spec.point(ids[k]).index:04d}"
            units.append(_Unit(key, ids[k:], ids[k - 1] if k > 0 else None, broken))
    return units, n_done


def _claim(claims: Path, unit: _Unit) -> bool:
    try:
        fd = os.open(claims / unit.key, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        return False
    os.write(fd, f"{os.getpid()}\n".encode())
    os.close(fd)
    return True


# --------------------------------------------------------------------------- progress
class _Progress:
    """Points done/total and an ETA on world rank 0, from the point files on disk."""

    def __init__(self, spec: SweepSpec, pdir: Path, done0: set[str], *, tty: bool) -> None:
        self.spec, self.pdir, self.tty = spec, pdir, tty
        self.total = len(spec.points)
        self.seen = set(done0)
        self.start_done = len(done0)
        self.t0 = time.perf_counter()
        self._last = 0.0

    def poll(self, *, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self._last < 0.5:
            return
        self._last = now
        try:
            names = {p.name[:-5] for p in self.pdir.glob("*.json")}
        except OSError:
            return
        new = sorted((names - self.seen) & set(self.spec._by_id),
                     key=lambda i: self.spec.point(i).index)  # fmt: skip
        for pid in new:
            self.seen.add(pid)
            rec = _read_record(self.pdir / f"{pid}.json")
            if rec is None:
                self.seen.discard(pid)
                continue
            if not self.tty:
                print(self._line(pid, rec), flush=True)
        if self.tty:
            sys.stdout.write("\r" + self._status() + "   ")
            sys.stdout.flush()

    def _eta(self) -> str:
        n_new = len(self.seen) - self.start_done
        left = self.total - len(self.seen)
        if n_new <= 0 or left <= 0:
            return "--"
        return _hms((time.perf_counter() - self.t0) / n_new * left)

    def _status(self) -> str:
        d = len(self.seen)
        bar = "#" * int(30 * d / self.total) + "." * (30 - int(30 * d / self.total))
        return f"[{bar}] {d}/{self.total} points, ETA {self._eta()}"

    def _line(self, pid: str, rec: dict) -> str:
        pt = self.spec.point(pid)
        what = rec.get("regime") if rec["status"] == "completed" else f"FAILED: {rec.get('error')}"
        per = f", T = {rec['period']:.5g}" if rec.get("period") else ""
        if rec.get("settle") and not rec["settle"]["settled"]:
            per += f", not settled after tau = {rec['settle']['tau_run']:g}"
        return (f"[{len(self.seen):{len(str(self.total))}d}/{self.total}] {pid} "
                f"{_fmt_params(pt.params)}: {what}{per} ({rec.get('wall_s', 0):.1f} s, "
                f"group {rec.get('group')}) ETA {self._eta()}")  # fmt: skip

    def close(self) -> None:
        self.poll(force=True)
        if self.tty:
            sys.stdout.write("\n")
            sys.stdout.flush()


def _hms(s: float) -> str:
    s = round(s)
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


# --------------------------------------------------------------------------- one point
def _collect(model, duration: float, tick, rows: list) -> None:
    """Advance ``model`` by ``duration``, appending (tau, z, zdot, p, theta_wall, stick)."""
    n = 0
    for info in model.evolve(tau_end=model.tau + duration):
        rows.append((info.tau, info.z, info.zdot, info.p, info.theta_wall, info.stick,
                     info.contact))  # fmt: skip
        n += 1
        if tick is not None and n % 256 == 0:
            tick()


def _diagnose(rows: list, model, scene: Scene, tail_fraction: float) -> dict:
    from fe_frog.analysis.diagnostics import diagnose

    a = np.array([r[:5] for r in rows], float)
    stick = np.array([r[5] for r in rows], bool) if model.set_valued else None
    on = np.array([r[6] for r in rows], bool)
    return diagnose(a[:, 0], a[:, 2], a[:, 3], a[:, 4], stick, eps0=scene.friction.eps0,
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
) -> tuple[dict, list, dict]:
    """Integrate one point; returns (diagnostics, analysed rows, run info).

    A point from rest includes its initial sample in the history, as ``fe-frog run``
    does; a continued point starts after its predecessor's last sample.
    """
    from fe_frog.engine.coupler import RunStopped

    rows: list = []
    if from_rest:
        i0 = model.info(0.0, milestone=True)
        rows.append((i0.tau, i0.z, i0.zdot, i0.p, i0.theta_wall, i0.stick, i0.contact))
    info: dict = {"tau_start": model.tau}
    steps0 = model.counters.steps
    stopped = None
    rule = spec.settle
    try:
        if rule is None:
            _collect(model, pt.scene["tau_end"], tick, rows)
            diag = _diagnose(rows, model, pt.scene, tail_fraction=0.4) if len(rows) > 2 else {}
        else:
            prev, run, settled = None, 0.0, False
            while run < rule.tau_max * (1 - 1e-12):
                chunk = min(rule.chunk, rule.tau_max - run)
                rows_c: list = []
                _collect(model, chunk, tick, rows_c)
                run += chunk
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
    """Group-wide success flag with a timeout (see the module docstring)."""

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
              group: int, tick) -> None:  # fmt: skip
    """Run the points of a unit in order on the group communicator (collective)."""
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
        ok, err, diag, rows, info = True, None, {}, [], {}
        try:
            model = make_model(gcomm, pt.scene)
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
            if spec.keep_series and rows:
                _write_series(pdir / f"{pid}.csv", rows, pt.scene["series_dtau"])
            _write_record(pdir / f"{pid}.json", rec)
        if rec["status"] != "completed":
            broken = pid
        start = ck


def _point_estimate(pt: Point, rec: dict, rows: list, diag: dict, info: dict, model,
                    solve_s: float) -> dict:  # fmt: skip
    """A point's ``error_estimate`` (:mod:`fe_frog.analysis.error_estimate`), from rest only."""
    from fe_frog.analysis import error_estimate as ee
    sc = pt.scene
    if rec["status"] != "completed" or not rows:
        return ee.unavailable(f"the point did not complete ({rec['status']})")
    if pt.prev or info.get("settle"):
        return ee.unavailable("continued or settled points have no companions from rest")
    if sc["model"] not in ("fe", "modal", "lumped"):
        return ee.unavailable(f"model = {sc['model']!r} has no companion model")
    a = np.array([r[:5] for r in rows], float)
    stick = np.array([r[5] for r in rows], bool) if model.set_valued else None
    q = ee.quantities_of(diag, {"zdot": a[-1, 2], "p": a[-1, 3]})
    events = ee.events_per_cycle(a[:, 0], a[:, 2], stick, diag, sc.friction.eps0)
    return ee.estimate_errors(
        sc.replace(error_estimate=True), q, regime=diag.get("regime"), events=events,
        dt_fixed=None if sc["adaptive"] else sc["dt"], solve_s=solve_s,
        modes=sc["modes"] if sc["model"] == "modal" else None,
    )  # fmt: skip


def _write_series(path: Path, rows: list, every: float) -> None:
    out = []
    last = -math.inf
    for r in rows:
        if r[0] - last >= every * (1 - 1e-9) or r is rows[-1]:
            out.append([*(float(x) for x in r[:5]), int(r[5])])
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
        spec: the validated sweep (:func:`load_sweep`).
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
    # An exception escaping here is not collective (a failed write, say): it propagates
    # without freeing the communicators (that is collective) and the CLI aborts the job.
    while True:
        unit = None
        if gcomm.rank == 0:
            unit = next((u for u in units if _claim(claims, u)), None)
        if gcomm.size > 1:
            unit = gcomm.bcast(unit, root=0)
        if unit is None:
            break
        _run_unit(gcomm, agree, unit, spec, pdir, token, color, tick)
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
        table = assemble_table(spec, out)
        recs = [_read_record(pdir / f"{p.id}.json") for p in spec.points]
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


def _prepare(out: Path, spec: SweepSpec, *, resume: bool):
    """Create the directory, take its lock, check or write the manifest (rank 0)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "points").mkdir(exist_ok=True)
    lock = open(out / ".sweep.lock", "w")  # held for the whole sweep
    try:
        fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        lock.close()
        raise ParameterError(f"sweep: another fe-frog sweep is running in {out}") from None
    man_path = out / "sweep.json"
    new = json.loads(_dumps(spec.manifest()))
    if not man_path.is_file() and any((out / "points").glob("*.json")):
        lock.close()
        raise ParameterError(
            f"sweep: {out}/points holds results but no sweep.json says of which sweep; "
            "use another --out"
        )
    if man_path.is_file():
        try:
            old = json.loads(man_path.read_text())
        except ValueError:
            old = None
        has_results = any((out / "points").glob("*.json"))
        if old is not None and has_results:
            if not resume:
                lock.close()
                raise ParameterError(
                    f"sweep: {out} already holds results of a sweep; use --resume to continue "
                    "it, or another --out"
                )
            why = _manifest_mismatch(old, new)
            if why:
                lock.close()
                raise ParameterError(
                    f"sweep: {out} holds a different sweep ({why}); use another --out"
                )
    atomic_write(man_path, _dumps(new))
    return lock


# --------------------------------------------------------------------------- the table
#: Table columns after the varied parameters.
COLUMNS = (
    "status", "regime", "period", "period_std", "cycles", "zdot_amp", "zdot_max", "zdot_min",
    "p_amp", "p_max", "p_min", "theta_wall_max", "theta_wall_min", "zdot_mean", "p_mean",
    "stick_fraction", "model", "cells", "degree", "modes", "scheme", "dt", "planned",
    "initial", "from", "chain", "step", "settled", "tau_start", "tau_end", "steps", "error",
    "wall_s", "group", "period_err", "zdot_max_err", "p_max_err", "p_min_err",
    "zdot_final_err", "p_final_err", "err_reliable",
)  # fmt: skip


def _row(spec: SweepSpec, pt: Point, rec: dict | None) -> dict:
    row: dict[str, Any] = {"id": pt.id}
    row.update({k: _resolved(pt, k) for k in spec.names})
    if rec is None:
        row.update({k: None for k in COLUMNS if k not in spec.names})
        row["status"] = "missing"
        return row
    amp = rec.get("amplitudes") or {}
    sc = pt.scene
    vals = {
        "status": rec["status"], "regime": rec.get("regime"), "period": rec.get("period"),
        "period_std": rec.get("period_std"), "cycles": rec.get("cycles"),
        "zdot_max": amp.get("zdot_max"), "zdot_min": amp.get("zdot_min"),
        "p_max": amp.get("p_max"), "p_min": amp.get("p_min"),
        "theta_wall_max": amp.get("theta_wall_max"), "theta_wall_min": amp.get("theta_wall_min"),
        "zdot_mean": rec.get("zdot_mean"), "p_mean": rec.get("p_mean"),
        "stick_fraction": rec.get("stick_fraction"), "model": sc["model"],
        "cells": sc["cells"] if sc["model"] in ("fe", "plate2d") else None,
        "degree": sc["degree"] if sc["model"] in ("fe", "plate2d") else None,
        "modes": sc["modes"] if sc["model"] == "modal" else None,
        "scheme": sc["scheme"], "dt": sc["dt"], "planned": bool(rec.get("planned")),
        "initial": rec.get("initial"), "from": rec.get("from"), "chain": rec.get("chain"),
        "step": rec.get("step"), "settled": (rec.get("settle") or {}).get("settled"),
        "tau_start": rec.get("tau_start"), "tau_end": rec.get("tau_end"),
        "steps": rec.get("steps"), "error": rec.get("error"), "wall_s": rec.get("wall_s"),
        "group": rec.get("group"),
    }  # fmt: skip
    est = rec.get("error_estimate") or {}
    for q in ("period", "zdot_max", "p_max", "p_min", "zdot_final", "p_final"):
        vals[f"{q}_err"] = (est.get(q) or {}).get("absolute")
    vals["err_reliable"] = est.get("reliable") if est.get("method", "none") != "none" else None
    if vals["zdot_max"] is not None and vals["zdot_min"] is not None:
        vals["zdot_amp"] = vals["zdot_max"] - vals["zdot_min"]
    if vals["p_max"] is not None and vals["p_min"] is not None:
        vals["p_amp"] = vals["p_max"] - vals["p_min"]
    row.update({k: vals.get(k) for k in COLUMNS if k not in spec.names})
    return row


def _resolved(pt: Point, name: str):
    """The value of a varied key at a point: as given, else as the scene resolves it."""
    if name in pt.params:
        return pt.params[name]
    if name in ("eps1", "Bi", "m0", "gamma"):
        return pt.scene.groups[name]
    return pt.scene.values[name]


def assemble_table(spec: SweepSpec, out_dir: str | Path) -> Path:
    """(Re)build ``DIR/sweep.csv`` (or ``.parquet``) from the point files (rank 0 only)."""
    out = Path(out_dir)
    rows = [_row(spec, p, _read_record(out / "points" / f"{p.id}.json")) for p in spec.points]
    path = out / spec.table_name
    if spec.format == "parquet":
        import io

        import pyarrow as pa
        import pyarrow.parquet as pq

        buf = io.BytesIO()
        pq.write_table(pa.Table.from_pylist(rows), buf)
        atomic_write(path, buf.getvalue())
        return path
    cols = ["id", *spec.names, *(c for c in COLUMNS if c not in spec.names)]
    return write_csv(path, cols, ([r.get(c) for c in cols] for r in rows))


def read_table(path: str | Path) -> list[dict]:
    """The rows of a sweep table (CSV or Parquet) as dicts; numbers parsed, empty -> None."""
    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pylist()
    out = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            out.append({k: _parse(v) for k, v in r.items()})
    return out


def _parse(v: str):
    if v == "":
        return None
    if v in ("true", "false"):
        return v == "true"
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v
