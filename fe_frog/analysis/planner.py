"""The accuracy–cost planner: the cheapest model and discretization that meets a scene's rtol.

A scene asks for an accuracy (``accuracy_quantities``, ``accuracy_rtol``; in TOML
``accuracy = {quantities = ["period", "zdot_max", "p_max"], rtol = 1e-3}``). The
planner predicts, for every candidate (model, its size, time scheme, dt),

    err_Q ≈ E_space(model, size) + E_time(model, scheme, dt),   E = C h^k,

from the *envelope* error models that ``benchmarks/accuracy_vs_cost.py`` measured
(``fe_frog/analysis/data/error_models.json``: C is the largest err/h^k over every measured
point of every fitted scene, so the model bounds all of them), and its solve time

    t ≈ (τ_end / dt) (a + b n),   n = unknowns (FE dofs, modes),

from the measured cost per step. It returns the cheapest candidate whose predicted
error is below rtol / ``safety`` in every requested quantity, and records why. dt
is chosen to divide ``output_dtau``, so no step is shortened to hit an output time.

What it knows and what it does not (recorded as warnings in the plan): the error
models were measured on force-driven, regularized stick-slip scenes (their ε1, Bi,
m0 are listed in the data file); a scene outside that range, with set-valued
friction or a velocity drive is planned by extrapolation. A scene that writes fields
needs the FE model (the reduced models write series only). This module imports no
DOLFINx.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fe_frog.analysis.diagnostics import crossings
from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.physics.walls import PLAN_FACE_MODELS, PLAN_FACE_NOTE

__all__ = [
    "DATA_FILE",
    "N_CYCLES",
    "Plan",
    "limit_cycle_quantities",
    "load_error_models",
    "plan_scene",
    "relative_errors",
]

DATA_FILE = Path(__file__).resolve().parent / "data" / "error_models.json"
#: the keys the planner chooses; any of them the scene gives explicitly is kept
PLANNED_KEYS = ("model", "cells", "degree", "modes", "scheme", "dt", "engine")
DEFAULT_RTOL = 1e-3
SAFETY = 2.0

#: candidate sizes per model (lumped has none)
FE_CELLS = {1: (4, 8, 16, 32, 64, 128, 256, 512), 2: (2, 4, 8, 16, 32, 64, 128)}
MODAL_MODES = (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64)
SCHEMES = {
    "fe": ("be", "bdf2", "sdirk2"),
    "modal": ("be", "bdf2", "sdirk2", "etd1", "etd2"),
    "lumped": ("be", "bdf2", "sdirk2", "etd1", "etd2"),
}


#: The planned quantities are taken over the last N_CYCLES complete cycles.
N_CYCLES = 2


def _peak(t: np.ndarray, y: np.ndarray, lo: float, hi: float) -> float:
    """Max of y on [lo, hi], refined by the parabola through the 3 samples around it."""
    idx = np.flatnonzero((t >= lo) & (t <= hi))
    i = int(idx[np.argmax(y[idx])])
    if 0 < i < t.size - 1:
        tt, yy = t[i - 1 : i + 2] - t[i], y[i - 1 : i + 2]
        a, b, c = np.linalg.solve(np.vander(tt, 3), yy)
        if a < 0.0 and tt[0] <= -b / (2 * a) <= tt[2]:
            return float(c - b * b / (4 * a))
    return float(y[i])


def limit_cycle_quantities(tau, zdot, p, *, n_cycles: int = N_CYCLES) -> dict:
    """The quantities the planner plans for, from a run's samples (every step).

    ``period``: the mean length of the last ``n_cycles`` complete cycles, cycles
    starting at the upward crossings of ż through the middle of its range over the
    last 40 % of the run (linear interpolation); ``zdot_max``, ``p_max``: the maxima
    over those cycles, refined by a parabola through the three samples around each
    discrete maximum. NaN when fewer cycles were completed.
    """
    tau, zdot, p = (np.asarray(a, float) for a in (tau, zdot, p))
    t0 = tau[-1] - 0.4 * (tau[-1] - tau[0])
    tail = tau >= t0
    level = 0.5 * (zdot[tail].max() + zdot[tail].min())
    up = crossings(tau, zdot, level)
    up = up[up >= t0]
    if up.size < n_cycles + 1:
        return {"period": math.nan, "zdot_max": math.nan, "p_max": math.nan, "cycles": 0}
    lo, hi = up[-1 - n_cycles], up[-1]
    return {
        "period": float(np.mean(np.diff(up)[-n_cycles:])),
        "zdot_max": _peak(tau, zdot, lo, hi),
        "p_max": _peak(tau, p, lo, hi),
        "cycles": int(up.size - 1),
    }


def relative_errors(m: dict, ref: dict, quantities=("period", "zdot_max", "p_max")) -> dict:
    """|Q − Q_ref| / |Q_ref| per quantity (inf when undefined), and ``max``."""
    e = {}
    for q in quantities:
        v = abs(m[q] - ref[q]) / abs(ref[q])
        e[q] = v if math.isfinite(v) else math.inf
    e["max"] = max(e.values())
    return e


def load_error_models(path: str | Path | None = None) -> dict:
    """The measured error and cost models (see ``benchmarks/accuracy_vs_cost.py``)."""
    path = Path(path) if path is not None else DATA_FILE
    if not path.is_file():
        raise ParameterError(
            f"planner: no error models at {path}; run benchmarks/accuracy_vs_cost.py"
        )
    return json.loads(path.read_text())


@dataclass
class Plan:
    """The planner's choice, its predicted error and cost, and its reasoning."""

    scene: Scene
    choice: dict
    predicted_error: dict
    predicted_solve_s: float
    requested: dict
    reasoning: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    alternatives: list[dict] = field(default_factory=list)
    provenance: dict = field(default_factory=dict)
    #: a plate scene's tier (:meth:`fe_frog.analysis.tiers.Tier.report`), else None
    tier: dict | None = None

    def report(self) -> dict:
        """The plan as the summary's ``planner`` section (JSON)."""
        return {
            "requested": self.requested,
            "choice": self.choice,
            "predicted_error": self.predicted_error,
            "predicted_solve_s": self.predicted_solve_s,
            "reasoning": self.reasoning,
            "warnings": self.warnings,
            "alternatives": self.alternatives,
            "error_models": self.provenance,
            "tier": self.tier,
        }

    def one_line(self) -> str:
        """What was picked and why, in one line (``fe-frog run`` prints it)."""
        c = self.choice
        if self.tier is not None:
            from fe_frog.analysis.tier_error import tier_line

            return tier_line(self, _label)
        err = max(self.predicted_error.values())
        return (
            f"planned: {_label(c)} -- the cheapest choice "
            f"predicted to reach rtol = {self.requested['rtol']:g} in "
            f"{', '.join(self.requested['quantities'])} (predicted {err:.2g}, safety "
            f"{self.requested['safety']:g}; fe-frog plan explains)"
        )

    def format(self) -> str:
        """A human-readable account (``fe-frog plan``)."""
        c = self.choice
        lines = [
            f"planned for rtol = {self.requested['rtol']:g} in "
            f"{', '.join(self.requested['quantities'])} "
            f"(safety factor {self.requested['safety']:g})",
            "choice: " + ", ".join(f"{k} = {v!r}" for k, v in c.items()),
            "predicted error: "
            + ", ".join(f"{q} {e:.2e}" for q, e in self.predicted_error.items()),
            f"predicted solve time: {self.predicted_solve_s:.3g} s (on the benchmark machine)",
            "reasoning:",
            *[f"  - {r}" for r in self.reasoning],
        ]
        if self.tier is not None and self.tier["tier"] != "the κ-scaled 1-D layer":
            lines[3] = "predicted solve time: none (no cost model for the plate models)"
            if "sizing" not in self.tier:
                lines[2] = "predicted error: none (the plate tier is not sized, see warnings)"
        if self.warnings:
            lines += ["warnings:", *[f"  - {w}" for w in self.warnings]]
        if self.alternatives:
            lines.append("best of each model:")
            for a in self.alternatives:
                lines.append(
                    f"  - {a['label']}: predicted max error {a['predicted_max_error']:.2e}, "
                    f"{a['predicted_solve_s']:.3g} s"
                )
        return "\n".join(lines)


def _power(m: dict, h: float) -> float:
    k, C = m["k"], m["C"]
    if not (math.isfinite(k) and math.isfinite(C)):
        return math.inf
    return C * h**k


def _time_key(models: dict, family: str, scheme: str, set_valued: bool) -> str | None:
    base = family if family in ("modal", "lumped") else "fe P1"
    if base == "lumped":
        base = "modal"
    keys = [f"{base}|{scheme}|set-valued"] if set_valued else []
    keys.append(f"{base}|{scheme}")
    for k in keys:
        if k in models["time"]:
            return k
    return None


def _space_error(models: dict, family: str, size: int | None, q: str) -> float:
    m = models["space"].get(family)
    if m is None:
        return math.inf
    if family == "lumped":
        return m[q]["C"]
    return _power(m[q], 1.0 / size)


def _cost_per_step(models: dict, model: str, scheme: str, n: int, engine: str = "python") -> float:
    suffix = "|compiled" if engine == "compiled" else ""
    c = models["cost"].get(f"{model}|{scheme}{suffix}")
    if c is None:  # e.g. lumped: as modal with n = 1
        c = models["cost"].get(f"modal|{scheme}{suffix}")
    if c is None:
        return math.inf
    return c["a_s"] + c["b_s"] * n


def _dt_for(
    budget: dict, tm: dict, quantities, out_dt: float, tau_end: float, cap: float | None
) -> float | None:
    """The largest dt = out_dt / k with C dt^k ≤ budget in every quantity, and ≤ cap.

    ``cap`` is the largest fixed step that ran on every fitted scene (longer steps can
    exceed the frictional heating time and stop with step-too-large).
    """
    dt_max = math.inf
    for q in quantities:
        b = budget[q]
        if b <= 0.0:
            return None
        m = tm[q]
        if not (math.isfinite(m["k"]) and m["k"] > 0 and math.isfinite(m["C"])):
            return None
        dt_max = min(dt_max, (b / m["C"]) ** (1.0 / m["k"]))
    dt_max = min(dt_max, 0.5, tau_end, cap if cap is not None else math.inf)
    if dt_max < 1e-5:
        return None
    n = math.ceil(out_dt / dt_max - 1e-9)
    return out_dt / n


def plan_scene(
    scene: Scene,
    *,
    safety: float = SAFETY,
    models_path: str | Path | None = None,
    allowed: tuple[str, ...] | None = None,
    comm=None,
    lift_off=None,
) -> Plan:
    """Choose model and discretization for ``scene`` (see the module docstring).

    Args:
        scene: the scene (its accuracy keys say what to plan for).
        safety: plan for rtol / safety.
        models_path: the error-model file (default: the packaged one).
        allowed: restrict the models considered (e.g. ``("fe",)``).
        comm: the communicator of the run the plan is for. Whether the compiled loop
            can be built enters the costs, so on several ranks pass it: the planner then
            asks every rank (collectively) and all of them make the same plan. None: this
            process alone.
        lift_off: the hook that runs the 1-D layer and the plate's static contact
            (:func:`fe_frog.models.plate2d.liftoff.layer_samples`; ``run.lift_off_samples``
            imports it). With it, a plate that lifts off may get the inexact 1-D layer
            when its estimated error fits (:mod:`fe_frog.analysis.tier_error`); without,
            it keeps the plate model.

    Returns:
        The :class:`Plan`; ``plan.scene`` is the scene with the chosen keys set.
    """
    from fe_frog.analysis.tiers import is_plate_scene

    faces = scene.values.get("wall_right") is not None  # walls that differ
    if is_plate_scene(scene):  # which tier the plate needs first (analysis/tiers.py)
        return _plan_plate(scene, safety=safety, models_path=models_path, allowed=allowed,
                           comm=comm, lift_off=lift_off)  # fmt: skip
    em = load_error_models(models_path)
    v = scene.values
    rtol = v["accuracy_rtol"]
    reasoning, warnings = [], []
    if rtol is None:
        rtol = DEFAULT_RTOL
        reasoning.append(f"accuracy_rtol not given: planning for {DEFAULT_RTOL:g}")
    quantities = list(v["accuracy_quantities"])
    target = rtol / safety
    tau_end, out_dt = float(v["tau_end"]), float(v["output_dtau"])
    set_valued = v["friction"] == "set-valued"
    fields = "fields" in v["outputs"] and v["fields"]
    families = allowed or ("lumped", "modal", "fe")
    if faces:  # only the models that resolve θ(+1) ≠ θ(−1)
        families = tuple(f for f in families if f in PLAN_FACE_MODELS)
        reasoning.append(PLAN_FACE_NOTE)
    if fields:
        families = tuple(f for f in families if f == "fe")
        reasoning.append(
            "the scene writes fields: only the FE model writes them "
            "(set outputs = ['series'] to allow the reduced models)"
        )
    compiled_fe = _compiled_schemes(v, em, comm, "fe") if "fe" in families else set()
    if v["engine"] == "compiled" and not compiled_fe:
        families = tuple(f for f in families if f != "fe")
        reasoning.append("engine = 'compiled': the FE model's compiled loop is not costed here")
    # the keys the author set are kept: the planner chooses only the others
    fixed = {k: v[k] for k in PLANNED_KEYS if k in scene.explicit}
    if fixed.get("model") == "auto":
        del fixed["model"]
    if fixed.get("engine") == "python":
        del fixed["engine"]  # the engine of the reduced models; FE has one loop
    # an explicit adaptive = true is kept too: it steps sdirk2 (its embedded estimate)
    adaptive = "adaptive" in scene.explicit and bool(v["adaptive"])
    if adaptive:
        fixed["scheme"] = "sdirk2"
    if "cells" in fixed or "degree" in fixed:
        families = tuple(f for f in families if f == "fe")
    if "modes" in fixed:
        families = tuple(f for f in families if f == "modal")
    if fixed.get("model") in ("plate2d", "plate3d"):  # run as given; never planned
        raise ParameterError(
            f"planner: model = {fixed['model']!r} is given, and a plate model given by name "
            "runs with its keys as given (nothing is planned); set model = 'auto' with the "
            "plate's keys (aspect, width_aspect, sides, ends, contact) for the planner to "
            "choose the tier and size it"
        )
    if "model" in fixed:
        families = tuple(f for f in families if f == fixed["model"])
    if fixed:
        reasoning.append(
            "kept as given: " + ", ".join(f"{k} = {val!r}" for k, val in fixed.items())
        )
    if not families:
        raise ParameterError(
            "planner: no model is allowed for this scene (" + "; ".join(reasoning) + ")"
        )
    # -------------------------------------------------------- where the models came from
    g = scene.groups
    fitted = em.get("fitted_scenes", {})
    for name in ("eps1", "Bi", "m0"):
        vals = [f[name] for f in fitted.values()]
        if vals and not min(vals) * (1 - 1e-9) <= g[name] <= max(vals) * (1 + 1e-9):
            warnings.append(
                f"{name} = {g[name]:g} is outside the fitted range "
                f"[{min(vals):g}, {max(vals):g}]: the error models extrapolate"
            )
    if set_valued:
        warnings.append(
            "set-valued friction: time-error models of the regularized law are "
            "used where no set-valued one was measured"
        )
    if scene.zdot_drive is not None:
        warnings.append("velocity drive: the error models were measured on force-driven scenes")
    compiled_ok = _compiled_schemes(v, em, comm)
    if compiled_ok:
        reasoning.append(
            "the reduced models run their compiled loop here (engine = "
            f"{v['engine']!r}; schemes {', '.join(sorted(compiled_ok))}): costed with its "
            "measured time per step"
        )
    if compiled_fe:
        reasoning.append(
            "the FE model runs its compiled loop here (banded operators; schemes "
            f"{', '.join(sorted(compiled_fe))}): costed with its measured time per step"
        )
    # -------------------------------------------------------- candidates
    cands = []
    for fam_model in families:
        sizes: list[tuple[str, dict, int | None, int]] = []
        if fam_model == "fe":
            for deg, cells_list in FE_CELLS.items():
                for cells in cells_list:
                    sizes.append(
                        (
                            f"fe P{deg}",
                            {"model": "fe", "degree": deg, "cells": cells},
                            cells,
                            cells * deg + 1,
                        )
                    )
        elif fam_model == "modal":
            for M in MODAL_MODES:
                sizes.append(("modal", {"model": "modal", "modes": M}, M, 2 * M if faces else M))
        else:
            sizes.append(("lumped", {"model": "lumped"}, None, 1))
        sizes = [s for s in sizes
                 if all(s[1].get(k, fixed[k]) == fixed[k] for k in ("cells", "degree", "modes")
                        if k in fixed)]  # fmt: skip
        for family, keys, size, n in sizes:
            e_space = {q: _space_error(em, family, size, q) for q in quantities}
            budget = {q: target - e_space[q] for q in quantities}
            for scheme in SCHEMES[fam_model]:
                if fixed.get("scheme", scheme) != scheme:
                    continue
                tk = _time_key(em, family, scheme, set_valued)
                if tk is None:
                    continue
                cap = em.get("dt_ok", {}).get(f"{fam_model}|{scheme}")
                dt = _dt_for(budget, em["time"][tk], quantities, out_dt, tau_end, cap)
                if dt is None:
                    continue
                if "dt" in fixed:  # the given step, if it meets the budget
                    if fixed["dt"] > dt * (1 + 1e-9):
                        continue
                    dt = fixed["dt"]
                e_time = {q: _power(em["time"][tk][q], dt) for q in quantities}
                steps = tau_end / dt
                ok = compiled_fe if fam_model == "fe" else compiled_ok
                engine = "compiled" if scheme in ok else "python"
                if v["engine"] == "compiled" and engine != "compiled":
                    continue
                loop = {"engine": engine}  # the loop it was costed on (FE too)
                cost = steps * _cost_per_step(em, fam_model, scheme, n, engine)
                pred = {q: e_space[q] + e_time[q] for q in quantities}
                cands.append(
                    {
                        "family": family,
                        "keys": {**keys, "scheme": scheme, "dt": dt, **loop},
                        "predicted": pred,
                        "cost": cost,
                        "time_model": tk,
                    }
                )
    if not cands:
        kept = (" with the keys kept as given (" + ", ".join(f"{k} = {val!r}" for k, val in
                fixed.items()) + ")") if fixed else ""  # fmt: skip
        raise ParameterError(
            f"planner: no candidate is predicted to reach rtol = {rtol:g} "
            f"(with safety {safety:g}) in {quantities}{kept}; loosen accuracy_rtol"
            + (" or set fewer discretization keys" if fixed else "")
        )
    cands.sort(key=lambda c: c["cost"])
    best = cands[0]
    keys = {**best["keys"], "adaptive": adaptive}
    planned = scene.replace(**keys)
    alternatives = []
    for fam in sorted({c["family"] for c in cands}):
        c = min((c for c in cands if c["family"] == fam), key=lambda c: c["cost"])
        alternatives.append(
            {
                "label": _label(c["keys"]),
                "family": fam,
                "predicted_max_error": max(c["predicted"].values()),
                "predicted_solve_s": c["cost"],
            }
        )
    alternatives.sort(key=lambda a: a["predicted_solve_s"])
    reasoning.append(
        f"{len(cands)} candidates (model x size x scheme, dt the largest divisor of "
        f"output_dtau = {out_dt:g} meeting the budget) are predicted to reach "
        f"rtol/safety = {target:.3g}; the cheapest is {_label(best['keys'])}"
    )
    if adaptive:
        reasoning.append(
            f"adaptive = true kept as given: sdirk2 from the planned dt, the controller "
            f"follows rtol = {v['rtol']:g}, atol = {v['atol']:g}; the predicted time error "
            "is that of fixed steps of that dt, not of the controller's tolerance"
        )
    else:
        reasoning.append(
            "fixed steps only: in the benchmark's tolerance study adaptive sdirk2 needed "
            "more steps (plus rejections and error estimates) than fixed sdirk2 at equal "
            "accuracy"
        )
    reasoning.append(
        "predicted error = space part + time part, each an envelope C h^k of the measured "
        f"errors (time model {best['time_model']!r}); cost = steps x measured time per step"
    )
    for fam in ("lumped", "modal", "fe P1", "fe P2"):
        if fam in families or (fam.startswith("fe") and "fe" in families):
            if not any(c["family"] == fam for c in cands):
                lim = min(
                    (_space_error(em, fam, s, q) for q in quantities for s in _sizes(fam)),
                    default=math.inf,
                )
                why = (
                    f"smallest space error {lim:.2g}"
                    if math.isfinite(lim)
                    else "it missed the stick-slip cycle of a fitted scene"
                )
                reasoning.append(f"{fam}: cannot reach the target at any size ({why})")
    prov = em.get("provenance", {})
    return Plan(
        scene=planned,
        choice=keys,
        predicted_error=best["predicted"],
        predicted_solve_s=best["cost"],
        requested={"quantities": quantities, "rtol": rtol, "safety": safety},
        reasoning=reasoning,
        warnings=warnings,
        alternatives=alternatives,
        provenance={
            "file": str(Path(models_path) if models_path else DATA_FILE.name),
            "command": prov.get("command"),
            "date": prov.get("date"),
            "machine": prov.get("machine"),
            "fitted_scenes": sorted(fitted),
        },
    )


def _plan_plate(scene: Scene, *, safety, models_path, allowed, comm, lift_off=None) -> Plan:
    """Plan a plate scene: the cheapest tier, then (the 1-D layer) its discretization.

    The exact tiers first; where only lift-off rules out the 1-D layer and ``lift_off`` is
    given, its estimated error (:mod:`fe_frog.analysis.tier_error`) decides, and then for a
    box with free sides that of generalized plane strain (:mod:`fe_frog.analysis.tier_gps`).
    The 1-D layer is planned as any 1-D scene (an inexact one for the rest of rtol); a plate
    tier (the inexact section: for the rest of rtol) is
    sized by :func:`fe_frog.analysis.plate_sizing.size_plate` (time and thickness by the
    layer's 1-D plan, the in-plane mesh by static lift-off solves).
    """
    from fe_frog.analysis import tier_error as te
    from fe_frog.analysis import tier_gps
    from fe_frog.analysis.tiers import cheapest_tier

    tier = cheapest_tier(scene)
    v = scene.values
    rtol = v["accuracy_rtol"] if v["accuracy_rtol"] is not None else DEFAULT_RTOL
    quantities = list(v["accuracy_quantities"])
    tier, est, gps, lines = tier_gps.consider(comm, scene, tier, rtol, quantities, lift_off,
                                              limit_cycle_quantities)  # fmt: skip
    head = [f"plate scene (the {tier.full_model} model): {tier.name}, "
            f"{'exact' if tier.exact else 'inexact'} -- {tier.why}", *lines]
    share = 1.0 if tier.exact else 1.0 - te.SHARE
    if tier.scene["model"] == "auto":  # the κ-scaled 1-D layer, sized to accuracy.rtol
        sub = tier.scene if share == 1.0 else tier.scene.replace(accuracy_rtol=share * rtol)
        plan = plan_scene(sub, safety=safety, models_path=models_path,
                          allowed=allowed, comm=comm)  # fmt: skip
        plan.choice = {**tier.keys, **plan.choice}
        plan.scene = scene.replace(**plan.choice)
        plan.reasoning = head + plan.reasoning
        plan.requested["rtol"] = rtol
        plan.tier = {**tier.report(), "estimate": est, "gps_estimate": gps}
        return plan
    from fe_frog.analysis.plate_sizing import size_plate

    return Plan(**size_plate(comm, scene, tier, est, head, rtol, quantities, safety=safety,
                             models_path=models_path, hook=lift_off, plan_scene=plan_scene,
                             cycles=limit_cycle_quantities, gps=gps))  # fmt: skip


def _compiled_schemes(values: dict, em: dict, comm=None, model: str = "modal") -> set[str]:
    """The schemes whose runs of ``model`` take the compiled loop (engine auto/compiled).

    ``model``: ``modal`` (for the reduced models) or ``fe`` (its banded loop). Only where
    the loop applies to the scene (:func:`~fe_frog.config.capabilities.
    compiled_schemes`), the benchmark measured its cost per step, and the loop can be
    built on every rank of ``comm`` (collective then, as the engine choice itself).
    """
    from fe_frog.config.capabilities import compiled_schemes

    out = {s for s in compiled_schemes(values, model) if f"{model}|{s}|compiled" in em["cost"]}
    if not out:  # decided by the scene alone: the same on every rank, no collective
        return out
    from fe_frog.cloop.build import load

    return out if load(comm)[0] is not None else set()


def _sizes(family: str):
    if family == "modal":
        return MODAL_MODES
    if family.startswith("fe P"):
        return FE_CELLS[int(family[-1])]
    return (None,)


def _label(keys: dict) -> str:
    m = keys["model"]
    if m == "fe":
        disc = f"fe P{keys['degree']} {keys['cells']} cells"
    elif m == "modal":
        disc = f"modal M={keys['modes']}"
    else:
        disc = "lumped"
    loop = ", compiled" if keys.get("engine") == "compiled" else ""
    return f"{disc}, {keys['scheme']}, dt = {keys['dt']:.4g}{loop}"
