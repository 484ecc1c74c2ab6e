"""The progress display of a sweep on world rank 0: points done/total and an ETA.

It reads the point records on disk, so it sees the points of every group: one line per
finished point, or a single updating line when stdout is a tty.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from fe_frog.studies.sweep.records import _read_record
from fe_frog.studies.sweep.spec import SweepSpec, _fmt_params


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
