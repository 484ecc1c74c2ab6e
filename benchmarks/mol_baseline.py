"""The baseline a user would otherwise write: method of lines with NumPy/SciPy.

The same equations as fe_frog, eqs. (13)-(17) and (14) with the Stribeck law (43)
regularized by (44) on the non-dimensional ż (paper notes §8), written the way a competent
user would write them without fe_frog:

* θ on N + 1 equispaced points of [-1, 1]; second-order central differences; the
  Robin conditions (15) through ghost points (second order);
* p = ½ ∫ θ dx by the trapezoidal rule (second order, and the exact integral of the
  piecewise-linear interpolant);
* state y = (θ_0..θ_N, z, ż); a vectorized right-hand side and the exact Jacobian
  (the ż row and the two wall rows are dense through p, so the Jacobian is not banded
  and LSODA gets the full matrix);
* :func:`scipy.integrate.solve_ivp` with ``method="LSODA"`` (it switches to BDF in the
  stiff stick phases, where ∂ż'/∂ż ~ −ε1 p 2F0/ε0 ~ −10⁶).

The loads are the paper's unit steps (paper notes §9), started from rest with θ = 0.
The module depends only on NumPy and SciPy, so its whole-process time is what a user
of this baseline pays::

    python benchmarks/mol_baseline.py --N 32 --rtol 1e-6 --tau-end 40
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["MOLProblem", "solve"]


class _GaveUp(RuntimeError):
    """LSODA exceeded the evaluation budget (it can stall in tiny steps at loose rtol)."""


#: the paper's steel: v* = a1 / L (paper notes §10)
V_STAR = 5.9e-6 / 0.01


@dataclass
class MOLProblem:
    """Parameters of the frog-slider in the groups of eqs. (11)-(12)."""

    eps1: float = 800.0
    m0: float = 0.14
    Bi: float = 5.0
    gamma: float = 19e10 * 14e-6 * 5.9e-6 / ((1 - 2 * 0.3) * 21.0)  # steel, eq. (12)
    F0: float = 0.12
    fmin: float = 0.05
    b1: float = 140.0
    b2: float = 10.0
    b3: float = 2.0
    vmin: float = 0.035
    eps0: float = 1e-4
    v_star: float = V_STAR

    def friction(self, w: float) -> tuple[float, float]:
        """F(ż) = sgn_ε0(ż) f(v* |ż|), eqs. (43)-(44), and dF/dż."""
        v = self.v_star * abs(w)
        if v < self.vmin:
            e = (self.F0 - self.fmin) * math.exp(-self.b1 * v)
            f, df = self.fmin + e, -self.b1 * e
        else:
            d = v - self.vmin
            den = 1.0 + self.b2 * d
            f0 = self.fmin + (self.F0 - self.fmin) * math.exp(-self.b1 * self.vmin)
            f = f0 + self.b2 * self.b3 * d * d / den
            df = self.b2 * self.b3 * d * (2.0 + self.b2 * d) / (den * den)
        df *= self.v_star
        a = abs(w)
        if a >= self.eps0:
            s, ds = math.copysign(1.0, w), 0.0
        else:
            s, ds = (2.0 - a / self.eps0) * w / self.eps0, 2.0 * (1.0 - a / self.eps0) / self.eps0
        return s * f, ds * f + (s if w >= 0.0 else -s) * df


def solve(
    prob: MOLProblem,
    N: int,
    rtol: float,
    atol: float | None = None,
    tau_end: float = 40.0,
    max_nfev: int = 400_000,
) -> dict:
    """Integrate from rest to ``tau_end``; returns the samples at LSODA's own steps.

    LSODA can stall in steps of ~1e-6 at a loose rtol on a coarse grid (seen at N = 8,
    rtol = 1e-4 on the ε1 = 500 scene); beyond ``max_nfev`` right-hand sides the run
    gives up with ``status = -2`` (a user would have to tighten rtol).

    Returns:
        dict with ``tau``, ``zdot``, ``p`` (arrays), ``solve_s`` (in-process time of
        the integration only), ``nfev``, ``njev``, ``steps``, ``status``.
    """
    atol = rtol * 1e-2 if atol is None else atol
    h = 2.0 / N
    n = N + 1
    w = np.full(n, h)  # trapezoidal weights of ½∫θ: p = w·θ / 2
    w[0] = w[-1] = 0.5 * h
    w *= 0.5
    Bi, gam, eps1, m0 = prob.Bi, prob.gamma, prob.eps1, prob.m0
    ih2 = 1.0 / (h * h)
    wall = 2.0 / h  # ghost point: θ_{N+1} = θ_{N-1} + 2h (q − Bi θ_N)
    # constant part of the Jacobian (heat)
    J0 = np.zeros((n + 2, n + 2))
    idx = np.arange(1, n - 1)
    J0[idx, idx - 1] = ih2
    J0[idx, idx] = -2.0 * ih2
    J0[idx, idx + 1] = ih2
    J0[0, 0] = J0[n - 1, n - 1] = -2.0 * ih2 - wall * Bi
    J0[0, 1] = J0[n - 1, n - 2] = 2.0 * ih2
    J0[n, n + 1] = 1.0  # z' = ż
    friction = prob.friction

    nfev = [0]

    def rhs(t, y):
        nfev[0] += 1
        if nfev[0] > max_nfev:
            raise _GaveUp
        th = y[:n]
        zd = y[n + 1]
        p = w @ th
        F, _ = friction(zd)
        q = Bi * (1.0 if t > 0.0 else 0.0) + gam * F * zd * p
        d = np.empty(n + 2)
        d[1 : n - 1] = (th[:-2] - 2.0 * th[1:-1] + th[2:]) * ih2
        d[0] = 2.0 * (th[1] - th[0]) * ih2 + wall * (q - Bi * th[0])
        d[n - 1] = 2.0 * (th[n - 2] - th[n - 1]) * ih2 + wall * (q - Bi * th[n - 1])
        d[n] = zd
        d[n + 1] = eps1 * (m0 * (1.0 if t > 0.0 else 0.0) - F * p)
        return d

    def jac(t, y):
        th = y[:n]
        zd = y[n + 1]
        p = w @ th
        F, dF = friction(zd)
        J = J0.copy()
        dq_dth = gam * F * zd * w  # q depends on θ through p
        dq_dzd = gam * (dF * zd + F) * p
        for i in (0, n - 1):
            J[i, :n] += wall * dq_dth
            J[i, n + 1] = wall * dq_dzd
        J[n + 1, :n] = -eps1 * F * w
        J[n + 1, n + 1] = -eps1 * dF * p
        return J

    y0 = np.zeros(n + 2)
    t0 = time.perf_counter()
    try:
        sol = solve_ivp(rhs, (0.0, tau_end), y0, method="LSODA", rtol=rtol, atol=atol, jac=jac)
    except _GaveUp:
        el = time.perf_counter() - t0
        nan = np.array([0.0, math.nan])
        return {
            "tau": np.array([0.0, tau_end]),
            "zdot": nan,
            "p": nan,
            "solve_s": el,
            "nfev": nfev[0],
            "njev": 0,
            "steps": 0,
            "status": -2,
            "message": f"gave up after {max_nfev} evaluations",
        }
    el = time.perf_counter() - t0
    return {
        "tau": sol.t,
        "zdot": sol.y[n + 1],
        "p": w @ sol.y[:n],
        "solve_s": el,
        "nfev": int(sol.nfev),
        "njev": int(sol.njev),
        "steps": int(sol.t.size - 1),
        "status": int(sol.status),
        "message": sol.message,
    }


def main(argv: list[str] | None = None) -> int:
    """Run once and print a JSON line (for whole-process timing)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=32)
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--atol", type=float, default=None)
    ap.add_argument("--tau-end", type=float, default=40.0)
    for name in ("eps1", "m0", "Bi", "gamma"):
        ap.add_argument(f"--{name}", type=float, default=getattr(MOLProblem, name))
    a = ap.parse_args(argv)
    prob = MOLProblem(eps1=a.eps1, m0=a.m0, Bi=a.Bi, gamma=a.gamma)
    r = solve(prob, a.N, a.rtol, a.atol, a.tau_end)
    print(json.dumps({k: r[k] for k in ("solve_s", "nfev", "njev", "steps", "status")}))
    return 0 if r["status"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
