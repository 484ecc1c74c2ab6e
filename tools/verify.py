"""Write docs/verification.md from the convergence studies, and fail when one misses.

    python tools/verify.py [--out docs/verification.md]      (make verify)

Every table is computed now, by the functions of fe_frog.studies.verification and
fe_frog.analysis.stability
that the tests assert on; nothing is copied from earlier runs. Every study states
thresholds (a convergence rate against the scheme's order, an agreement against a
closed form, the paper's printed digits, or a converged reference), the report lists
each check with its measured value, and the script exits with status 1 when any check
is missed (the report is still written, with the failures marked). Converged references
are Richardson extrapolations, never the finest run itself, so no row's error is zero by
construction.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from mpi4py import MPI

import numpy as np

import fe_frog
from fe_frog.analysis import stability
from fe_frog.config.scene import Scene
from fe_frog.studies import verification as studies

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Check:
    """One pass/fail criterion: ``low <= value <= high``."""

    study: str
    what: str
    value: float
    low: float = -np.inf
    high: float = np.inf

    @property
    def ok(self) -> bool:
        """Whether the value is finite and within the bounds."""
        return bool(np.isfinite(self.value) and self.low <= self.value <= self.high)

    def row(self) -> list:
        """The check as a row of the report's table."""
        if np.isfinite(self.low) and np.isfinite(self.high):
            want = f"in [{_fmt(self.low)}, {_fmt(self.high)}]"
        elif np.isfinite(self.low):
            want = f"≥ {_fmt(self.low)}"
        else:
            want = f"≤ {_fmt(self.high)}"
        return [self.study, self.what, float(self.value), want, "pass" if self.ok else "**FAIL**"]


CHECKS: list[Check] = []


def check(study: str, what: str, value: float, *, low=-np.inf, high=np.inf) -> None:
    """Record a criterion (evaluated when the report is written)."""
    CHECKS.append(Check(study, what, float(value), float(low), float(high)))


def near(study: str, what: str, value: float, target: float, tol: float) -> None:
    """|value − target| ≤ tol, recorded as the distance."""
    check(study, f"{what}: |value − {target:g}|", abs(value - target), high=tol)


def _table(header: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        out.append("| " + " | ".join(_fmt(x) for x in r) + " |")
    return [*out, ""]


def _fmt(x) -> str:
    if isinstance(x, float):
        if not np.isfinite(x):
            return str(x)
        return f"{x:.4g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.3e}"
    if isinstance(x, complex):
        return f"{x.real:.4f} {'+' if x.imag >= 0 else '-'} {abs(x.imag):.4f}i"
    return str(x)


def heat_section(comm) -> list[str]:
    lines = ["## 1. Heat solver: manufactured solution", "",
             "θ = exp(−4τ) cos(2x), Bi = 5, Robin data from (15), error at τ = 0.4 "
             "(`studies.heat_mms_error`). Checks: the L2 rate in space within [k + 1 − 0.1, "
             "k + 1 + 0.3] for degree k, the temporal rate within [q − 0.1, q + 0.3] for a "
             "scheme of order q.", ""]  # fmt: skip
    cells = [4, 8, 16, 32]
    rows = []
    for degree in (1, 2):
        for mass in ("consistent", "lumped"):
            dt = 2e-5 if degree == 2 else 1e-4
            e = [studies.heat_mms_error(comm, n, degree, dt, "sdirk2", mass)[0] for n in cells]
            rate = studies.slope(1 / np.array(cells), e)
            rows.append([f"P{degree}", mass, *e, rate])
            check("1 heat MMS", f"space rate P{degree}, {mass} mass", rate,
                  low=degree + 0.9, high=degree + 1.3)  # fmt: skip
    lines += _table(["space", "mass", *[f"L2 error, {n} cells" for n in cells], "rate"], rows)
    dts = [0.04, 0.02, 0.01, 0.005]
    rows = []
    for scheme, order in (("be", 1), ("bdf2", 2), ("sdirk2", 2)):
        e = [studies.heat_mms_error(comm, 64, 2, dt, scheme)[0] for dt in dts]
        rate = studies.slope(dts, e)
        rows.append([scheme, *e, rate])
        check("1 heat MMS", f"time rate {scheme}", rate, low=order - 0.1, high=order + 0.3)
    lines += _table(["scheme", *[f"dt = {d:g}" for d in dts], "rate"], rows)
    return lines


def pressure_section(comm) -> list[str]:
    lines = ["## 2. Contact pressure: reaction vs pointwise stress", "",
             "θ = e^{2x} + cos 3x interpolated; p exact = ½∫θ = "
             f"{studies.PRESSURE_EXACT:.6f} (`studies.pressure_errors`). Checks: the reaction "
             "equals eq. (9) of θ_h to round-off (≤ 2.5e-11, ten times the largest measured, "
             "P2 on 256 cells); the pointwise wall stress converges at rate ≥ k − 0.1 "
             "(16 to 256 cells).", ""]  # fmt: skip
    rows = []
    ns = (1, 2, 4, 8, 16, 64, 256)
    for degree in (1, 2):
        pointwise = []
        for n in ns:
            e = studies.pressure_errors(comm, n, degree)
            rows.append([f"P{degree}", n, e["reaction_minus_eq9"], e["pointwise_rel_error"]])
            pointwise.append(e["pointwise_rel_error"])
            check("2 pressure", f"P{degree}, {n} cells: |reaction − ½∫θ_h|",
                  e["reaction_minus_eq9"], high=2.5e-11)  # fmt: skip
        rate = studies.slope(1 / np.array(ns[4:]), pointwise[4:])
        check("2 pressure", f"P{degree}: pointwise σ_xx(±1) rate", rate, low=degree - 0.1)
    lines += _table(["space", "cells", "abs(reaction − ½∫θ_h)", "pointwise σ_xx(±1): rel. error"],
                    rows)  # fmt: skip
    return lines


def coupled_section(comm) -> list[str]:
    lines = ["## 3. Coupled temporal order (case 1: m0 = 0.14, Bi = 20, ε1 = 800)", "",
             "Error of (z, ż, p) at τ = 4 from rest against a Richardson extrapolation of "
             "SDIRK2 at dt = 1.25e-4 and 6.25e-5 (`studies.coupled_final_state`). The rates are "
             "least-squares slopes over the four steps; the checks take the rate of the two "
             "finest steps (BDF2's z approaches order 2 from below: 1.80, 1.88, 1.93 pair by "
             "pair), within [q − 0.1, q + 0.3] for a coupling of order q (the lagged, "
             "staggered coupling is first order).", ""]  # fmt: skip
    fine = studies.coupled_final_state(comm, 6.25e-5, "sdirk2")
    coarse = studies.coupled_final_state(comm, 1.25e-4, "sdirk2")
    ref = studies.richardson(coarse, fine)
    dts = np.array([0.004, 0.002, 0.001, 0.0005])
    rows = []
    for scheme, coupling, order in (("be", "implicit", 1), ("bdf2", "implicit", 2),
                                    ("sdirk2", "implicit", 2), ("bdf2", "staggered", 1)):
        err = np.array([np.abs(studies.coupled_final_state(comm, dt, scheme, coupling) - ref)
                        for dt in dts])  # fmt: skip
        rates = [studies.slope(dts, err[:, k]) for k in range(3)]
        rows.append([scheme, coupling, float(err[-1].max()), *rates])
        for k, name in enumerate(("z", "ż", "p")):
            r = studies.slope(dts[-2:], err[-2:, k])
            check("3 coupled order", f"{scheme} {coupling}: rate in {name}, dt 1e-3 → 5e-4", r,
                  low=order - 0.1, high=order + 0.3)  # fmt: skip
    lines += _table(["scheme", "coupling", "max error at dt = 5e-4", "rate z", "rate ż",
                     "rate p"], rows)  # fmt: skip
    return lines


#: Tolerances of the FE transient against (41), as tests/test_stability_fe.py (within
#: 10x the measured relative differences of σ and ω: 3.9e-6 (2 ranks; 2.1e-7 serially)
#: and 1.2e-6 at ε1 = 400, 1.7e-4 and 1.8e-5 at 800).
LINEAR_TOL = {400.0: (3e-5, 1e-5), 800.0: (1.5e-3, 1.5e-4)}


def linear_section(comm) -> list[str]:
    lines = ["## 4. FE transient against the linear stability of section 5", "",
             "Case 4 from (θ_st, v_st + 1e-4), SDIRK2, dt = 0.005, 32 P2 cells "
             "(`studies.fe_vs_linear`). Checks: the relative differences within the "
             "tolerances of tests/test_stability_fe.py.", ""]  # fmt: skip
    rows = []
    for eps1 in (400.0, 800.0):
        r = studies.fe_vs_linear(comm, eps1)
        s1 = r["s1"]
        ds, dw = abs(r["sigma"] / s1.real - 1), abs(r["omega"] / s1.imag - 1)
        rows.append([eps1, r["sigma"], s1.real, r["omega"], s1.imag, ds, dw])
        check("4 FE vs (41)", f"ε1 = {eps1:g}: σ rel. diff", ds, high=LINEAR_TOL[eps1][0])
        check("4 FE vs (41)", f"ε1 = {eps1:g}: ω rel. diff", dw, high=LINEAR_TOL[eps1][1])
    lines += _table(["ε1", "σ (FE)", "Re s1 (41)", "ω (FE)", "Im s1 (41)", "rel. diff σ",
                     "rel. diff ω"], rows)  # fmt: skip
    return lines


def section5_section() -> list[str]:
    lines = ["## 5. Section 5 against the paper's printed numbers", "",
             "`fe_frog.analysis.stability` (exact roots of (33) and (41)); "
             "the paper's values as printed "
             "(corrected as [paper-notes.md](paper-notes.md) §6, §8, §11 say). Checks: "
             "within half a unit of the last printed digit. Not checked, because the printed "
             "value is itself off: case 1's Re s = −1.02 (computed −1.0018), case 2's "
             "second state 5.26 (5.2655) and its third 0.4e-4 (5.9e-5).", ""]  # fmt: skip
    base = Scene.default()
    cases = [("1", 0.14, 20.0, 800.0, "v_st 101.1, p_st 2.32, ν 0.57; s = −1.02 ± 1.57i"),
             ("2", 0.1, 20.0, 800.0, "v_st 87.1 (s = −0.93 ± 1.1i), 5.26 (s1 = 2.84), 0.4e-4"),
             ("3", 0.1, 5.0, 800.0, "v_st ≈ 0 (paper notes §8: 5.9e-5): s = −1.73, −16.3"),
             ("4", 0.14, 5.0, 800.0, "v_st 27.8, p_st 2.45, ν 0.59; s = 0.14 ± 1.50i")]
    rows = []
    found = {}
    for name, m0, Bi, eps1, paper in cases:
        sc = base.replace(m0=m0, Bi=Bi, eps1=eps1)
        states = stability.stationary_solutions(sc.friction, m0=m0, Bi=Bi,
                                                gamma=sc.groups["gamma"])  # fmt: skip
        for st in states:
            r = stability.leading_roots(st, eps1)
            found.setdefault(name, []).append((st, r))
            rows.append([name, f"{st.v_st:.5g}", f"{st.p_st:.4f}", f"{st.nu:.4f}",
                         ", ".join(_fmt(complex(x)) for x in r[:2]), paper])  # fmt: skip
    lines += _table(["case", "v_st", "p_st", "ν", "leading roots (41), ε1 = 800",
                     "paper"], rows)  # fmt: skip
    study = "5 section 5"
    ((st1, r1),) = found["1"]
    near(study, "case 1 v_st", st1.v_st, 101.1, 0.05)
    near(study, "case 1 p_st", st1.p_st, 2.32, 0.005)
    near(study, "case 1 ν", st1.nu, 0.57, 0.005)
    near(study, "case 1 Im s", abs(r1[0].imag), 1.57, 0.005)
    slide2 = max(found["2"], key=lambda x: x[0].v_st)
    near(study, "case 2 v_st", slide2[0].v_st, 87.1, 0.05)
    near(study, "case 2 Re s", slide2[1][0].real, -0.93, 0.005)
    near(study, "case 2 Im s", abs(slide2[1][0].imag), 1.1, 0.05)
    mid2 = sorted(found["2"], key=lambda x: x[0].v_st)[1]
    near(study, "case 2, v_st ≈ 5.26: s1", mid2[1][0].real, 2.84, 0.005)
    ((_, r3),) = found["3"]
    near(study, "case 3 s1", r3[0].real, -1.73, 0.005)
    near(study, "case 3 s2", r3[1].real, -16.3, 0.05)
    ((st4, r4),) = found["4"]
    near(study, "case 4 v_st", st4.v_st, 27.8, 0.05)
    near(study, "case 4 p_st", st4.p_st, 2.45, 0.005)
    near(study, "case 4 ν", st4.nu, 0.59, 0.005)
    near(study, "case 4 Re s1", r4[0].real, 0.14, 0.005)
    near(study, "case 4 Im s1", abs(r4[0].imag), 1.5, 0.05)
    crit = stability.critical_eps1(base.friction, 0.14, 5.0, base.groups["gamma"])[0]
    near(study, "case 4 ε̃ (section 6)", crit.eps_tilde, 586.5, 0.05)
    near(study, "case 4 ω at ε̃ (section 6)", crit.omega, 1.29, 0.005)
    lines += [f"Critical ε̃ at Bi = 5: exact {crit.eps_tilde:.4f} (ω = {crit.omega:.4f}), "
              f"cubic (45) {crit.cubic.eps_formula:.4f}; paper: 586.5 with s = ±1.29i.", ""]
    return lines


#: Thresholds of §6 (relative), within 10x the measured values: the default
#: discretization against the extrapolated FE reference (measured 2.6e-6 in the period,
#: 1.4e-4 and 1.2e-4 in max ż and max p), and the FE against the modal extrapolation
#: (measured 2.4e-8, 5.0e-9, 2.8e-10).
CYCLE_TOL = {"period": 2e-5, "zdot_max": 1e-3, "p_max": 1e-3}
CROSS_TOL = {"period": 2.4e-7, "zdot_max": 5e-8, "p_max": 2.5e-9}


def cycle_section(comm) -> list[str]:
    lines = ["## 6. The default scene's stick-slip cycle: convergence", "",
             "Case 4, ε1 = 800, from rest, τ ∈ [0, 60]; period and amplitudes of the tail "
             "(`studies.cycle_metrics`). Reference: Richardson extrapolation of the FE runs, "
             "T(h, dt) ≈ T* + a h² + b dt² (64 P1 at dt = 1e-3 and 5e-4 for dt → 0, and 64 → "
             "128 P1 cells at dt = 5e-4 for h → 0), so no row is its own reference. "
             "Cross-check: the Robin-mode model (28), 32 modes, SDIRK2 extrapolated to dt → 0 "
             "(`studies.converged_cycle`), independent of the FE discretization. Checks: the "
             f"default row within {CYCLE_TOL['period']:g} (period) and "
             f"{CYCLE_TOL['zdot_max']:g} (amplitudes) of the reference; FE and modal "
             f"references within {CROSS_TOL['period']:g} (period), {CROSS_TOL['zdot_max']:g} "
             f"(max ż), {CROSS_TOL['p_max']:g} (max p); the observed temporal order of the "
             "period in [1.5, 2.5] (BDF2).", ""]  # fmt: skip
    runs = [dict(), dict(dt=1e-3), dict(dt=5e-4), dict(dt=5e-4, cells=128),
            dict(dt=5e-4, degree=2), dict(scheme="sdirk2", dt=2.5e-4, degree=2)]  # fmt: skip
    res = []
    for kw in runs:
        sc = Scene.default([("outputs", ["series"]), ("tau_end", 60.0), *kw.items()])
        res.append((kw, studies.cycle_metrics(comm, sc)))
    keys = ("period", "zdot_max", "p_max")
    m2, m1, m05, m05h = (res[i][1] for i in range(4))
    ref = {}
    for k in keys:
        t_lim = studies.richardson(m1[k], m05[k])  # 64 P1, dt -> 0
        ref[k] = t_lim + (m05h[k] - m05[k]) / (1.0 - 0.25)  # h -> 0: a h² = −(4/3) ΔT
    order = np.log2(abs(m2["period"] - m1["period"]) / abs(m1["period"] - m05["period"]))
    modal = studies.converged_cycle(800.0, tau_end=60.0)
    rows = []
    for kw, m in res:
        desc = ", ".join(f"{k}={v}" for k, v in kw.items()) or "default (dt 2e-3, 64 P1, bdf2)"
        rows.append([desc, m["regime"], m["period"], m["zdot_max"], m["p_max"],
                     *[abs(m[k] / ref[k] - 1) for k in keys]])  # fmt: skip
    rows.append(["reference (extrapolated FE)", "", ref["period"], ref["zdot_max"],
                 ref["p_max"], "", "", ""])  # fmt: skip
    rows.append(["modal, 32 modes, dt → 0", "", modal["period"], modal["zdot_max"],
                 modal["p_max"], *[abs(modal[k] / ref[k] - 1) for k in keys]])  # fmt: skip
    lines += _table(["discretization", "regime", "period", "max ż", "max p", "err period",
                     "err max ż", "err max p"], rows)  # fmt: skip
    lines += [f"Observed temporal order of the period (dt = 2e-3, 1e-3, 5e-4): {order:.3f}.", ""]
    study = "6 cycle"
    check(study, "every run stick-slip", float(all(m["regime"] == "stick-slip" for _, m in res)),
          low=1.0)  # fmt: skip
    for k in keys:
        check(study, f"default: rel. error of {k}", abs(m2[k] / ref[k] - 1), high=CYCLE_TOL[k])
        check(study, f"FE vs modal reference: {k}", abs(modal[k] / ref[k] - 1),
              high=CROSS_TOL[k])  # fmt: skip
    check(study, "observed temporal order (period)", order, low=1.5, high=2.5)
    return lines


def mpi_section() -> list[str]:
    lines = ["## 7. MPI", "", "Checks: 2 ranks = 1 rank to 2.5e-13 (relative; measured "
             "2.7e-14, the round-off of the parallel reductions), the same steps.", ""]
    code = (
        "import numpy as np, json; from mpi4py import MPI\n"
        "from fe_frog.studies.verification import _run_to_end\n"
        "from fe_frog.config.scene import Scene\n"
        "sc = Scene.default([('tau_end', 40.0), ('outputs', ['series'])])\n"
        "pb, a = _run_to_end(MPI.COMM_WORLD, sc)\npb.destroy()\n"
        "pb, b = _run_to_end(MPI.COMM_SELF, sc)\npb.destroy()\n"
        "d = float(np.max(np.abs(a - b) / np.abs(b).max(axis=0)))\n"
        "print(json.dumps([d, a.shape[0], b.shape[0]])) if MPI.COMM_WORLD.rank == 0 else None\n"
    )
    import json

    mpirun = str(Path(sys.executable).parent / "mpirun")
    res = subprocess.run([mpirun, "-n", "2", sys.executable, "-c", code], capture_output=True,
                         text=True)  # fmt: skip
    if res.returncode == 0:
        d, na, nb = json.loads(res.stdout.strip().splitlines()[-1])
        lines += [f"Default scene, τ ∈ [0, 40], 2 ranks against COMM_SELF: {na} vs {nb} steps, "
                  f"max relative difference of (τ, z, ż, p, θ(±1)) = {d:.2e}.", ""]  # fmt: skip
        check("7 MPI", "max relative difference, 2 ranks vs 1", d, high=2.5e-13)
        check("7 MPI", "steps, 2 ranks − 1 rank", abs(na - nb), high=0)
    else:
        lines += ["MPI comparison failed to run:", "", "```", res.stderr[-2000:], "```", ""]
        check("7 MPI", "the 2-rank comparison ran", float("nan"))
    return lines


def main() -> int:
    """Run every study, write the report, return 1 when a check is missed."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "verification.md"))
    args = ap.parse_args()
    comm = MPI.COMM_SELF
    t0 = time.perf_counter()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip()  # fmt: skip
    body = []
    for part in (heat_section, pressure_section, coupled_section, linear_section):
        body += part(comm)
    body += section5_section()
    body += cycle_section(comm)
    body += mpi_section()
    failed = [c for c in CHECKS if not c.ok]
    verdict = (f"**All {len(CHECKS)} checks pass.**" if not failed else
               f"**{len(failed)} of {len(CHECKS)} checks FAIL** (marked below).")  # fmt: skip
    lines = ["# Verification report", "",
             f"Generated by `make verify` (tools/verify.py) at commit {commit or '?'}, "
             f"fe_frog {fe_frog.__version__}, Python {platform.python_version()}, "
             f"{time.strftime('%Y-%m-%d')}. Other studies: [stick-slip](stickslip.md), "
             "[models](models.md), [2-D plate](plate2d.md), [stability](stability.md), "
             "[bifurcations](bifurcation.md).", "", verdict, ""]  # fmt: skip
    lines += body
    lines += ["## Checks", ""]
    lines += _table(["study", "check", "measured", "threshold", ""], [c.row() for c in CHECKS])
    lines += [f"_Computed in {time.perf_counter() - t0:.0f} s._", ""]
    Path(args.out).write_text("\n".join(lines))
    print(f"wrote {args.out}: {verdict.strip('*')}")
    for c in failed:
        print(f"FAIL {c.study}: {c.what} = {c.value:.4g}, wanted {c.row()[3]}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
