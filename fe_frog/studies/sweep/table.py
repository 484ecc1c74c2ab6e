"""The sweep table: one row per point, assembled from the point records, and its reader.

``DIR/sweep.csv`` (or ``.parquet``) has the point id, the varied keys and
:data:`COLUMNS`: the regime, period and amplitudes, the discretization, the continuation
and settle information, the error bars when measured.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from fe_frog.output.series import atomic_write, write_csv
from fe_frog.studies.sweep.records import _read_record
from fe_frog.studies.sweep.spec import Point, SweepSpec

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


def assemble_table(spec: SweepSpec, out_dir: str | Path, records: list | None = None) -> Path:
    """(Re)build ``DIR/sweep.csv`` (or ``.parquet``) from the point files (rank 0 only).

    ``records``: the points' records, in the order of ``spec.points``, already read
    (:func:`~fe_frog.studies.sweep.records._read_record`); default: read them here.
    """
    out = Path(out_dir)
    if records is None:
        records = [_read_record(out / "points" / f"{p.id}.json") for p in spec.points]
    rows = [_row(spec, p, rec) for p, rec in zip(spec.points, records, strict=True)]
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
