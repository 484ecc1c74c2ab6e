"""Bifurcation diagram in ε1 and regime map over (Bi, ε1): PNG + CSV.

:func:`bifurcation_diagram` puts together, for one scene (default: the paper's case 4
on the modal model):

* the stationary state of eq. (33) with its linear stability (:mod:`fe_frog.analysis.stability`):
  stable below the Hopf point ε̃, unstable above; the linear period 2π/Im s1;
* the attractors found by time stepping, continued upward and downward in ε1 from
  the previous point's checkpoint (:mod:`fe_frog.studies.continuation`): the hysteresis window;
* the periodic orbits by shooting (:mod:`fe_frog.analysis.shooting`): the unstable cycles born
  at ε̃, which time stepping cannot see, and the stable stick-slip cycles, which
  meet at the fold of cycles, the lower end of the bistable window.

:func:`regime_map` runs a sweep from rest over a (Bi, ε1) grid and draws the regimes
with the exact and cubic critical curves ε̃(Bi) of Fig. 4
(:func:`fe_frog.analysis.stability.sweep_Bi`).

Both are collective over ``comm`` (the sweeps and the finite-difference columns are
spread over its ranks); rank 0 writes the files. Both can be re-run cheaply: the
sweeps resume from their point files, and the orbits are cached in ``orbits.json``
(keyed by their settings).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from fe_frog.config.scene import Scene
from fe_frog.output.series import write_csv

__all__ = ["REGIME_STYLE", "bifurcation_diagram", "orbit_branches", "regime_map",
           "stationary_branch"]  # fmt: skip

#: The model of the diagrams: 16 Robin modes match the 64-cell FE period at ε1 = 800 to
#: 5e-6 (docs/bifurcation.md); dt = 5e-3 changes it by 7e-6.
DEFAULT_SCENE = {"model": "modal", "modes": 16, "dt": 5e-3}


def _comm(comm):
    if comm is None:
        from mpi4py import MPI

        return MPI.COMM_WORLD
    return comm


def _write_csv(path: Path, rows: list[dict]) -> None:
    """The rows (dicts with the first row's keys as columns) as a CSV table."""
    if not rows:
        path.write_text("")
        return
    cols = list(rows[0])
    write_csv(path, cols, ([r.get(k) for k in cols] for r in rows))


# --------------------------------------------------------------------------- pieces
def stationary_branch(scene: Scene, eps_values) -> list[dict]:
    """The stationary state against ε1: leading root s1 of (41), stability, 2π/Im s1."""
    from fe_frog.analysis import stability
    g = scene.groups
    states = [s for s in stability.stationary_solutions(
        scene.friction, m0=g["m0"], Bi=g["Bi"], gamma=g["gamma"])
        if s.zone not in ("regularization", "stick")]  # fmt: skip
    st = max(states, key=lambda s: s.v_st)
    rows = []
    for e in eps_values:
        s1 = complex(stability.leading_roots(st, float(e), n=1)[0])
        rows.append({"eps1": float(e), "v_st": st.v_st, "p_st": st.p_st, "re_s1": s1.real,
                     "im_s1": s1.imag, "stable": s1.real < 0,
                     "period_linear": 2 * math.pi / abs(s1.imag) if s1.imag else None})  # fmt: skip
    return rows


def orbit_branches(comm, scene: Scene, *, eps_start: float = 800.0, quick: bool = False,
                   callback=None) -> dict:  # fmt: skip
    """Shooting: the unstable cycles from the Hopf point, the stable ones from ``eps_start``.

    The unstable branch is followed from ε̃ until it grazes ż = 0; the stable
    stick-slip branch from the cycle at ``eps_start`` downward until its stability
    changes (at the fold of cycles).

    Returns ``{"unstable": Branch, "stable": Branch, "fold": dict, "start": Orbit}``.
    """
    from fe_frog.analysis.arclength import (
        continue_orbits,
        locate_fold,
        stop_at_grazing,
        stop_at_stability_change,
    )
    from fe_frog.analysis.shooting import ShootingProblem

    pb = ShootingProblem(comm, scene)
    x0, T0 = pb.guess_from_run(eps_start, tau=60.0)
    start = pb.solve(x0, T0, eps_start)
    if callback:
        callback(start)
    kw = {"max_points": 6, "ds_max": 0.4} if quick else {"max_points": 200, "ds_max": 0.1}
    unstable = continue_orbits(comm, scene, problem=pb, ds=0.05 if quick else 0.02,
                               stop=stop_at_grazing(pb.eps0), callback=callback,
                               eps_stop=(100.0, eps_start), **kw)  # fmt: skip
    kw = {"max_points": 4, "ds_max": 0.4} if quick else {"max_points": 200, "ds_max": 0.1}
    stable = continue_orbits(comm, scene, problem=pb, start=start, direction=-1,
                             ds=0.1 if not quick else 0.3,
                             stop=stop_at_stability_change(True), callback=callback,
                             eps_stop=(100.0, eps_start), **kw)  # fmt: skip
    if not quick:
        # The stable branch turns onto the unstable one in a corner of width ~0.01 in eps1,
        # where its stick phase vanishes, and a step of the continuation jumps over it.
        # Approach it from the last stable orbit in rounds of smaller and smaller steps,
        # each stopped where the stability changes or the monodromy is not trustworthy.
        n_stable = sum(1 for o in stable.orbits if o.stable)
        pts = stable.points[:n_stable]
        h, why = 0.003, stable.stop_reason
        while pts and h >= 1e-4:
            fine = continue_orbits(comm, scene, problem=pb, start=pts[-1].orbit, direction=-1,
                                   ds=h, ds_max=h, ds_min=h / 8, max_points=40,
                                   stop=stop_at_stability_change(True), callback=callback,
                                   eps_stop=(100.0, eps_start))  # fmt: skip
            good = [bp for bp in fine.points if bp.orbit.stable]
            s0 = pts[-1].s
            for bp in good:
                bp.s += s0
            pts += good
            why = fine.stop_reason
            h /= 4
        stable.points = pts
        stable.stop_reason = f"refined towards the corner; last: {why}"
    return {"unstable": unstable, "stable": stable, "fold": locate_fold(unstable, stable),
            "start": start}  # fmt: skip


def _orbit_rows(branches: dict) -> list[dict]:
    rows = []
    for name in ("stable", "unstable"):
        pts = branches[name].points
        if name == "stable":
            pts = [None, *pts]  # the start orbit first
        for bp in pts:
            o = branches["start"] if bp is None else bp.orbit
            rows.append({
                "branch": name, "eps1": o.eps1, "T": o.T, "stable": o.stable,
                "zdot_amp": o.amplitude, "zdot_max": o.stats["zdot_max"],
                "zdot_min": o.stats["zdot_min"], "p_amp": o.stats["p_max"] - o.stats["p_min"],
                "p_max": o.stats["p_max"], "p_min": o.stats["p_min"],
                "stick_fraction": o.stats["stick_fraction"],
                "leading_re": o.leading.real, "leading_im": o.leading.imag,
                "leading_abs": abs(o.leading), "trivial": o.trivial.real,
                "iterations": o.iterations, "s": 0.0 if bp is None else bp.s,
            })  # fmt: skip
    return rows


# --------------------------------------------------------------------------- diagram
def bifurcation_diagram(
    out_dir: str | Path,
    *,
    comm=None,
    scene: dict | None = None,
    eps_values=None,
    settle: dict | None = None,
    quick: bool = False,
    recompute: bool = False,
    progress: bool | None = False,
) -> dict:
    """The bifurcation diagram of ż amplitude and period against ε1 (see the module docstring).

    Args:
        out_dir: output folder (``bifurcation.png``, ``continuation.csv``,
            ``orbits.csv``, ``stationary.csv``, ``bifurcation.json``, the sweep in
            ``continuation/``).
        comm: communicator (default COMM_WORLD).
        scene: scene keys (default :data:`DEFAULT_SCENE`; case 4 otherwise).
        eps_values: ε1 of the time-stepping continuation (default
            :data:`fe_frog.studies.continuation.DEFAULT_EPS`).
        settle: the continuation's settle rule (default
            :data:`fe_frog.studies.continuation.DEFAULT_SETTLE`).
        quick: a coarse, fast version (for tests and previews).
        recompute: recompute the orbits even when ``orbits.json`` matches.
        progress: progress lines of the continuation sweep.

    Returns:
        Paths of the files written, and the measured summary (fold, edges), on every rank.
    """
    from fe_frog.analysis import stability
    from fe_frog.studies import continuation
    comm = _comm(comm)
    out = Path(out_dir)
    keys = {**DEFAULT_SCENE, **(scene or {})}
    if eps_values is None:
        eps_values = (400.0, 436.0, 440.0, 500.0, 580.0, 600.0, 650.0, 800.0) if quick \
            else continuation.DEFAULT_EPS  # fmt: skip
    if settle is None:
        settle = {"chunk": 40.0, "rtol": 1e-3, "atol": 1e-6, "tau_max": 400.0} if quick \
            else dict(continuation.DEFAULT_SETTLE)  # fmt: skip
    sc = Scene.default().replace(**keys)
    if comm.rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    comm.barrier()
    # 1. time-stepping continuation, upward and downward
    spec = continuation.hysteresis_spec(eps_values, scene={k: v for k, v in keys.items()
                                                           if k != "model"},
                                        settle=settle, model=keys.get("model", "fe"))  # fmt: skip
    hyst = continuation.run_hysteresis(comm, out / "continuation", spec, progress=progress)
    # 2. periodic orbits by shooting (cached)
    cache = out / "orbits.json"
    config = {"scene": keys, "quick": quick, "version": 4}  # bump when the orbit data change
    cached = None
    if comm.rank == 0 and cache.is_file() and not recompute:
        try:
            data = json.loads(cache.read_text())
            cached = data if data.get("config") == json.loads(json.dumps(config)) else None
        except ValueError:
            cached = None
    cached = comm.bcast(cached, root=0)
    if cached is None:
        br = orbit_branches(comm, sc, quick=quick)
        orbit_rows = _orbit_rows(br)
        fold = br["fold"]
        stops = {k: br[k].stop_reason for k in ("unstable", "stable")}
    else:
        orbit_rows, fold, stops = cached["rows"], cached["fold"], cached["stops"]
    # 3. the stationary branch and the Hopf point
    eps_all = [r["eps1"] for r in orbit_rows] + list(eps_values)
    lo, hi = 0.95 * min(eps_all), 1.05 * max(eps_all)
    stat = stationary_branch(sc, np.linspace(lo, hi, 81))
    crit = stability.critical_eps1_of(_sliding_state(sc))
    edges = continuation.hysteresis_edges(hyst, v_scale=stat[0]["v_st"])
    summary = {
        "scene": keys, "quick": quick, "eps_tilde": crit.eps_tilde, "omega_tilde": crit.omega,
        "period_hopf": crit.period, "fold": fold, "edges": edges, "orbit_stops": stops,
    }  # fmt: skip
    paths = {}
    if comm.rank == 0:
        cont_rows = [{k: r.get(k) for k in ("chain", "step", "eps1", "regime", "settled",
                                            "zdot_amp", "zdot_max", "zdot_min", "p_amp",
                                            "period", "stick_fraction", "tau_start", "tau_end",
                                            "status", "error")}
                     for ch in ("up", "down") for r in hyst[ch]]  # fmt: skip
        _write_csv(out / "continuation.csv", cont_rows)
        _write_csv(out / "orbits.csv", orbit_rows)
        _write_csv(out / "stationary.csv", stat)
        cache.write_text(json.dumps({"config": config, "rows": orbit_rows, "fold": fold,
                                     "stops": stops}, default=str))  # fmt: skip
        (out / "bifurcation.json").write_text(json.dumps(summary, indent=1, default=str))
        _plot_diagram(out / "bifurcation.png", cont_rows, orbit_rows, stat, summary)
        paths = {name: str(out / name) for name in ("bifurcation.png", "continuation.csv",
                 "orbits.csv", "stationary.csv", "bifurcation.json")}  # fmt: skip
    return comm.bcast({"paths": paths, "summary": summary}, root=0)


def _sliding_state(sc: Scene):
    from fe_frog.analysis import stability
    g = sc.groups
    states = [s for s in stability.stationary_solutions(
        sc.friction, m0=g["m0"], Bi=g["Bi"], gamma=g["gamma"])
        if s.zone not in ("regularization", "stick")]  # fmt: skip
    return max(states, key=lambda s: s.v_st)


def _plot_diagram(path: Path, cont: list[dict], orbits: list[dict], stat: list[dict],
                  summary: dict) -> None:  # fmt: skip
    from fe_frog.output.plotting import new_figure

    fig = new_figure(figsize=(7.5, 10.5))
    axes = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2, 1.6]})
    ax_a, ax_t, ax_m = axes
    eh, fold = summary["eps_tilde"], summary.get("fold") or {}
    ef = fold.get("eps1")
    for ax in axes:
        if ef is not None:
            ax.axvspan(ef, eh, color="0.92", zorder=0)
        ax.axvline(eh, color="0.5", lw=0.8, ls=":")
        if ef is not None:
            ax.axvline(ef, color="0.5", lw=0.8, ls=":")
    # stationary branch
    e = np.array([r["eps1"] for r in stat])
    stab = np.array([r["stable"] for r in stat])
    ax_a.plot(e[stab], 0 * e[stab], "k-", lw=2, label="stationary, stable (eq. 41)")
    ax_a.plot(e[~stab], 0 * e[~stab], "k--", lw=1.2, label="stationary, unstable")
    per = np.array([r["period_linear"] or np.nan for r in stat], float)
    ax_t.plot(e, per, "k:", lw=1.2, label=r"linear $2\pi/\mathrm{Im}\,s_1$")
    ax_a.plot([eh], [0.0], "ko", ms=7, mfc="w", label=rf"Hopf $\tilde\varepsilon$ = {eh:.2f}")
    ax_t.plot([eh], [summary["period_hopf"]], "ko", ms=7, mfc="w")
    # orbits: solid where stable, dashed where unstable (by each orbit's multipliers)
    labels = {True: "cycles, stable (shooting)", False: "cycles, unstable (shooting)"}
    for name in ("stable", "unstable"):
        rs = sorted((r for r in orbits if r["branch"] == name), key=lambda r: r["s"])
        i = 0
        while i < len(rs):
            j = i
            while j + 1 < len(rs) and rs[j + 1]["stable"] == rs[i]["stable"]:
                j += 1
            seg = rs[i : j + 2] if j + 1 < len(rs) else rs[i : j + 1]
            st = rs[i]["stable"]
            style = "-" if st else "--"
            x = [r["eps1"] for r in seg]
            ax_a.plot(x, [r["zdot_amp"] for r in seg], "r" + style, lw=1.6,
                      label=labels.pop(st, None))  # fmt: skip
            ax_t.plot(x, [r["T"] for r in seg], "r" + style, lw=1.6)
            ax_m.semilogy(x, [max(r["leading_abs"], 1e-12) for r in seg], "r" + style, lw=1.4)
            i = j + 1
    ax_m.text(0.99, 0.3, "stable stick-slip cycles: |mu| ~ 1e-8 is the finite-difference "
              "floor (the stick phase resets the state)", transform=ax_m.transAxes,
              ha="right", fontsize=7)  # fmt: skip
    if ef is not None:
        what = f"fold of cycles {ef:.2f}" if fold.get("kind") != "not reached" else \
            f"fold of cycles <= {ef:.2f} (not reached)"  # fmt: skip
        ax_a.plot([ef], [fold.get("zdot_amp")], "rs", ms=6, label=what)
    # time stepping
    for ch, mk, col, lab in (("up", "^", "tab:blue", "time stepping, ε1 up"),
                             ("down", "v", "tab:orange", "time stepping, ε1 down")):  # fmt: skip
        rs = [r for r in cont if r["chain"] == ch and r["zdot_amp"] is not None]
        ok = [r for r in rs if r.get("settled") is not False]
        bad = [r for r in rs if r.get("settled") is False]
        ax_a.plot([r["eps1"] for r in ok], [r["zdot_amp"] for r in ok], mk, color=col, ms=6,
                  label=lab, ls="none")  # fmt: skip
        if bad:
            ax_a.plot([r["eps1"] for r in bad], [r["zdot_amp"] for r in bad], mk, color=col,
                      mfc="w", ms=6, ls="none", label=f"{lab}: not settled")  # fmt: skip
        rp = [r for r in ok if r.get("period") and r["zdot_amp"] > 1e-2]
        ax_t.plot([r["eps1"] for r in rp], [r["period"] for r in rp], mk, color=col, ms=5,
                  ls="none")  # fmt: skip
    ax_m.axhline(1.0, color="k", lw=0.8)
    ax_a.set_ylabel(r"$\dot z_{max} - \dot z_{min}$")
    ax_t.set_ylabel("period T")
    ax_m.set_ylabel(r"|leading Floquet $\mu$|")
    ax_m.set_xlabel(r"$\varepsilon_1$")
    ax_a.legend(fontsize=7.5, loc="upper left")
    ax_t.legend(fontsize=7.5, loc="upper right")
    sc = summary["scene"]
    ax_a.set_title(f"case 4 (m0 = 0.14, Bi = 5): {sc.get('model')}"
                   + (f" M = {sc.get('modes')}" if sc.get("model") == "modal" else "")
                   + f", dt = {sc.get('dt')}; bistable window shaded", fontsize=9)  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=130)


# --------------------------------------------------------------------------- regime map
#: Colour and marker of each regime in the map.
REGIME_STYLE = {
    "stick-slip": ("tab:red", "s", "stick-slip"),
    "periodic oscillation": ("tab:orange", "D", "periodic oscillation (no stick)"),
    "growing oscillation": ("tab:purple", "^", "growing oscillation"),
    "decaying oscillation": ("tab:cyan", "v", "decaying oscillation (to stationary)"),
    "steady sliding": ("tab:blue", "o", "steady sliding"),
    "rest": ("0.5", "o", "rest"),
    "runaway": ("k", "x", "runaway"),
    "undetermined": ("0.7", ".", "undetermined"),
    "failed": ("k", "+", "failed"),
}


def regime_map(
    out_dir: str | Path,
    *,
    comm=None,
    Bi_values=None,
    eps_values=None,
    tau_end: float | None = None,
    scene: dict | None = None,
    quick: bool = False,
    progress: bool | None = False,
) -> dict:
    """Regimes from rest over a (Bi, ε1) grid with the exact and cubic ε̃(Bi) of Fig. 4.

    Args:
        out_dir: output folder (``regime_map.png``, ``regime_map.csv``,
            ``critical_curves.csv``, the sweep in ``sweep/``).
        comm: communicator (default COMM_WORLD).
        Bi_values: Bi of the grid (default 1..10 by 0.5; quick: 5 values).
        eps_values: ε1 of the grid (default 50..5e4, 19 log-spaced; quick: 5 values).
        tau_end: duration of each run from rest (default 150; quick 60).
        scene: scene keys (default :data:`DEFAULT_SCENE`).
        quick: the coarse version.
        progress: progress lines of the sweep.
    """
    from fe_frog.analysis import stability
    from fe_frog.studies.sweep import read_table, run_sweep, sweep_from_dict

    comm = _comm(comm)
    out = Path(out_dir)
    keys = {**DEFAULT_SCENE, **(scene or {})}
    if Bi_values is None:
        Bi_values = [2.0, 4.0, 5.0, 7.0, 9.0] if quick else \
            [float(b) for b in np.arange(1.0, 10.01, 0.5)]  # fmt: skip
    if eps_values is None:
        eps_values = [100.0, 300.0, 1000.0, 3000.0, 10000.0] if quick else \
            [float(f"{e:.4g}") for e in np.geomspace(50.0, 5e4, 19)]  # fmt: skip
    tau_end = tau_end if tau_end is not None else (60.0 if quick else 150.0)
    model = keys.pop("model", "modal")
    data = {"sweep": {"initial": "rest", "model": model, "tau_end": float(tau_end),
                      "set": keys, "grid": {"Bi": [float(b) for b in Bi_values],
                                            "eps1": [float(e) for e in eps_values]}}}  # fmt: skip
    spec = sweep_from_dict(data, source="fe_frog.studies.bifurcation.regime_map")
    res = run_sweep(comm, spec, out / "sweep", resume=True, progress=progress)
    paths = {}
    if comm.rank == 0:
        rows = read_table(res["table"])
        map_rows = [{k: r.get(k) for k in ("Bi", "eps1", "status", "regime", "period",
                                           "zdot_amp", "p_amp", "stick_fraction", "model",
                                           "modes", "cells", "dt", "error")}
                    for r in rows]  # fmt: skip
        sc = Scene.default().replace(model=model, **keys)
        g = sc.groups
        Bi_fine = np.linspace(min(Bi_values), max(Bi_values), 181)
        sw = stability.sweep_Bi(sc.friction, m0=g["m0"], gamma=g["gamma"],
                                Bi_values=[float(b) for b in Bi_fine])  # fmt: skip
        curves = [{"Bi": r["Bi"], "branch": r["branch"], "eps_exact": r["eps_exact"],
                   "eps_cubic": r["eps_cubic"], "period_exact": r["period_exact"]}
                  for r in sw.rows]  # fmt: skip
        out.mkdir(parents=True, exist_ok=True)
        _write_csv(out / "regime_map.csv", map_rows)
        _write_csv(out / "critical_curves.csv", curves)
        _plot_map(out / "regime_map.png", map_rows, curves, sw.Bi_kink, sw.v_kink, sc,
                  tau_end)  # fmt: skip
        paths = {n: str(out / n) for n in ("regime_map.png", "regime_map.csv",
                                           "critical_curves.csv")}  # fmt: skip
        paths["sweep"] = res["table"]
    return comm.bcast({"paths": paths, "wall_s": res["wall_s"]}, root=0)


def _plot_map(path, rows, curves, Bi_kink, v_kink, sc: Scene, tau_end) -> None:
    from fe_frog.output.plotting import new_figure

    fig = new_figure(figsize=(9.5, 5.5))
    ax = fig.subplots()
    seen = set()
    for r in rows:
        key = r["regime"] if r["status"] == "completed" else "failed"
        col, mk, lab = REGIME_STYLE.get(key, ("0.7", ".", str(key)))
        ax.plot(r["Bi"], r["eps1"], mk, color=col, ms=7, ls="none",
                label=None if key in seen else lab)  # fmt: skip
        seen.add(key)
    for k in sorted({c["branch"] for c in curves}):
        cs = [c for c in curves if c["branch"] == k]
        b = np.array([c["Bi"] for c in cs])
        ex = np.array([c["eps_exact"] for c in cs], float)
        cu = np.array([c["eps_cubic"] for c in cs], float)
        ex[~np.isfinite(ex) | (ex <= 0)] = np.nan
        cu[~np.isfinite(cu) | (cu <= 0)] = np.nan
        ax.plot(b, ex, "k-", lw=1.8, label=r"$\tilde\varepsilon$ exact, eq. (41)" if k == 0
                else None)  # fmt: skip
        ax.plot(b, cu, "k--", lw=1.2, label=r"$\tilde\varepsilon$ cubic, eq. (45)" if k == 0
                else None)  # fmt: skip
    v_star = sc.params.v_star
    b_lo, b_hi = min(c["Bi"] for c in curves), max(c["Bi"] for c in curves)
    for bk, vk in zip(Bi_kink, v_kink, strict=True):
        if vk * v_star > 1e-3 and b_lo <= bk <= b_hi:  # the law's kink, not the (44) one
            ax.axvline(bk, color="0.4", ls=":", lw=1.0,
                       label=f"Bi = {bk:.3f}: v_st at the kink of (43);\n"
                             r"stable for every $\varepsilon_1$ beyond")  # fmt: skip
    ax.set_yscale("log")
    ax.set_xlabel("Bi")
    ax.set_ylabel(r"$\varepsilon_1$")
    g = sc.groups
    ax.set_title(f"regimes from rest (tau = {tau_end:g}), m0 = {g['m0']:g}, gamma = "
                 f"{g['gamma']:.3f}; {sc['model']}", fontsize=9)  # fmt: skip
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
