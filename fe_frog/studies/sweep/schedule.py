"""The work still to do, as units, and claiming a unit for a group.

A unit is a continuation chain (from its last finished point on) or an independent
point. A group's rank 0 claims the next free unit, in file order, by creating a claim
file atomically (``O_CREAT | O_EXCL``): there is no scheduler rank.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from fe_frog.studies.sweep.records import _read_record
from fe_frog.studies.sweep.spec import SweepSpec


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
