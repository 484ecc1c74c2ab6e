"""The sweep directory on disk: its lock, the manifest and the point records.

``DIR/sweep.json`` (the manifest) says which sweep a directory holds, so that a resume
with a different sweep is refused; ``DIR/points/<id>.json`` is a finished point's
record, written atomically, so a record read whole means a finished point.
"""

from __future__ import annotations

import fcntl
import json
from pathlib import Path

from fe_frog.core.parameters import ParameterError
from fe_frog.output.series import atomic_write, json_default
from fe_frog.studies.sweep.spec import SCHEMA, SweepSpec, _fmt_params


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
