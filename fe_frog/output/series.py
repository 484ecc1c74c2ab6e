"""Writers (CSV, XDMF, JSON, checkpoints) as context managers, and a run reader.

Every CSV table of the package goes through :class:`CsvWriter` (the stdlib :mod:`csv`
module: RFC 4180 quoting, one line feed per row) and :func:`csv_cell`: floats as their
shortest round-trip ``repr`` (``nan``, ``inf``), so the parsed numbers are the values
written; booleans as ``true``/``false``; None as an empty cell.

Only rank 0 writes the small files (CSV, JSON, PNG, checkpoint); the XDMF file is
written collectively. Files that are complete only at the end (JSON, checkpoint) are
written to a temporary name and renamed atomically, so no half-written file is ever
left behind; the CSV is appended in whole lines and flushed at every output time.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = [
    "CHECKPOINT_VERSION",
    "SCHEMA_VERSION",
    "SERIES_COLUMNS",
    "CsvWriter",
    "Run",
    "SeriesWriter",
    "atomic_write",
    "csv_cell",
    "csv_text",
    "json_default",
    "load_run",
    "write_csv",
    "write_json",
    "write_records",
]

SCHEMA_VERSION = 1
CHECKPOINT_VERSION = 2

#: (CSV header, unit, how to get it from a StepInfo and the scales)
SERIES_COLUMNS: list[tuple[str, str]] = [
    ("tau", "-"),
    ("z", "-"),
    ("zdot", "-"),
    ("p", "-"),
    ("theta_wall", "-"),
    ("friction_force", "-"),
    ("applied_force", "-"),
    ("F", "-"),
    ("stick", "-"),
    ("dt", "-"),
    ("energy_residual", "-"),
    ("t [s]", "s"),
    ("Z [m]", "m"),
    ("V [m/s]", "m/s"),
    ("P [Pa]", "Pa"),
    ("T_wall [K]", "K"),
    ("friction_stress [Pa]", "Pa"),
    ("applied_stress [Pa]", "Pa"),
    ("contact", "-"),
    ("gap", "-"),
]
SERIES_UNITS = {
    "tau": "tau = t / t*",
    "z": "z = Z / L",
    "zdot": "zdot = V / v*",
    "p": "p = P / P*",
    "theta_wall": "theta(±1) = T_wall / T0",
    "friction_force": "eps1 F(zdot) p, the friction term of eq. (14)",
    "applied_force": "eps1 m0 h_F, the drive term of eq. (14)",
    "F": "friction coefficient F(zdot) (in stick: the static value that balances)",
    "stick": "1 while the set-valued law sticks",
    "dt": "step that ended at this row",
    "energy_residual": "(∫θ − ∫θ0 − W_friction − Q_walls) / scale, discrete energy balance",
    "t [s]": "time",
    "Z [m]": "displacement",
    "V [m/s]": "velocity",
    "P [Pa]": "contact pressure",
    "T_wall [K]": "wall temperature rise T1(±L)",
    "friction_stress [Pa]": "2 f P: friction force of both walls per contact area",
    "applied_stress [Pa]": "F* h_F: drive per contact area",
    "contact": "1 while the plate touches the walls, 0 while the contact is open (unilateral)",
    "gap": "gap at each wall while the contact is open, by U* = L alpha1 T0 (1+nu1)/(1-nu1)",
}


def series_row(info, scales: dict[str, float]) -> list[float]:
    """One CSV row (non-dimensional then SI) from a StepInfo."""
    ts, vs, Ps, L, T0 = (scales[k] for k in ("t_star", "v_star", "P_star", "L", "T0"))
    return [
        info.tau,
        info.z,
        info.zdot,
        info.p,
        info.theta_wall,
        info.friction_force,
        info.applied_force,
        info.F,
        1.0 if info.stick else 0.0,
        info.dt,
        info.energy_residual,
        info.tau * ts,
        info.z * L,
        info.zdot * vs,
        info.p * Ps,
        info.theta_wall * T0,
        2.0 * info.F * info.p * Ps,
        info.applied_force / scales["eps1"] * 2.0 * Ps if scales["eps1"] else 0.0,
        1.0 if getattr(info, "contact", True) else 0.0,
        getattr(info, "gap", 0.0),
    ]


def csv_cell(value: Any) -> str:
    """The text of one CSV cell (before the csv module's quoting).

    Floats (also NumPy's) are written as ``repr``, the shortest text that parses back to
    the same double (``nan``, ``inf``, ``-inf`` when not finite); booleans as ``true`` /
    ``false``; None as an empty cell; anything else as ``str``.
    """
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, float | np.floating):
        return repr(float(value))
    return str(value)


class CsvWriter:
    """Rows of one table written to an open text file with the stdlib :mod:`csv` module.

    Args:
        fh: a text stream, opened with ``newline=""``.
        header: column names, written first (None: no header, e.g. appending).
    """

    def __init__(self, fh: IO[str], header: Sequence[str] | None = None) -> None:
        self._writer = csv.writer(fh, lineterminator="\n")
        if header is not None:
            self._writer.writerow(header)

    def writerow(self, row: Iterable[Any]) -> None:
        """Write one row (cells as :func:`csv_cell`)."""
        self._writer.writerow([csv_cell(v) for v in row])

    def writerows(self, rows: Iterable[Iterable[Any]]) -> None:
        """Write several rows."""
        for row in rows:
            self.writerow(row)


def csv_text(header: Sequence[str], rows: Iterable[Iterable[Any]]) -> str:
    """The whole CSV table as text (header line first)."""
    buf = io.StringIO(newline="")
    CsvWriter(buf, header).writerows(rows)
    return buf.getvalue()


def write_csv(path: str | Path, header: Sequence[str], rows: Iterable[Iterable[Any]]) -> Path:
    """Write a CSV table atomically (:func:`atomic_write`); returns the path."""
    path = Path(path)
    atomic_write(path, csv_text(header, rows).encode())
    return path


def write_records(path: str | Path, rows: Sequence[dict],
                  keys: Sequence[str] | None = None) -> Path:  # fmt: skip
    """Write a table of dict rows (one per line) with :func:`write_csv`; returns the path.

    ``keys``: the columns, in order (default: every key of the rows, first seen first); a
    key a row lacks is an empty cell.
    """
    keys = list(keys) if keys is not None else list(dict.fromkeys(k for r in rows for k in r))
    return write_csv(path, keys, ([r.get(k) for k in keys] for r in rows))


class SeriesWriter:
    """The time-series CSV (rank 0 only; other ranks hold nothing).

    Args:
        path: the CSV file.
        scales: t*, v*, P*, L, T0 and eps1 for the SI columns.
        every: minimum τ spacing of rows (0: every step); output times always get a row.
        keep_rows: rows of an earlier run to keep (restart into the same file).
        active: False on ranks other than 0.
    """

    def __init__(
        self,
        path: Path,
        scales: dict[str, float],
        *,
        every: float = 0.0,
        keep_rows: list[str] | None = None,
        active: bool = True,
    ) -> None:
        self.path = Path(path)
        self.scales = scales
        self.every = every
        self.active = active
        self.rows = 0
        self._last_tau = -math.inf
        self._buf: list[list[float]] = []
        self._fh = None
        self._csv: CsvWriter | None = None
        if active:
            self._fh = self.path.open("w", newline="")
            self._csv = CsvWriter(self._fh, [name for name, _ in SERIES_COLUMNS])
            for line in keep_rows or []:  # lines of the earlier file, copied as they are
                self._fh.write(line if line.endswith("\n") else line + "\n")
                self.rows += 1
            if keep_rows:
                self._last_tau = float(keep_rows[-1].split(",", 1)[0])
            self._fh.flush()

    def __enter__(self) -> SeriesWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def write(self, info) -> None:
        """Add a row (subject to ``every``)."""
        if not self.active:
            return
        if info.milestone or info.event or info.tau - self._last_tau >= self.every * (1 - 1e-9):
            self._buf.append([float(x) for x in series_row(info, self.scales)])
            self.rows += 1
            self._last_tau = info.tau
        if info.milestone:
            self.flush()

    def flush(self) -> None:
        """Write buffered rows out, in one write.

        The rows hold floats only, whose cells (:func:`csv_cell`: ``repr``) never need
        quoting, so they are joined here as the csv module would write them.
        """
        if self._fh is not None and self._buf:
            self._fh.write("".join(",".join(map(repr, row)) + "\n" for row in self._buf))
            self._buf.clear()
            self._fh.flush()

    def close(self) -> None:
        """Flush and close."""
        if self._fh is not None:
            self.flush()
            self._fh.close()
            self._fh = None


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: Path, data: bytes, *, durable: bool = True) -> None:
    """Write ``data`` to ``path`` atomically (temporary file, rename), and durably (fsync).

    A reader sees either the old file or the whole new one, also after a crash of the
    process. ``durable`` adds the fsyncs that make this hold after a crash of the machine
    too; a file rewritten often (the checkpoint at every output time) skips them until
    its last write.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        if durable:
            os.fsync(f.fileno())
    os.replace(tmp, path)
    if durable:
        _fsync_dir(path.parent)


def json_default(obj):
    """JSON encoding of NumPy scalars and arrays, complex numbers ([re, im]) and paths."""
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def write_json(path: Path, data: Any, *, indent: int = 2) -> None:
    """Write JSON atomically and durably (:func:`atomic_write`)."""
    atomic_write(path, (json.dumps(data, indent=indent, default=json_default) + "\n").encode())


def xdmf_times(path: Path) -> list[float]:
    """Time values stored in an XDMF file (empty if it does not exist)."""
    path = Path(path)
    if not path.is_file():
        return []
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError:
        return []
    return sorted({float(t.get("Value")) for t in root.iter("Time")})


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Read a series CSV into a dict of arrays keyed by the header names."""
    path = Path(path)
    with path.open() as fh:
        header = fh.readline().rstrip("\n").split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if data.size == 0:
        data = np.zeros((0, len(header)))
    return {name: data[:, i] for i, name in enumerate(header)}


@dataclass
class Run:
    """A run directory loaded back: ``series`` (column -> array) and ``summary``."""

    path: Path
    series: dict[str, np.ndarray]
    summary: dict

    @property
    def regime(self) -> str | None:
        """The detected regime."""
        return self.summary.get("diagnostics", {}).get("regime")

    def fields(self, name: str = "theta") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(times, x, values[time, node]) of a field in fields.xdmf, nodes sorted by x."""
        import h5py

        h5 = self.path / "fields.h5"
        with h5py.File(h5, "r") as f:
            x = f["Mesh/mesh/geometry"][:, 0]
            group = f[f"Function/{name}"]
            keys = sorted(group.keys(), key=_time_key)
            vals = np.array([group[k][:, 0] for k in keys])
        order = np.argsort(x)
        times = np.array([_time_key(k) for k in keys])
        if vals.shape[1] == x.size:
            vals = vals[:, order]
        return times, x[order], vals


def _time_key(k: str) -> float:
    return float(re.sub(r"_", ".", k))


def load_run(path: str | Path) -> Run:
    """Load a run directory written by ``fe-frog run``."""
    path = Path(path)
    summary_path = path / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    series = read_csv(path / "timeseries.csv")
    return Run(path=path, series=series, summary=summary)
