"""Write docs/verification.md from the convergence studies and regression comparisons.

    python tools/verify.py [--out docs/verification.md]      (make verify)

Every table is computed now, by the functions of fe_frog.studies and fe_frog.stability
that the tests assert on; nothing is copied from earlier runs.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

import fe_frog
from fe_frog import stability, studies
from fe_frog.scene import Scene

ROOT = Path(__file__).resolve().parents[1]


def _table(header: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        out.append("| " + " | ".join(_fmt(x) for x in r) + " |")
    return [*out, ""]


def _fmt(x) -> str:
    if isinstance(x, float):
        return f"{x:.4g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.3e}"
    if isinstance(x, complex):
        return f"{x.real:.4f} {'+' if x.imag >= 0 else '-'} {abs(x.imag):.4f}i"
    return str(x)


def heat_section(comm) -> list[str]:
    lines = ["## 1. Heat solver: manufactured solution", "",
             "θ = exp(−4τ) cos(2x), Bi = 5, Robin data from (15), error at τ = 0.4 "
             "(`studies.heat_mms_error`).", ""]  # fmt: skip
    cells = [4, 8, 16, 32]
    rows = []
    for degree in (1, 2):
        for mass in ("consistent", "lumped"):
            dt = 2e-5 if degree == 2 else 1e-4
            e = [studies.heat_mms_error(comm, n, degree, dt, "sdirk2", mass)[0] for n in cells]
            rows.append([f"P{degree}", mass, *e, studies.slope(1 / np.array(cells), e)])
    lines += _table(["space", "mass", *[f"L2 error, {n} cells" for n in cells], "rate"], rows)
    dts = [0.04, 0.02, 0.01, 0.005]
    rows = []
    for scheme in ("be", "bdf2", "sdirk2"):
        e = [studies.heat_mms_error(comm, 64, 2, dt, scheme)[0] for dt in dts]
        rows.append([scheme, *e, studies.slope(dts, e)])
    lines += _table(["scheme", *[f"dt = {d:g}" for d in dts], "rate"], rows)
    return lines


def pressure_section(comm) -> list[str]:
    lines = ["## 2. Contact pressure: reaction vs pointwise stress", "",
             "θ = e^{2x} + cos 3x interpolated; p exact = ½∫θ = "
             f"{studies.PRESSURE_EXACT:.6f} (`studies.pressure_errors`).", ""]  # fmt: skip
    rows = []
    for degree in (1, 2):
        for n in (1, 2, 4, 8, 16, 64, 256):
            e = studies.pressure_errors(comm, n, degree)
            rows.append([f"P{degree}", n, e["reaction_minus_eq9"], e["pointwise_rel_error"]])
    lines += _table(["space", "cells", "abs(reaction − ½∫θ_h)", "pointwise σ_xx(±1): rel. error"],
                    rows)  # fmt: skip
    return lines


def coupled_section(comm) -> list[str]:
    lines = ["## 3. Coupled temporal order (case 1: m0 = 0.14, Bi = 20, ε1 = 800)", "",
             "Error of (z, ż, p) at τ = 4 from rest against SDIRK2 at dt = 6.25e-5 "
             "(`studies.coupled_final_state`).", ""]  # fmt: skip
    ref = studies.coupled_final_state(comm, 6.25e-5, "sdirk2")
    dts = np.array([0.004, 0.002, 0.001, 0.0005])
    rows = []
    for scheme, coupling in (("be", "implicit"), ("bdf2", "implicit"), ("sdirk2", "implicit"),
                             ("bdf2", "staggered")):  # fmt: skip
        err = np.array([np.abs(studies.coupled_final_state(comm, dt, scheme, coupling) - ref)
                        for dt in dts])  # fmt: skip
        rows.append([scheme, coupling, float(err[-1].max()),
                     *[studies.slope(dts, err[:, k]) for k in range(3)]])  # fmt: skip
    lines += _table(["scheme", "coupling", "max error at dt = 5e-4", "rate z", "rate ż",
                     "rate p"], rows)  # fmt: skip
    return lines


def linear_section(comm) -> list[str]:
    lines = ["## 4. FE transient against the linear stability of section 5", "",
             "Case 4 from (θ_st, v_st + 1e-4), SDIRK2, dt = 0.005, 32 P2 cells "
             "(`studies.fe_vs_linear`).", ""]  # fmt: skip
    rows = []
    for eps1 in (400.0, 800.0):
        r = studies.fe_vs_linear(comm, eps1)
        s1 = r["s1"]
        rows.append([eps1, r["sigma"], s1.real, r["omega"], s1.imag,
                     abs(r["sigma"] / s1.real - 1), abs(r["omega"] / s1.imag - 1)])  # fmt: skip
    lines += _table(["ε1", "σ (FE)", "Re s1 (41)", "ω (FE)", "Im s1 (41)", "rel. diff σ",
                     "rel. diff ω"], rows)  # fmt: skip
    return lines


def section5_section() -> list[str]:
    lines = ["## 5. Section 5 against the paper's printed numbers", "",
             "`fe_frog.stability` (exact roots of (33) and (41)); the paper's values as printed "
             "(corrected as [paper-notes.md](paper-notes.md) §6, §8, §11 say).", ""]  # fmt: skip
    base = Scene.default()
    cases = [("1", 0.14, 20.0, 800.0, "v_st 101.1, p_st 2.32, ν 0.57; s = −1.02 ± 1.57i"),
             ("2", 0.1, 20.0, 800.0, "v_st 87.1 (s = −0.93 ± 1.1i), 5.26 (s1 = 2.84), 0.4e-4"),
             ("3", 0.1, 5.0, 800.0, "v_st ≈ 0 (paper notes §8: 5.9e-5): s = −1.73, −16.3"),
             ("4", 0.14, 5.0, 800.0, "v_st 27.8, p_st 2.45, ν 0.59; s = 0.14 ± 1.50i")]
    rows = []
    for name, m0, Bi, eps1, paper in cases:
        sc = base.replace(m0=m0, Bi=Bi, eps1=eps1)
        states = stability.stationary_solutions(sc.friction, m0=m0, Bi=Bi,
                                                gamma=sc.groups["gamma"])  # fmt: skip
        for st in states:
            r = stability.leading_roots(st, eps1)
            rows.append([name, f"{st.v_st:.5g}", f"{st.p_st:.4f}", f"{st.nu:.4f}",
                         ", ".join(_fmt(complex(x)) for x in r[:2]), paper])  # fmt: skip
    lines += _table(["case", "v_st", "p_st", "ν", "leading roots (41), ε1 = 800",
                     "paper"], rows)  # fmt: skip
    crit = stability.critical_eps1(base.friction, 0.14, 5.0, base.groups["gamma"])[0]
    lines += [f"Critical ε̃ at Bi = 5: exact {crit.eps_tilde:.4f} (ω = {crit.omega:.4f}), "
              f"cubic (45) {crit.cubic.eps_formula:.4f}; paper: 586.5 with s = ±1.29i.", ""]
    return lines


def cycle_section(comm) -> list[str]:
    lines = ["## 6. The default scene's stick-slip cycle: convergence", "",
             "Case 4, ε1 = 800, from rest, τ ∈ [0, 60]; period and amplitudes of the tail "
             "(`studies.cycle_metrics`). Reference: the last row.", ""]  # fmt: skip
    runs = [dict(), dict(dt=1e-3), dict(dt=5e-4), dict(dt=5e-4, cells=128),
            dict(dt=5e-4, degree=2), dict(scheme="sdirk2", dt=2.5e-4, degree=2)]  # fmt: skip
    res = []
    for kw in runs:
        sc = Scene.default([("outputs", ["series"]), ("tau_end", 60.0), *kw.items()])
        res.append((kw, studies.cycle_metrics(comm, sc)))
    ref = res[-1][1]
    rows = []
    for kw, m in res:
        desc = ", ".join(f"{k}={v}" for k, v in kw.items()) or "default (dt 2e-3, 64 P1, bdf2)"
        rows.append([desc, m["regime"], m["period"], m["zdot_max"], m["p_max"],
                     abs(m["period"] / ref["period"] - 1),
                     abs(m["zdot_max"] / ref["zdot_max"] - 1),
                     abs(m["p_max"] / ref["p_max"] - 1)])  # fmt: skip
    lines += _table(["discretization", "regime", "period", "max ż", "max p", "err period",
                     "err max ż", "err max p"], rows)  # fmt: skip
    return lines


def mpi_section() -> list[str]:
    lines = ["## 7. MPI", ""]
    code = (
        "import numpy as np, json; from mpi4py import MPI\n"
        "from fe_frog.studies import _run_to_end\nfrom fe_frog.scene import Scene\n"
        "sc = Scene.default([('tau_end', 40.0), ('outputs', ['series'])])\n"
        "pb, a = _run_to_end(MPI.COMM_WORLD, sc)\npb.destroy()\n"
        "pb, b = _run_to_end(MPI.COMM_SELF, sc)\npb.destroy()\n"
        "d = float(np.max(np.abs(a - b) / np.abs(b).max(axis=0)))\n"
        "print(json.dumps([d, a.shape[0], b.shape[0]])) if MPI.COMM_WORLD.rank == 0 else None\n"
    )
    import json
    import sys

    mpirun = str(Path(sys.executable).parent / "mpirun")
    res = subprocess.run([mpirun, "-n", "2", sys.executable, "-c", code], capture_output=True,
                         text=True)  # fmt: skip
    if res.returncode == 0:
        d, na, nb = json.loads(res.stdout.strip().splitlines()[-1])
        lines += [f"Default scene, τ ∈ [0, 40], 2 ranks against COMM_SELF: {na} vs {nb} steps, "
                  f"max relative difference of (τ, z, ż, p, θ(±1)) = {d:.2e}.", ""]  # fmt: skip
    else:
        lines += ["MPI comparison failed to run:", "", "```", res.stderr[-2000:], "```", ""]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "verification.md"))
    args = ap.parse_args()
    comm = MPI.COMM_SELF
    t0 = time.perf_counter()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip()  # fmt: skip
    lines = ["# Verification report", "",
             f"Generated by `make verify` (tools/verify.py) at commit {commit or '?'}, "
             f"fe_frog {fe_frog.__version__}, Python {platform.python_version()}, "
             f"{time.strftime('%Y-%m-%d')}. Other studies: [stick-slip](stickslip.md), "
             "[models](models.md), [2-D plate](plate2d.md), [stability](stability.md), "
             "[bifurcations](bifurcation.md).", ""]  # fmt: skip
    for part in (heat_section, pressure_section, coupled_section, linear_section):
        lines += part(comm)
    lines += section5_section()
    lines += cycle_section(comm)
    lines += mpi_section()
    lines += [f"_Computed in {time.perf_counter() - t0:.0f} s._", ""]
    Path(args.out).write_text("\n".join(lines))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
