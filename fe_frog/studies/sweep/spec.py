"""A sweep file read and checked: its keys, the settle rule, the points and their chains.

:func:`load_sweep` and :func:`sweep_from_dict` turn a ``[sweep]`` table (the format is
described in :mod:`fe_frog.studies.sweep`) into a :class:`SweepSpec`: every point's
scene validated, ``model = "auto"`` resolved by the planner (a chain shares the costliest
plan), each continuation chain checked to keep its discretization fixed. Rejected input
raises :class:`~fe_frog.core.parameters.ParameterError`, naming the key and the point.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from fe_frog.config.scene import SPEC, Scene
from fe_frog.core.inputfiles import read_toml
from fe_frog.core.parameters import ParameterError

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
    """A validated sweep (see :mod:`fe_frog.studies.sweep`)."""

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
    """Read and validate a sweep file (see :mod:`fe_frog.studies.sweep`).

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


#: the keys the planner's choice and predicted cost do not read (only its warnings do, and
#: a sweep keeps neither): 1-D points that differ in nothing else share one plan
PLAN_FREE_KEYS = ("eps1", "m0", "gamma")


def _plan_key(scene) -> tuple | None:
    """What the plan of a 1-D scene depends on (None: a plate scene, planned alone)."""
    from fe_frog.analysis.tiers import is_plate_scene

    if is_plate_scene(scene):  # a plate tier sets groups of its own (the κ-scaled layer)
        return None
    v = scene.values
    return (tuple((k, repr(v[k])) for k in sorted(v) if k not in PLAN_FREE_KEYS),
            tuple(sorted(scene.explicit)))  # fmt: skip


def _plan(points: list[Point], chains: dict[str, list[str]], comm=None) -> None:
    """Resolve model = "auto" with the planner (a chain shares the costliest plan)."""
    auto = [p for p in points if p.scene["model"] == "auto"]
    if not auto:
        return
    from fe_frog.analysis.planner import plan_scene
    from fe_frog.run import lift_off_samples

    plans, made = {}, {}
    for p in auto:
        key = _plan_key(p.scene)
        try:
            if key is None or key not in made:
                # collective: every rank, same points
                plan = plan_scene(p.scene, comm=comm, lift_off=lift_off_samples)
                if key is not None:
                    made[key] = plan
            plans[p.id] = plan if key is None else made[key]
        except ParameterError as exc:
            raise _err(f"point {p.id} ({_fmt_params(p.params)}): planner", str(exc)) from None
    by_id = {p.id: p for p in points}
    groups = [[p.id] for p in auto if p.id not in {i for c in chains.values() for i in c}]
    groups += [[i for i in ids if i in plans] for ids in chains.values()]
    from fe_frog.analysis.planner import PLANNED_KEYS

    shared_keys = (*PLANNED_KEYS, "adaptive")
    for ids in groups:
        if not ids:
            continue
        tiers = {(plans[i].tier or {}).get("tier") for i in ids}
        if len(tiers) > 1:  # the inexact layer for some points only: the chain keeps the plate
            for i in ids:
                if plans[i].tier is not None and not plans[i].tier["exact"]:
                    plans[i] = plan_scene(by_id[i].scene, comm=comm)  # no hook: the plate tier
        costliest = max((plans[i] for i in ids), key=_cost).choice
        shared = {k: v for k, v in costliest.items() if k in shared_keys}
        # a sized plate tier's in-plane mesh (analysis/plate_sizing.py): the finest of the chain
        for k, pick in (("mesh_nz", max), ("mesh_ny", max), ("mesh_h", min),
                        ("mesh_h_corner", min), ("mesh_h_wall", min)):  # fmt: skip
            vals = [plans[i].choice[k] for i in ids if k in plans[i].choice]
            if vals:
                shared[k] = pick(vals)
        for i in ids:
            pt = by_id[i]
            # the discretization is the chain's; what a plate tier sets (the κ-scaled E1 and
            # groups of the 1-D layer, docs/plate3d.md) is each point's own physics
            own = {k: v for k, v in plans[i].choice.items() if k not in shared_keys}
            choice = {**own, **shared}
            src = pt.scene.source
            pt.scene = pt.scene.replace(**choice)
            pt.scene.source = src
            pt.planned = dict(choice)


def _cost(plan) -> float:
    """A plan's predicted solve time; a plate tier has none: its work, cells × steps."""
    if math.isfinite(plan.predicted_solve_s):
        return plan.predicted_solve_s
    sc = plan.scene
    cells = sc["cells"] * (sc["mesh_nz"] or 1) * (sc["mesh_ny"] or 1)
    return cells * sc["tau_end"] / sc["dt"]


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
