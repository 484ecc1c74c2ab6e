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
``DIR/points/<id>.json`` (the result), each to a temporary file that is renamed (the
checkpoint fsync'd first; the record not: one lost or torn by a crash of the machine
reads as missing and is computed again). A JSON file read whole therefore means a
finished point. Started again with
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

**What the points share.** A point's steps come back as arrays (no Python object per
step); the FE points of one discretization share its set-up (mesh, forms, band
operators: :class:`fe_frog.models.fe.banded.Setups`), and 1-D points that differ only
in eps1, m0, gamma share one plan (:data:`~fe_frog.studies.sweep.spec.PLAN_FREE_KEYS`).
None of it changes a result; ``benchmarks/sweep_overhead.py`` measures what is left.

**Progress** is shown by world rank 0: one line per finished point (any group's),
with points done/total and an ETA, or a single updating line when stdout is a tty.

**Where it lives.** :mod:`~fe_frog.studies.sweep.spec` reads and checks the sweep
file; :mod:`~fe_frog.studies.sweep.records` keeps the directory (lock, manifest, point
records); :mod:`~fe_frog.studies.sweep.schedule` cuts the work into units and claims
them; :mod:`~fe_frog.studies.sweep.progress` shows the progress;
:mod:`~fe_frog.studies.sweep.runner` runs the points and the sweep; and
:mod:`~fe_frog.studies.sweep.table` assembles and reads the table. Every name is
importable from this package.
"""

from __future__ import annotations

from fe_frog.studies.sweep.progress import _hms as _hms
from fe_frog.studies.sweep.progress import _Progress as _Progress
from fe_frog.studies.sweep.records import _dumps as _dumps
from fe_frog.studies.sweep.records import _manifest_mismatch as _manifest_mismatch
from fe_frog.studies.sweep.records import _prepare as _prepare
from fe_frog.studies.sweep.records import _read_record as _read_record
from fe_frog.studies.sweep.records import _write_record as _write_record
from fe_frog.studies.sweep.runner import _Agreement as _Agreement
from fe_frog.studies.sweep.runner import _amp as _amp
from fe_frog.studies.sweep.runner import _base_record as _base_record
from fe_frog.studies.sweep.runner import _collect as _collect
from fe_frog.studies.sweep.runner import _diagnose as _diagnose
from fe_frog.studies.sweep.runner import _fill as _fill
from fe_frog.studies.sweep.runner import _point_estimate as _point_estimate
from fe_frog.studies.sweep.runner import _run_model as _run_model
from fe_frog.studies.sweep.runner import _run_unit as _run_unit
from fe_frog.studies.sweep.runner import _settled as _settled
from fe_frog.studies.sweep.runner import _write_series as _write_series
from fe_frog.studies.sweep.runner import run_sweep
from fe_frog.studies.sweep.schedule import _claim as _claim
from fe_frog.studies.sweep.schedule import _pending as _pending
from fe_frog.studies.sweep.schedule import _Unit as _Unit
from fe_frog.studies.sweep.spec import _CHAIN_FIXED as _CHAIN_FIXED
from fe_frog.studies.sweep.spec import _POINT_FIXED as _POINT_FIXED
from fe_frog.studies.sweep.spec import _POINT_ONLY as _POINT_ONLY
from fe_frog.studies.sweep.spec import _SWEEP_KEYS as _SWEEP_KEYS
from fe_frog.studies.sweep.spec import SCHEMA as SCHEMA
from fe_frog.studies.sweep.spec import (
    Point,
    SettleRule,
    SweepSpec,
    load_sweep,
    sweep_from_dict,
)
from fe_frog.studies.sweep.spec import _check_chains as _check_chains
from fe_frog.studies.sweep.spec import _err as _err
from fe_frog.studies.sweep.spec import _explicit_model as _explicit_model
from fe_frog.studies.sweep.spec import _fmt_params as _fmt_params
from fe_frog.studies.sweep.spec import _plan as _plan
from fe_frog.studies.sweep.table import COLUMNS as COLUMNS
from fe_frog.studies.sweep.table import _parse as _parse
from fe_frog.studies.sweep.table import _resolved as _resolved
from fe_frog.studies.sweep.table import _row as _row
from fe_frog.studies.sweep.table import (
    assemble_table,
    read_table,
)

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
