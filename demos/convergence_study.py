"""Convergence study of the stick-slip limit cycle into results/convergence.

    python demos/convergence_study.py [--out DIR] [--quick]
    mpirun -n 2 python demos/convergence_study.py --quick

Scene: the paper's case 4 (m0 = 0.14, Bi = 5, ε1 = 800, from rest), set-valued friction,
16 cells unless refined. The cycle quantities are those of the run summary
(fe_frog.analysis.diagnostics.diagnose over τ ∈ [3, 18]: 3 cycles started by the located
stick-to-slip events): period T, stick time, max ż, max p, min p. For each study the
observed order is the slope of log|q_k − q_(k+1)| against log(parameter); the table also
shows the last successive difference (the error of the second-finest run, roughly).

Studies: dt (SDIRK2, BDF2), h (P1, P2), the degree (P1 on 2c cells against P2 on c cells,
the same unknowns), the adaptive tolerance, the regularization
ε0 → 0 against the set-valued law, the located event times against dt, and the growth
rate of a velocity-driven run (ν = 2) against the root s1 of Δ1(s) − Bi ν S̄(s) = 0.
Writes convergence.csv, convergence_degree.csv, convergence.json and convergence.png.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

from fe_frog.analysis.diagnostics import crossings, diagnose
from fe_frog.config.scene import Scene
from fe_frog.models.fe.problem import FrogSlider1D

BASE = [("outputs", ["series"]), ("fields", False), ("plots", False), ("checkpoint", False),
        ("cells", 16), ("friction", "set-valued"), ("scheme", "sdirk2")]
QUANTITIES = ("period", "stick", "zdot_max", "p_max", "p_min")
TAU_END, TAIL = 18.0, 15.0 / 18.0


def history(comm, extra):
    pb = FrogSlider1D(comm, Scene.default([*BASE, *extra]))
    keys = ("tau", "zdot", "p", "theta_wall", "stick")
    rows = {k: [] for k in keys}
    events = []
    for info in pb.evolve():
        for k in keys:
            rows[k].append(getattr(info, k))
        if info.event:
            events.append(info.tau)
    steps = pb.counters.steps
    pb.destroy()
    return {k: np.asarray(v, float) for k, v in rows.items()}, np.array(events), steps


def cycle(comm, extra):
    rows, _, steps = history(comm, [("tau_end", TAU_END), *extra])
    d = diagnose(rows["tau"], rows["zdot"], rows["p"], rows["theta_wall"],
                 rows["stick"].astype(bool), tail_fraction=TAIL)
    a = d["amplitudes"]
    q = [d["period"], d["stick_durations"][-1], a["zdot_max"], a["p_max"], a["p_min"]]
    return np.array(q), steps


def orders(param, q):
    """Observed orders from successive differences (slope of a log-log fit)."""
    q = np.atleast_2d(np.asarray(q, float).T).T
    d = np.abs(np.diff(q, axis=0))
    out = []
    for j in range(q.shape[1]):
        ok = d[:, j] > 0
        if ok.sum() < 2:
            out.append(math.nan)
            continue
        out.append(float(np.polyfit(np.log(param[:-1][ok]), np.log(d[ok, j]), 1)[0]))
    return np.array(out), d[-1]


def s1_velocity(Bi, nu):
    from scipy.optimize import brentq

    def f(s):
        r = math.sqrt(s)
        return r * math.sinh(r) + Bi * math.cosh(r) - Bi * nu * math.sinh(r) / r

    return brentq(f, 1e-12, 50.0, xtol=1e-15, rtol=1e-15)


def growth_rate(comm, cells, degree, dt, nu=2.0, Bi=5.0, fc=0.1):
    gamma = Scene.default().groups["gamma"]
    sc = Scene.default([("outputs", ["series"]), ("drive", "velocity"), ("law", "coulomb"),
                        ("fc", fc), ("Bi", Bi), ("zdot_drive", nu * Bi / (gamma * fc)),
                        ("cells", cells), ("degree", degree), ("dt", dt), ("tau_end", 5.0),
                        ("scheme", "sdirk2"), ("runaway_p", 1e30)])
    pb = FrogSlider1D(comm, sc)
    t, p = np.array([(i.tau, i.p) for i in pb.evolve()]).T
    pb.destroy()
    m = t >= 2.0
    return np.polyfit(t[m], np.log(p[m] - 1.0 / (1.0 - nu)), 1)[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/convergence", help="output folder")
    ap.add_argument("--quick", action="store_true", help="three levels per study (~1 min)")
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    t0 = time.perf_counter()
    n = 3 if args.quick else 4
    studies = {}

    def study(name, label, params, fn):
        q, cost = zip(*(fn(x) for x in params), strict=True)
        q = np.array(q)
        o, last = orders(np.asarray(params, float), q)
        studies[name] = {"parameter": label, "values": list(map(float, params)),
                         "quantities": q.tolist(), "orders": o.tolist(),
                         "last_difference": last.tolist(), "steps": list(cost)}

    dts = [4e-3 / 2**k for k in range(n)]
    study("dt (SDIRK2)", "dt", dts, lambda dt: cycle(comm, [("dt", dt)]))
    study("dt (BDF2)", "dt", dts, lambda dt: cycle(comm, [("dt", dt), ("scheme", "bdf2")]))
    cells1 = [8 * 2**k for k in range(n)]
    study("h (P1)", "h", [2 / c for c in cells1],
          lambda h: cycle(comm, [("dt", 5e-4), ("cells", round(2 / h))]))
    cells2 = [2 * 2**k for k in range(n)]
    study("h (P2)", "h", [2 / c for c in cells2],
          lambda h: cycle(comm, [("dt", 5e-4), ("cells", round(2 / h)), ("degree", 2)]))
    # degree: P1 on 2c cells against P2 on c cells (the same unknowns), against P2 on 64
    # cells; refining the degree at fixed unknowns must cut every error
    ref = cycle(comm, [("dt", 5e-4), ("cells", 64), ("degree", 2)])[0]
    unknowns, e_p1, e_p2 = [], [], []
    for c in (4 * 2**k for k in range(n - 1)):
        unknowns.append(2 * c + 1)
        e_p1.append((np.abs(cycle(comm, [("dt", 5e-4), ("cells", 2 * c)])[0] - ref)
                     / np.abs(ref)).tolist())  # fmt: skip
        e_p2.append((np.abs(cycle(comm, [("dt", 5e-4), ("cells", c), ("degree", 2)])[0] - ref)
                     / np.abs(ref)).tolist())  # fmt: skip
    gain = np.array(e_p1) / np.maximum(np.array(e_p2), 1e-300)
    studies["degree (P1 vs P2, equal unknowns)"] = {
        "parameter": "unknowns", "values": unknowns, "rel_error_P1": e_p1,
        "rel_error_P2": e_p2, "error_ratio_P1_over_P2": gain.tolist(), "orders": []}
    rtols = [1e-3 / 10**k for k in range(n)]
    study("rtol (adaptive)", "rtol", rtols,
          lambda r: cycle(comm, [("adaptive", True), ("rtol", r), ("atol", 1e-2 * r)]))

    # the regularization (44) against the set-valued law, one cycle marker (ż = 20 up)
    def period_by_crossing(extra):
        rows, _, steps = history(comm, [("tau_end", 14.0), ("adaptive", True), ("rtol", 1e-6),
                                        ("atol", 1e-8), *extra])
        up = crossings(rows["tau"], rows["zdot"], 20.0)
        return up[-1] - up[-2], steps

    T_sv, _ = period_by_crossing([])
    eps0s = [4e-2 / 4**k for k in range(n)]
    diffs = [abs(period_by_crossing([("friction", "regularized"), ("eps0", e)])[0] - T_sv)
             for e in eps0s]
    slope = float(np.polyfit(np.log(eps0s), np.log(diffs), 1)[0])
    studies["eps0 -> 0 (regularized vs set-valued)"] = {
        "parameter": "eps0", "values": eps0s, "period_set_valued": T_sv,
        "abs_period_difference": diffs, "orders": [slope]}

    # located event times against dt
    ev = [history(comm, [("tau_end", 9.0), ("dt", dt)])[1] for dt in dts]
    ev_d = [float(np.abs(ev[k] - ev[k + 1]).max()) for k in range(n - 1)]
    studies["event times (SDIRK2)"] = {
        "parameter": "dt", "values": dts, "events": [e.tolist() for e in ev],
        "max_successive_difference": ev_d, "difference_over_dt": [d / h for d, h in
                                                                  zip(ev_d, dts, strict=False)],
        "orders": [float(np.polyfit(np.log(dts[:-1]), np.log(ev_d), 1)[0])]}

    # velocity drive: growth rate against s1
    s1 = s1_velocity(5.0, 2.0)
    cv = [4 * 2**k for k in range(n)]
    errs = [abs(growth_rate(comm, c, 1, 1e-3) - s1) for c in cv]
    studies["velocity drive growth rate (P1, nu = 2)"] = {
        "parameter": "h", "values": [2 / c for c in cv], "s1": s1, "abs_error": errs,
        "orders": [float(np.polyfit(np.log([2 / c for c in cv]), np.log(errs), 1)[0])]}

    wall = time.perf_counter() - t0
    if comm.rank == 0:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        print(f"{'study':42s} " + " ".join(f"{q:>9s}" for q in QUANTITIES))
        for name, s in studies.items():
            o = s["orders"]
            if not o:  # the degree study has error ratios, printed below
                continue
            cells = " ".join(f"{x:9.2f}" for x in o)
            print(f"{name:42s} {cells}")
        print("last successive differences (error scale of the second-finest run):")
        for name, s in studies.items():
            if "last_difference" in s:
                print(f"  {name:40s} " + " ".join(f"{x:9.2e}" for x in s["last_difference"]))
        print(f"  {'eps0 -> 0: |T_reg - T_sv|':40s} "
              + " ".join(f"{x:9.2e}" for x in studies[
                  "eps0 -> 0 (regularized vs set-valued)"]["abs_period_difference"]))
        print(f"  {'event times: max diff / dt':40s} "
              + " ".join(f"{x:9.2e}" for x in studies["event times (SDIRK2)"][
                  "difference_over_dt"]))
        g = studies["degree (P1 vs P2, equal unknowns)"]
        for nu, r in zip(g["values"], g["error_ratio_P1_over_P2"], strict=True):
            print(f"  {f'degree: err P1 / err P2, {nu} unknowns':40s} "
                  + " ".join(f"{x:9.2e}" for x in r))
        print(f"  {'velocity drive: |rate - s1|':40s} "
              + " ".join(f"{x:9.2e}" for x in studies[
                  "velocity drive growth rate (P1, nu = 2)"]["abs_error"]))
        with (out / "convergence.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["study", "quantity", "observed_order"])
            for name, s in studies.items():
                qs = QUANTITIES if len(s["orders"]) == len(QUANTITIES) else ("rate",)
                for q, o in zip(qs, s["orders"], strict=False):
                    w.writerow([name, q, f"{o:.4f}"])
        g = studies["degree (P1 vs P2, equal unknowns)"]
        with (out / "convergence_degree.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["unknowns", "degree", *(f"rel_err_{q}" for q in QUANTITIES)])
            for nu, e1, e2 in zip(g["values"], g["rel_error_P1"], g["rel_error_P2"], strict=True):
                w.writerow([nu, 1, *(f"{x:.4e}" for x in e1)])
                w.writerow([nu, 2, *(f"{x:.4e}" for x in e2)])
        (out / "convergence.json").write_text(json.dumps(
            {"studies": studies, "wall_s": wall, "mpi_size": comm.size}, indent=1) + "\n")
        _plot(out / "convergence.png", studies)
        print(f"wrote {out / 'convergence.csv'}, convergence_degree.csv, convergence.json, "
              "convergence.png "
              f"({wall:.1f} s)")
    return 0


def _plot(path, studies):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for name in ("dt (SDIRK2)", "dt (BDF2)"):
        s = studies[name]
        d = np.abs(np.diff(np.array(s["quantities"])[:, 0]))
        axes[0].loglog(s["values"][:-1], d, "o-", label=f"{name}: {s['orders'][0]:.2f}")
    s = studies["event times (SDIRK2)"]
    axes[0].loglog(s["values"][:-1], s["max_successive_difference"], "s--",
                   label=f"event times: {s['orders'][0]:.2f}")
    axes[0].set_xlabel("dt")
    axes[0].set_ylabel("|successive difference| (period / events)")
    for name in ("h (P1)", "h (P2)"):
        s = studies[name]
        d = np.abs(np.diff(np.array(s["quantities"])[:, 0]))
        axes[1].loglog(s["values"][:-1], d, "o-", label=f"period, {name}: {s['orders'][0]:.2f}")
    s = studies["velocity drive growth rate (P1, nu = 2)"]
    axes[1].loglog(s["values"], s["abs_error"], "s--",
                   label=f"|rate - s1| (velocity drive): {s['orders'][0]:.2f}")
    axes[1].set_xlabel("h")
    s = studies["rtol (adaptive)"]
    d = np.abs(np.diff(np.array(s["quantities"])[:, 0]))
    axes[2].loglog(s["values"][:-1], d, "o-", label=f"period vs rtol: {s['orders'][0]:.2f}")
    s = studies["eps0 -> 0 (regularized vs set-valued)"]
    axes[2].loglog(s["values"], s["abs_period_difference"], "s--",
                   label=f"|T(eps0) - T_set-valued|: {s['orders'][0]:.2f}")
    axes[2].set_xlabel("rtol / eps0")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("fe_frog case 4 stick-slip cycle: observed orders (slopes in the legends)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
