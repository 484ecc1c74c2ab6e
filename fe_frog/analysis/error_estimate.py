"""Error bars measured on the run: spatially converged and coarser-in-time companions.

Every 1-D run (``fe``, ``modal``, ``lumped``) gets an estimate of the error of its
outputs of interest,

    period, zdot_max, p_max, p_min   (cycle quantities, when the run is periodic),
    zdot_final, p_final              (the state at tau_end),

measured by re-running the scene's physics on companions, never read off a fitted
error model. The argument (``docs/error-estimates.md`` has it in full):

* The error of a quantity Q of the run, against the exact solution of the PDE, splits
  *exactly* as  Q_h(dt) − Q = [Q_h(dt) − Q_c(dt)] + [Q_c(dt) − Q_c(0)],  where Q_c is
  the same scene on a *spatially converged* model at the same step and scheme.
* **Space (or modal truncation), e_s = Q_h(dt) − Q_c(dt).** The companion is the modal
  model, eq. (28) with the static correction, with M_c = max(32, 2M) modes: its own
  truncation error is O(μ_M⁻⁴) in θ(±1) and O(μ_M⁻⁶) in p, far below any error a user
  plans for. The same companion measures a reduced model's truncation (M = 1 and the
  lumped model included).
* **Time, e_t = Q_c(dt) − Q_c(0).** Richardson on the companion from the coarser levels
  2·dt and 4·dt: e_t ≈ (Q_c(dt) − Q_c(2dt)) / (2^p − 1) with the scheme's order p, and
  the observed order log2(|Q_c(4dt) − Q_c(2dt)| / |Q_c(2dt) − Q_c(dt)|) checked against
  p. Adaptive runs use tolerance levels rtol, 4·rtol, 16·rtol instead, with the order
  in the tolerance (1 for the controller of :mod:`fe_frog.engine.timestepping`).
* The two sources are added in absolute value, |e_s| + |e_t|, so that they cannot
  cancel. The companions are coarser or reduced, so they cost a fraction of the run.

``reliable`` is false (and a warning is printed) when an assumption of that argument
visibly fails: a companion lands in another regime or has another number of events
per cycle, the observed order is more than :data:`ORDER_TOL` off the expected one, a
companion fails, or the run's period is locked to its step grid (an integer number of
steps per cycle, which converges at O(dt) whatever the scheme). NumPy only; no DOLFINx.
"""

from __future__ import annotations

import math
import time

import numpy as np

from fe_frog.analysis.diagnostics import diagnose, stick_intervals
from fe_frog.analysis.validity import GRID_LOCK_STEPS, fastest_phase, grid_locked

__all__ = [
    "COMPANION_MODES",
    "CYCLE_QUANTITIES",
    "FINAL_QUANTITIES",
    "GRID_LOCK_STEPS",
    "LEVELS",
    "ORDER_TOL",
    "companion_modes",
    "estimate_errors",
    "grid_locked",
    "quantities_of",
    "run_companions",
    "series_of",
]

#: fewest modes of the spatially converged companion
COMPANION_MODES = 32
#: largest relative deviation of the observed order from the expected one
ORDER_TOL = 0.3
#: differences below this (relative to max(1, |Q|)) are round-off, not a time error
NOISE_RTOL = 1e-11
#: the order in the tolerance of an adaptive run (error proportional to rtol)
ADAPTIVE_ORDER = 1.0

CYCLE_QUANTITIES = ("period", "zdot_max", "p_max", "p_min")
FINAL_QUANTITIES = ("zdot_final", "p_final")


def quantities_of(diag: dict, final: dict) -> dict[str, float]:
    """The outputs of interest of a run: cycle quantities when periodic, and the finals."""
    out: dict[str, float] = {}
    if diag.get("period"):
        amp = diag.get("amplitudes", {})
        out["period"] = float(diag["period"])
        for k in ("zdot_max", "p_max", "p_min"):
            if k in amp:
                out[k] = float(amp[k])
    out["zdot_final"] = float(final["zdot"])
    out["p_final"] = float(final["p"])
    return out


def events_per_cycle(tau, zdot, stick, diag: dict, eps0: float) -> float | None:
    """Stick intervals per tail cycle (None when the run is not periodic)."""
    cycles = diag.get("cycles")
    if not cycles or not diag.get("tail"):
        return None
    a, b = diag["tail"]
    n = sum(1 for x, y in stick_intervals(tau, zdot, stick, eps0=eps0) if a <= y < b and y > x)
    return n / cycles


def series_of(model, tau_end: float) -> dict[str, np.ndarray]:
    """Run a coupler to tau_end and return its per-step series (tau, zdot, p, theta_wall...).

    A compiled coupler hands its steps back as arrays, one per kernel call
    (:meth:`~fe_frog.models.compiled.CompiledCoupler.evolve_blocks`); any other through
    :meth:`~fe_frog.engine.coupler.Coupler.evolve`, one StepInfo per step. The series are the same.
    """
    info0 = model.info(0.0, milestone=True)
    if hasattr(model, "evolve_blocks"):
        from fe_frog.cloop.layout import OUT
        from fe_frog.models.compiled import out_row

        names = ("tau", "zdot", "p", "theta_wall", "stick", "dt", "open")
        cols = [OUT.index(k) for k in names]
        parts = [out_row(info0)[:, cols], *model.evolve_blocks(tau_end, columns=cols)]
        c = {k: np.concatenate([b[:, j] for b in parts]) for j, k in enumerate(names)}
        c["stick"] = c["stick"] == 1.0
        c["contact"] = c.pop("open") != 1.0
        return c
    rows = [(info0.tau, info0.zdot, info0.p, info0.theta_wall, info0.stick, 0.0, info0.contact)]
    rows += [(i.tau, i.zdot, i.p, i.theta_wall, i.stick, i.dt, i.contact)
             for i in model.evolve(tau_end)]  # fmt: skip
    a = np.array(rows, dtype=float)
    return {
        "tau": a[:, 0], "zdot": a[:, 1], "p": a[:, 2], "theta_wall": a[:, 3],
        "stick": a[:, 4] > 0.5, "dt": a[:, 5], "contact": a[:, 6] > 0.5,
    }  # fmt: skip


def _companion_scene(scene, modes: int, **changes):
    """The scene on the modal model with ``modes`` modes, writing no files."""
    base = {
        "model": "modal", "modes": min(int(modes), 4096), "pressure": "auto",
        "fields": False, "plots": False, "checkpoint": False, "outputs": ["series"],
        "error_estimate": False, "engine": "auto",
    }  # fmt: skip
    base.update(changes)
    return scene.replace(**base)


def _run_companion(run_scene, modes: int, **changes) -> dict:
    """Quantities, regime and events per cycle of one companion (an error is reported)."""
    from fe_frog.core.parameters import ParameterError
    from fe_frog.core.selfcomm import SelfComm
    from fe_frog.engine.coupler import RunStopped
    from fe_frog.models import make_coupler

    t0 = time.perf_counter()
    try:
        scene = _companion_scene(run_scene, modes, **changes)
        model = make_coupler(SelfComm(), scene)  # no MPI: a modal model on its own
        s = series_of(model, float(scene["tau_end"]))
        events = model.counters.events
        model.destroy()
    except RunStopped as exc:
        return {"error": f"{exc.status}: {exc}", "seconds": time.perf_counter() - t0}
    except ParameterError as exc:
        return {"error": str(exc), "seconds": time.perf_counter() - t0}
    eps0 = scene.friction.eps0
    stick = s["stick"] if scene.friction.mode == "set-valued" else None
    on = s["contact"]
    diag = diagnose(s["tau"], s["zdot"], s["p"], s["theta_wall"], stick, eps0=eps0,
                    contact=None if on.all() else on)  # fmt: skip
    final = {"zdot": s["zdot"][-1], "p": s["p"][-1]}
    return {
        "fastest_phase": fastest_phase(diag),
        "q": quantities_of(diag, final),
        "regime": diag.get("regime"),
        "events_per_cycle": events_per_cycle(s["tau"], s["zdot"], stick, diag, eps0),
        "steps": int(s["tau"].size - 1),
        "located_events": events,
        "seconds": time.perf_counter() - t0,
    }


def _without_milestones(scene) -> dict:
    """Changes that take the space companion's output times away where they cannot matter.

    A companion writes no outputs; its output times matter only where they change its
    steps or its τ: a fixed step that does not divide ``output_dtau`` is shortened to
    land on them, the adaptive controller lands on them, the step after a located event
    does (so the caller runs the companion again with them when it had an event), and τ
    is snapped to each of them, which changes its rounding unless the sums of dt are
    exact. Where dt = j 2^e with (tau_end/dt) j < 2^53 and output_dtau = n dt, every
    multiple of dt is a double and every sum exact, so the series is the same bit for
    bit, and the compiled loop, which returns at each output time, is spared those
    returns (80 on the default scene).
    """
    v = scene.values
    dt, out_dt, tau_end = float(v["dt"]), float(v["output_dtau"]), float(v["tau_end"])
    if v["adaptive"] or v["friction"] == "set-valued":
        return {}
    n = round(out_dt / dt)
    exact = (tau_end / dt + 2.0) * dt.as_integer_ratio()[0] < 2.0**53
    if n < 1 or n * dt != out_dt or not exact:
        return {}
    return {"output_dtau": tau_end}


def _level_changes(scene, m: float) -> dict:
    """The scene changes of the time level with step (or adaptive tolerance) m times the run's."""
    v = scene.values
    if v["adaptive"]:
        return {"rtol": min(v["rtol"] * m, 0.5)}
    return {"dt": v["dt"] * m, "output_dtau": float(v["tau_end"])}


def _expected_order(scene) -> float:
    if scene["adaptive"]:
        return ADAPTIVE_ORDER
    from fe_frog.engine.timestepping import SCHEMES

    return float(SCHEMES[scene["scheme"]].order)


def _time_error(levels: list[tuple[float, float]], order: float, Q: float):
    """(e_t at m = 1, observed order, why unreliable) from (multiplier, value) levels.

    The levels hold m = 1 (the run's own step) and others. With Q(m) ≈ Q(0) + C m^p on
    the three finest levels m_a < m_b < m_c: Q(0) is extrapolated from m_a, m_b with the
    expected order p, the observed order of the three is checked against p, and
    e_t = Q(1) − Q(0). So m = 1 itself need not be in the asymptotic range when finer
    levels are (the triple dt/8, dt/4, dt/2).
    """
    why: list[str] = []
    lv = sorted(levels)
    q1 = dict(lv).get(1.0)
    if len(lv) < 2 or q1 is None:
        return None, None, ["a time companion has no value"]
    (ma, qa), (mb, qb) = lv[0], lv[1]
    C = (qb - qa) / (mb**order - ma**order)
    e_t = q1 - (qa - C * ma**order)
    p_obs = None
    if len(lv) < 3:
        why.append("no third time level to check the order")
        return e_t, p_obs, why
    mc, qc = lv[2]
    d1, d2 = qb - qa, qc - qb
    floor = NOISE_RTOL * max(1.0, abs(Q))
    if abs(d1) <= floor and abs(d2) <= floor:
        return e_t, None, why  # the time error is at round-off on every level
    if abs(d1) > 0.0 and abs(d2) > 0.0:
        p_obs = math.log(abs(d2) / abs(d1)) / math.log(mc / mb)
        if abs(p_obs - order) > ORDER_TOL * order:
            why.append(f"observed order {p_obs:.2f}, expected {order:g}")
        elif d1 * d2 < 0.0:
            why.append("the time levels do not converge monotonically")
    else:
        why.append("time levels inconclusive")
    return e_t, p_obs, why


#: the time levels (multipliers of dt or rtol) in the order :func:`estimate_errors` asks
#: for them (its triples, coarse first); :func:`run_companions` computes them in this order
LEVELS = (2.0, 4.0, 0.25, 0.5, 0.125)


def _space_companion(scene, Mc: int) -> dict:
    """The spatially converged companion at the run's own step (m = 1)."""
    quick = _without_milestones(scene)
    space = _run_companion(scene, Mc, **quick)
    if quick and space.get("located_events"):  # the steps after an event land on them
        space = _run_companion(scene, Mc)
    return space


def companion_modes(scene) -> int:
    """The companion's modes: at least COMPANION_MODES, twice the run's (modal model)."""
    modes = scene["modes"] if scene["model"] == "modal" else 0
    return max(COMPANION_MODES, 2 * int(modes or 0))


def run_companions(scene) -> dict:
    """Every companion the estimate of a run of ``scene`` may ask for, ahead of the run.

    The companions depend on the scene alone, not on the run's results, so they can be
    computed beside the run (the post-processing worker does, :mod:`fe_frog.postprocess`)
    and handed to :func:`estimate_errors`, which then gives the same numbers bit for bit.
    Keys: ``"space"`` and the multipliers of :data:`LEVELS`.
    """
    Mc = companion_modes(scene)
    out: dict = {"space": _space_companion(scene, Mc)}
    for m in LEVELS:
        out[m] = _run_companion(scene, Mc, **_level_changes(scene, m))
    return out


def estimate_errors(scene, q_run: dict[str, float], *, regime: str | None,
                    events: float | None, dt_fixed: float | None, solve_s: float,
                    companions: dict | None = None) -> dict:  # fmt: skip
    """The ``error_estimate`` section of a run's summary.

    Args:
        scene: the run's scene (as run: after planning).
        q_run: the run's quantities (:func:`quantities_of`).
        regime: the run's regime.
        events: the run's stick intervals per cycle (:func:`events_per_cycle`).
        dt_fixed: the run's fixed step (None when adaptive), for the grid-lock test.
        solve_s: the run's own solve time (for ``cost_fraction``).
        companions: companions computed ahead (:func:`run_companions`); those missing
            are computed here.

    Returns:
        ``{quantity: {"relative", "absolute", "reliable", "space", "time",
        "observed_order"}, "method", "cost_fraction", "reliable", "reasons"}``.
    """
    t0 = time.perf_counter()
    Mc = companion_modes(scene)
    ahead = companions or {}
    space = ahead["space"] if "space" in ahead else _space_companion(scene, Mc)
    order = _expected_order(scene)
    what = "tolerance rtol" if scene["adaptive"] else "step dt"
    levels: dict[float, dict] = {}

    def run_levels(ms):
        for m in ms:
            if m not in levels:
                levels[m] = ahead[m] if m in ahead else \
                    _run_companion(scene, Mc, **_level_changes(scene, m))  # fmt: skip

    def problems(c: dict, name: str) -> list[str]:
        """Why companion ``c`` cannot stand for the run (empty: it can)."""
        if "error" in c:
            return [f"{name} stopped ({c['error']})"]
        if c["regime"] != regime:
            return [f"{name} is in another regime ({c['regime']!r}, the run {regime!r})"]
        if events is not None and c["events_per_cycle"] is not None and (
            round(c["events_per_cycle"]) != round(events)
        ):
            return [f"{name} has {c['events_per_cycle']:.3g} stick phases per cycle, "
                    f"the run {events:.3g}"]  # fmt: skip
        return []

    def time_error(name: str, Q: float, qs: float, ms: tuple[float, ...]):
        """The time error from the levels ``ms`` (besides m = 1, which is the space companion)."""
        run_levels(m for m in ms if m != 1.0)
        used = [m for m in ms if m != 1.0]
        why = [w for m in used
               for w in problems(levels[m], f"the time companion at {what} x {m:g}")]
        vals = {1.0: qs}
        vals.update((m, levels[m]["q"][name]) for m in used if name in levels[m].get("q", {}))
        e_t, p_obs, why_t = _time_error(list(vals.items()), order, Q)
        return e_t, p_obs, why + why_t

    # the coarser levels 2 dt, 4 dt first (cheapest); where they are not in the asymptotic
    # range (or fail), finer triples are tried, and the finest triple that checks out is used
    TRIPLES = ((1.0, 2.0, 4.0), (0.25, 0.5, 1.0), (0.125, 0.25, 0.5))
    reasons = problems(space, "the spatially converged companion")
    if dt_fixed is not None and grid_locked(q_run.get("period"), dt_fixed):
        n = round(q_run["period"] / dt_fixed)
        reasons.append(
            f"the period is locked to the step grid (T = {n} dt): it converges at O(dt)"
        )
    q_space = space.get("q", {})
    names = [k for k in q_run if k in q_space]
    chosen: dict = {}
    for ms in TRIPLES:
        res = {k: time_error(k, q_run[k], q_space[k], ms) for k in names}
        for k in names:  # a finer triple replaces a coarser one unless only that checks out
            if k not in chosen or not res[k][2] or chosen[k][2]:
                chosen[k] = res[k]
        if all(not chosen[k][2] for k in names):
            break
    method = (
        f"space: modal companion, {Mc} modes, same dt and scheme; time: Richardson on the "
        f"companion at {what} x {', '.join(f'{m:g}' for m in sorted(levels))} "
        f"(the finest triple of levels that checks out; expected order {order:g})"
    )
    out: dict = {}
    for name, Q in q_run.items():
        qs = q_space.get(name)
        row: dict = {"reliable": False}
        e_s = Q - qs if qs is not None else None
        if qs is None:
            e_t, p_obs, why_q = None, None, ["the spatially converged companion has no value"]
        else:
            e_t, p_obs, why_q = chosen[name]
        if e_s is not None and e_t is not None:
            a = abs(e_s) + abs(e_t)
            row.update(absolute=a, relative=a / abs(Q) if Q != 0.0 else None,
                       space=e_s, time=e_t)  # fmt: skip
        else:
            row.update(absolute=None, relative=None, space=e_s, time=e_t)
        row["observed_order"] = p_obs
        row["reliable"] = not reasons and not why_q and row["absolute"] is not None
        if why_q:
            row["why_unreliable"] = why_q
        out[name] = row
    keys = ("regime", "steps", "seconds", "error", "fastest_phase")
    out["method"] = method
    out["companions"] = {
        "space": {k: space[k] for k in keys if k in space},
        "time": [{"multiplier": m, **{k: c[k] for k in keys if k in c}}
                 for m, c in sorted(levels.items())],
        "modes": Mc,
    }
    used = [space, *levels.values()]
    out["companions"]["seconds"] = sum(c.get("seconds", 0.0) for c in used)
    out["companions"]["where"] = "ahead, beside the run" if ahead else "after the run"
    extra = time.perf_counter() - t0
    out["seconds"] = extra
    out["cost_fraction"] = extra / solve_s if solve_s > 0.0 else None
    out["reliable"] = not reasons and all(
        r["reliable"] for k, r in out.items() if isinstance(r, dict) and "reliable" in r
    )
    out["reasons"] = reasons
    return out


def unavailable(reason: str, *, warn: bool = False) -> dict:
    """The ``error_estimate`` section of a run without one (``warn``: say so on stderr)."""
    return {"method": "none", "reliable": False, "reasons": [reason], "cost_fraction": 0.0,
            "warn": warn}  # fmt: skip


def format_estimate(q_run: dict[str, float], est: dict) -> str:
    """``period 4.5678 ± 1.4e-4 (3e-5 rel.), ...`` for the CLI's last line."""
    parts = []
    for name, Q in q_run.items():
        r = est.get(name)
        if not r or r.get("absolute") is None:
            continue
        mark = "" if r["reliable"] else " (unreliable)"
        rel = f" ({r['relative']:.1g} rel.)" if r.get("relative") is not None else ""
        parts.append(f"{name} {Q:.6g} ± {r['absolute']:.2g}{rel}{mark}")
    return ", ".join(parts)
