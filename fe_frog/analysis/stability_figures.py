"""The figures of section 5 as PNG, each with a CSV of its data beside it.

* Fig. 3 -- graphical solution of eq. (33) for the paper's four cases;
* Fig. 4 -- the critical ε̃ against Bi, exact (Δ(iω) = 0) and from the cubic (45);
* Fig. 5a -- the period 2π/ω̃ at the stability boundary against Bi;
* Fig. 5b -- the stationary speed v_st against Bi, in m/s and non-dimensional.

Matplotlib is used through its object API with the Agg canvas (no pyplot, no global
backend state). This module imports no DOLFINx and writes only when called; call it on
one MPI rank.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fe_frog.analysis.stability import BiSweep, stationary_solutions, sweep_Bi
from fe_frog.core.parameters import Parameters
from fe_frog.output.series import write_csv
from fe_frog.physics.friction import Friction, Stribeck

__all__ = ["FIG3_CASES", "default_friction", "make_figures"]

#: The four cases of Fig. 3 and section 5: (m0, Bi).
FIG3_CASES: tuple[tuple[float, float], ...] = ((0.14, 20.0), (0.1, 20.0), (0.1, 5.0),
                                               (0.14, 5.0))


def default_friction() -> Friction:
    """The paper's Stribeck law (43) with (44), ε0 = 1e-4, v* of the paper's steel."""
    return Friction(Stribeck(), Parameters.resolve().v_star, mode="regularized", eps0=1e-4)


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=130)
    return path


def _fig3(out: Path, friction: Friction, gamma: float,
          cases: Sequence[tuple[float, float]]) -> dict[str, Path]:
    v_lin = np.linspace(0.0, 130.0, 1301)[1:]
    v_log = np.geomspace(1e-6, 200.0, 1200)
    fig = Figure(figsize=(11, 4.5))
    ax1, ax2 = fig.subplots(1, 2)
    F_lin, F_log = friction.array(v_lin), friction.array(v_log)
    ax1.plot(v_lin, F_lin, "k--", label="F(v) (43)-(44)")
    ax2.plot(v_log, F_log, "k--", label="F(v)")
    roots_rows = []
    curves = []
    for k, (m0, Bi) in enumerate(cases, 1):
        g_lin = m0 / (1.0 + gamma * m0 * v_lin / Bi)
        g_log = m0 / (1.0 + gamma * m0 * v_log / Bi)
        curves.append((g_lin, g_log))
        (line,) = ax1.plot(v_lin, g_lin, label=f"{k}: m0={m0:g}, Bi={Bi:g}")
        ax2.plot(v_log, g_log, color=line.get_color())
        for st in stationary_solutions(friction, m0=m0, Bi=Bi, gamma=gamma):
            for ax in (ax1, ax2):
                if ax is ax1 and st.v_st < 1.0:
                    continue
                ax.plot([st.v_st], [st.F], "o", color=line.get_color(), mfc="none", ms=7)
            ax2.annotate(f"{st.v_st:.3g}", (st.v_st, st.F), textcoords="offset points",
                         xytext=(4, 4), fontsize=7, color=line.get_color())
            roots_rows.append([k, m0, Bi, st.v_st, st.v_st_SI, st.F, st.F_prime, st.p_st,
                               st.nu, st.zone])
    vmin = [x for x in friction.kinks() if x > friction.eps0]
    for x in vmin:
        ax1.axvline(x, color="0.7", lw=0.8)
        ax2.axvline(x, color="0.7", lw=0.8)
    if friction.regularized:
        ax2.axvline(friction.eps0, color="0.7", lw=0.8, ls=":")
    ax1.set(xlabel="non-dimensional speed v", ylabel="F(v), m0/(1 + γ m0 v/Bi)",
            title="Fig. 3: graphical solution of (33)", ylim=(0.0, 0.16))
    ax2.set(xscale="log", xlabel="v (log scale: the regularization zone of (44))",
            title=f"roots (circles); γ = {gamma:.4g}", ylim=(0.0, 0.16))
    ax1.legend(fontsize=8)
    fig.tight_layout()
    png = _save(fig, out / "fig3_stationary.png")
    header = ["v", "F", *[f"rhs_case{k}" for k in range(1, len(cases) + 1)]]
    v_all = np.concatenate([v_log, v_lin])
    order = np.argsort(v_all)
    F_all = np.concatenate([F_log, F_lin])[order]
    cols = [np.concatenate([gl, gi])[order] for gi, gl in curves]
    csv_path = write_csv(out / "fig3_stationary.csv", header,
                          zip(v_all[order], F_all, *cols, strict=True))
    roots_csv = write_csv(out / "fig3_roots.csv",
                           ["case", "m0", "Bi", "v_st", "v_st_SI", "F", "F_prime", "p_st",
                            "nu", "zone"], roots_rows)
    return {"fig3": png, "fig3_csv": csv_path, "fig3_roots_csv": roots_csv}


def _sweep_csv(out: Path, sweep: BiSweep) -> Path:
    keys = ["Bi", "branch", "v_st", "v_st_SI", "F_prime", "c0", "zone", "eps_exact",
            "omega_exact", "period_exact", "eps_cubic", "omega_cubic", "period_cubic",
            "eps_formula", "eps_second", "eps_cubic_hurwitz", "verdict"]
    return write_csv(out / "stability_vs_Bi.csv", keys, ([r[k] for k in keys]
                                                          for r in sweep.rows))


def _finite(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float).copy()
    a[~np.isfinite(a) | (a <= 0)] = np.nan
    return a


def _fig4_5(out: Path, sweep: BiSweep) -> dict[str, Path]:
    trans = {(t["kind"], t["branch"]): t["Bi"] for t in sweep.transitions}
    relevant = [b for b in sweep.branches
                if np.any(np.isfinite(_finite(sweep.branch(b)["eps_exact"])))
                or np.all(sweep.branch(b)["c0"] > 0)]
    paths: dict[str, Path] = {}
    Bi_all = np.array([r["Bi"] for r in sweep.rows])
    xlim = (float(Bi_all.min()), float(Bi_all.max())) if Bi_all.size else (0.0, 1.0)
    # Fig. 4
    fig = Figure(figsize=(7, 4.8))
    ax = fig.subplots()
    for b in relevant:
        d = sweep.branch(b)
        lab = f" (branch {b})" if len(relevant) > 1 else ""
        (ln,) = ax.plot(d["Bi"], _finite(d["eps_exact"]), "-", label="exact, Δ(iω) = 0" + lab)
        ax.plot(d["Bi"], _finite(d["eps_cubic"]), "--", color=ln.get_color(),
                label="cubic (45)" + lab)
        ax.plot(d["Bi"], _finite(d["eps_cubic_hurwitz"]), ":", color=ln.get_color(),
                label="cubic, all Hurwitz conditions" + lab)
        for kind, ls in (("exact", "-"), ("cubic", "--")):
            x = trans.get((kind, b))
            if x is None:
                continue
            ax.axvline(x, color=ln.get_color(), ls=ls, lw=0.8, alpha=0.6)
            ax.annotate(f"{kind}: stable for every ε1 from Bi = {x:.4g}", (x, 0.03),
                        xycoords=("data", "axes fraction"), fontsize=7, rotation=90,
                        ha="right", va="bottom")
            if kind == "exact" and x < xlim[1]:
                ax.axvspan(x, xlim[1], color="0.9", zorder=0)
    ax.set(yscale="log", xlabel="Bi", ylabel="critical ε̃", xlim=xlim,
           title=f"Fig. 4: critical ε1 against Bi (m0 = {sweep.m0:g}, γ = {sweep.gamma:.4g})")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    paths["fig4"] = _save(fig, out / "fig4_eps_tilde.png")
    # Fig. 5a
    fig = Figure(figsize=(7, 4.8))
    ax = fig.subplots()
    for b in relevant:
        d = sweep.branch(b)
        lab = f" (branch {b})" if len(relevant) > 1 else ""
        (ln,) = ax.plot(d["Bi"], _finite(d["period_exact"]), "-", label="exact 2π/ω̃" + lab)
        ax.plot(d["Bi"], _finite(d["period_cubic"]), "--", color=ln.get_color(),
                label="cubic 2π/√(b1/b3) at (45)" + lab)
    ax.set(xlabel="Bi", ylabel="period T at the stability boundary", xlim=xlim,
           title="Fig. 5a: period at ε1 = ε̃ against Bi")
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths["fig5a"] = _save(fig, out / "fig5a_period.png")
    # Fig. 5b
    fig = Figure(figsize=(7, 4.8))
    ax = fig.subplots()
    for b in sweep.branches:
        d = sweep.branch(b)
        lab = "v_st" if len(sweep.branches) == 1 else f"branch {b} ({d['zone'][-1]})"
        ax.plot(d["Bi"], d["v_st_SI"], "-", label=lab)
    for bk, wk in zip(sweep.Bi_kink, sweep.v_kink, strict=True):
        if not xlim[0] <= bk <= xlim[1]:
            continue
        ax.axvline(bk, color="0.6", lw=0.8, ls=":")
        ax.axhline(wk * sweep.v_star, color="0.6", lw=0.8, ls=":")
        ax.annotate(f"kink of F: v = {wk * sweep.v_star:.3g} m/s at Bi = {bk:.4g}",
                    (xlim[0], wk * sweep.v_star), fontsize=7, va="bottom", color="0.4")
    ax.set(xlabel="Bi", ylabel="v_st [m/s]", xlim=xlim,
           title=f"Fig. 5b: stationary speed against Bi (m0 = {sweep.m0:g})")
    sec = ax.secondary_yaxis("right", functions=(lambda x: x / sweep.v_star,
                                                 lambda x: x * sweep.v_star))
    sec.set_ylabel(f"non-dimensional v_st = v/v*, v* = {sweep.v_star:.3g} m/s")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    paths["fig5b"] = _save(fig, out / "fig5b_v_st.png")
    csv_path = _sweep_csv(out, sweep)
    for k in ("fig4", "fig5a", "fig5b"):
        paths[f"{k}_csv"] = csv_path
    return paths


def make_figures(
    out_dir: str | Path,
    *,
    friction: Friction | None = None,
    gamma: float | None = None,
    m0: float = 0.14,
    Bi_range: tuple[float, float] = (1.0, 10.0),
    n_Bi: int = 181,
    cases: Sequence[tuple[float, float]] = FIG3_CASES,
) -> dict[str, Path]:
    """Write Figs. 3, 4, 5a and 5b (PNG) with their CSV data into ``out_dir``.

    Args:
        out_dir: output folder (created).
        friction: the friction; default :func:`default_friction`.
        gamma: γ; default the paper's steel (1.868).
        m0: m0 of the Bi sweep (Figs. 4, 5).
        Bi_range: the Bi interval of the sweep.
        n_Bi: number of Bi values (the finite/inf transitions are located exactly).
        cases: the (m0, Bi) pairs of Fig. 3.

    Returns:
        Name → path, for the PNGs (``fig3``, ``fig4``, ``fig5a``, ``fig5b``), their CSVs
        (``*_csv``; Figs. 4, 5 share ``stability_vs_Bi.csv``) and ``fig3_roots_csv``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    friction = default_friction() if friction is None else friction
    gamma = Parameters.resolve().gamma if gamma is None else float(gamma)
    lo, hi = float(Bi_range[0]), float(Bi_range[1])
    Bi = np.linspace(lo, hi, int(n_Bi))
    sweep = sweep_Bi(friction, m0=m0, gamma=gamma, Bi_values=Bi)
    extra = [t["Bi"] for t in sweep.transitions]
    if extra:  # resolve each jump to inf: points just below and above it
        Bi = np.unique(np.concatenate([Bi, *[[x * (1 - 1e-5), x * (1 + 1e-5)] for x in extra]]))
        transitions = sweep.transitions
        sweep = sweep_Bi(friction, m0=m0, gamma=gamma, Bi_values=Bi, locate_transitions=False)
        sweep.transitions = transitions
    paths = _fig3(out, friction, gamma, cases)
    paths.update(_fig4_5(out, sweep))
    return paths
