"""Continuation in ε1 by time stepping: the hysteresis window of the subcritical Hopf.

Two chains of runs, one with ε1 increasing (from below ε̃, starting from rest) and one
with ε1 decreasing (from above ε̃, from rest), each point starting from the previous
point's full checkpointed state (θ at two time levels, ż, z, p, the step history). Every
point runs until its attractor settles (:class:`fe_frog.studies.sweep.SettleRule`): a
stationary state that does not grow, or a cycle whose amplitude and period repeat.
The chains are an ordinary sweep (:mod:`fe_frog.studies.sweep`, ``initial = "continue"``), so
they run in parallel on two ranks and can be resumed.

In case 4 the upward chain stays on the stationary state up to ε̃ (and beyond it
until the linear growth, σ = Re s1 ∝ ε1 − ε̃, has amplified the round-off left by the
previous point: a slow "delayed" jump), and the downward chain stays on the
stick-slip cycle down to the fold of cycles near ε1 ≈ 436 (docs/bifurcation.md).
"""

from __future__ import annotations

import math
from pathlib import Path

from fe_frog.studies.sweep import SweepSpec, read_table, run_sweep, sweep_from_dict

__all__ = ["DEFAULT_EPS", "classify", "hysteresis_edges", "hysteresis_spec", "run_hysteresis"]

#: ε1 values of the default continuation: refined near the fold (≈ 436) and ε̃ (586.5).
DEFAULT_EPS = (
    380.0, 400.0, 420.0, 430.0, 434.0, 436.0, 437.0, 438.0, 440.0, 450.0, 470.0, 500.0,
    530.0, 560.0, 575.0, 580.0, 585.0, 590.0, 595.0, 600.0, 620.0, 650.0, 700.0, 760.0,
    820.0,
)  # fmt: skip

#: The default settle rule of the continuation (see docs/bifurcation.md for settle times).
DEFAULT_SETTLE = {"chunk": 50.0, "rtol": 1e-3, "atol": 1e-6, "tau_max": 2000.0}


def hysteresis_spec(
    eps_values=DEFAULT_EPS,
    *,
    scene: dict | None = None,
    settle: dict | None = None,
    model: str = "modal",
) -> SweepSpec:
    """The sweep of the two chains (``up``: increasing ε1, ``down``: decreasing).

    Args:
        eps_values: the ε1 values (sorted internally).
        scene: scene keys shared by every point (e.g. ``{"dt": 5e-3}``).
        settle: the settle rule (keys of :class:`fe_frog.studies.sweep.SettleRule`).
        model: the model of every point.
    """
    eps = sorted(float(e) for e in eps_values)
    if len(eps) < 2 or len(set(eps)) != len(eps):
        raise ValueError("hysteresis: give at least two distinct eps1 values")
    pts = [{"eps1": e, "chain": "up"} for e in eps]
    pts += [{"eps1": e, "chain": "down"} for e in reversed(eps)]
    data = {
        "sweep": {
            "initial": "continue",
            "model": model,
            "settle": dict(settle or DEFAULT_SETTLE),
            "set": dict(scene or {}),
            "points": pts,
        }
    }
    return sweep_from_dict(data, source="fe_frog.studies.continuation")


def run_hysteresis(comm, out_dir: str | Path, spec: SweepSpec | None = None, *,
                   progress: bool | None = False) -> dict:  # fmt: skip
    """Run (or resume) the two chains in ``out_dir``; returns ``{"up": rows, "down": rows}``.

    Rows are the sweep table's rows (dicts) in chain order, on every rank.
    """
    spec = spec or hysteresis_spec()
    res = run_sweep(comm, spec, out_dir, resume=True, progress=progress)
    rows = read_table(res["table"]) if comm.rank == 0 else None
    rows = comm.bcast(rows, root=0)
    out = {"up": [r for r in rows if r["chain"] == "up"],
           "down": [r for r in rows if r["chain"] == "down"], "table": res["table"]}  # fmt: skip
    out["up"].sort(key=lambda r: r["step"])
    out["down"].sort(key=lambda r: r["step"])
    return out


def classify(row: dict, *, v_scale: float = 1.0) -> str:
    """``cycle``, ``stationary``, ``leaving`` (a growing perturbation) or ``other``."""
    amp = row.get("zdot_amp")
    if row.get("status") != "completed" or amp is None or not math.isfinite(amp):
        return "other"
    if row.get("regime") in ("stick-slip", "periodic oscillation") and amp > 1e-2 * v_scale:
        return "cycle"
    if row.get("regime") == "growing oscillation" or row.get("settled") is False:
        return "leaving" if amp < 1e-2 * v_scale else "other"
    if amp <= 1e-2 * v_scale:
        return "stationary"
    return "other"


def hysteresis_edges(result: dict, *, v_scale: float = 1.0) -> dict:
    """Where each chain changes attractor.

    Returns ``up_last_stationary`` / ``up_first_cycle`` (the upward chain's jump) and
    ``down_last_cycle`` / ``down_first_stationary`` (the downward chain's drop), None
    where a chain does not change.
    """
    out: dict = {}
    for name, want_from, want_to in (
        ("up", "stationary", "cycle"),
        ("down", "cycle", "stationary"),
    ):
        rows = result[name]
        kinds = [classify(r, v_scale=v_scale) for r in rows]
        last_from = first_to = None
        for r, k in zip(rows, kinds, strict=True):
            if k == want_to:
                first_to = r["eps1"]
                break
            if k == want_from:
                last_from = r["eps1"]
        out[f"{name}_last_{want_from}"] = last_from
        out[f"{name}_first_{want_to}"] = first_to
    return out
