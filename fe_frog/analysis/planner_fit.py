"""The fits behind the planner's data file: error and cost models from measured runs.

``benchmarks/accuracy_vs_cost.py`` (and ``benchmarks/planner_costs.py``) run the
models over ladders of dt, cells and modes on the fitted scenes, measure each run's
errors against a converged reference and its solve time, and hand the rows to these
functions; :func:`error_models_data` makes the file
``fe_frog/analysis/data/error_models.json`` that :func:`fe_frog.analysis.planner.plan_scene`
reads. The fits are plain, so they are tested on synthetic rows with known laws
(tests/test_planner_fit.py):

- time and space errors: an envelope of a power law, err_Q ≤ C h^k, with k the
  least-squares slope in log-log and C the smallest constant above every point
  (:func:`fit_power`), on the asymptotic range (dt ≤ 0.125; h ≤ 1/4 and above the
  time-error floor 5e-6 for the space ladders);
- the largest safe fixed dt per model and scheme (:func:`dt_ok`);
- the cost of a step, t = a + b n in the unknowns n, with a robust intercept
  (:func:`cost_models`).

A row is a dict with ``study`` ("time" | "space" | ...), ``model``, ``scheme``, ``dt``,
``cells``/``modes``/``degree``, ``engine``, ``friction``, ``pressure``, ``adaptive``,
``status``, ``unknowns``, ``steps``, ``solve_s`` and the errors ``err`` (and
``err_time`` for the time study), each a dict over :data:`QUANTITIES`.
DOLFINx-free; NumPy only.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "QUANTITIES",
    "cost_models",
    "dt_ok",
    "error_models",
    "error_models_data",
    "family",
    "fit_power",
]

#: the quantities the planner's accuracy refers to
QUANTITIES = ("period", "zdot_max", "p_max")
#: the asymptotic range of the time ladders: dt at most this
TIME_DT_MAX = 0.125
#: the asymptotic range of the space ladders: h at most this, errors above the floor
SPACE_H_MAX = 0.25
SPACE_ERR_FLOOR = 5e-6
#: values at or below this are not fitted (round-off or exact)
FIT_FLOOR = 1e-9


def family(cfg: dict) -> str:
    """Model family of a configuration: "fe P1", "fe P2", "modal", "modal compiled", ..."""
    if cfg["model"] == "fe":
        return f"fe P{cfg.get('degree', 1)}"
    return cfg["model"] + (" compiled" if cfg.get("engine") == "compiled" else "")


def fit_power(x, y) -> tuple[float, float]:
    """Slope k of log y = log C + k log x, and the envelope C = max y / x^k.

    Points with y non-finite or at most :data:`FIT_FLOOR` are left out; with fewer than
    two points left the fit is (nan, nan).
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(y) & (y > FIT_FLOOR)
    if ok.sum() < 2:
        return math.nan, math.nan
    k = float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])
    return k, float(np.max(y[ok] / x[ok] ** k))


def _key(r: dict, fam: str) -> str:
    return f"{fam}|{r['scheme']}" + ("|set-valued" if r.get("friction") else "")


def error_models(all_rows: dict[str, list[dict]]) -> dict:
    """Envelope fits err_Q ≤ C h^k of the time and space errors, per model and scheme."""
    time_m: dict = {}
    space_m: dict = {}
    for rows in all_rows.values():
        for r in rows:
            if r["study"] == "time" and "err_time" in r:
                time_m.setdefault(_key(r, family(r)), []).append((r["dt"], r["err_time"]))
            if r["study"] == "space" and r["model"] != "lumped":
                h = 1.0 / (r["cells"] if r["model"] == "fe" else r["modes"])
                space_m.setdefault(family(r), []).append((h, r["err"]))
            if r["study"] == "space" and r["model"] == "lumped":
                space_m.setdefault("lumped", []).append((1.0, r["err"]))
    out = {"time": {}, "space": {}}
    for key, pts in time_m.items():
        d = {}
        for q in QUANTITIES:
            xs = [p[0] for p in pts if p[0] <= TIME_DT_MAX]
            ys = [p[1][q] for p in pts if p[0] <= TIME_DT_MAX]
            k, C = fit_power(xs, ys)
            d[q] = {"k": k, "C": C, "h": "dt", "points": len(xs)}
        out["time"][key] = d
    for key, pts in space_m.items():
        d = {}
        for q in QUANTITIES:
            if key == "lumped":
                d[q] = {"k": 0.0, "C": max(p[1][q] for p in pts), "h": "none"}
                continue
            xs = [p[0] for p in pts if p[0] <= SPACE_H_MAX]
            ys = [p[1][q] for p in pts if p[0] <= SPACE_H_MAX]
            ok = [i for i, y in enumerate(ys) if y > SPACE_ERR_FLOOR]
            k, C = fit_power([xs[i] for i in ok], [ys[i] for i in ok])
            d[q] = {
                "k": k,
                "C": C,
                "h": "1/cells" if key.startswith("fe") else "1/modes",
                "points": len(ok),
            }
        out["space"][key] = d
    out["dt_ok"] = dt_ok(all_rows)
    return out


def dt_ok(all_rows: dict[str, list[dict]]) -> dict:
    """Per model|scheme: the largest fixed dt below the smallest dt that failed anywhere.

    Fixed steps longer than the frictional heating time stop with ``step-too-large``
    (fe_frog.physics.body.D_MIN); the planner does not go beyond what ran on every scene.
    """
    done: dict = {}
    failed: dict = {}
    for rows in all_rows.values():
        for r in rows:
            if r.get("adaptive") or r["model"] == "baseline":
                continue
            key = _key(r, r["model"])
            bucket = done if r.get("status") == "completed" else failed
            bucket.setdefault(key, set()).add(r["dt"])
    out = {}
    for key, dts in done.items():
        bad = min(failed.get(key, {math.inf}))
        ok = [d for d in dts if d < bad]
        if ok:
            out[key] = max(ok)
    return out


def cost_models(all_rows: dict[str, list[dict]]) -> dict:
    """Solve time per step, t = a + b n (n = unknowns), per model, scheme and engine.

    Only completed fixed-step runs of the regularized law with the default pressure count.
    b is the least-squares slope (0 when every run has the same n); a is the low quartile
    of t − b n, since timing noise only adds.
    """
    pts: dict = {}
    for rows in all_rows.values():
        for r in rows:
            if (
                r.get("adaptive")
                or r["model"] == "baseline"
                or r.get("friction")
                or r.get("pressure")
                or r.get("status") != "completed"
            ):
                continue
            key = f"{r['model']}|{r['scheme']}"
            if r.get("engine") == "compiled":
                key += "|compiled"
            pts.setdefault(key, []).append((r["unknowns"], r["solve_s"] / max(r["steps"], 1)))
    out = {}
    for key, p in pts.items():
        n = np.array([a for a, _ in p], float)
        t = np.array([b for _, b in p], float)
        b = float(np.polyfit(n, t, 1)[0]) if np.ptp(n) > 0 else 0.0
        a = float(np.quantile(t - max(b, 0.0) * n, 0.25))
        out[key] = {"a_s": a, "b_s": max(b, 0.0), "points": len(p)}
    return out


def error_models_data(fitted_scenes: dict, error_models_: dict, cost_models_: dict,
                      provenance: dict) -> dict:  # fmt: skip
    """The planner's data file (schema 1): the fits, the scenes they were fitted on, how."""
    return {
        "schema": 1,
        "provenance": {
            **provenance,
            "how": "envelope fits err <= C h^k of the benchmark's time and space "
            "studies (time errors against the same semi-discrete system "
            "by sdirk2 at dt = 1.25e-3; space errors against the "
            "reference)",
        },
        "fitted_scenes": fitted_scenes,
        "quantities": list(QUANTITIES),
        "time": error_models_["time"],
        "space": error_models_["space"],
        "dt_ok": error_models_["dt_ok"],
        "cost": cost_models_,
    }
