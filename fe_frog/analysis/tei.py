"""Linear stability of the sliding layer's in-plane modes (frictionally excited TEI).

The stationary sliding state of the plate between the walls (θ uniform, the wall pressure
uniform, the body at v0) is perturbed by

    θ = θ_st + θ1(x) cos(k_y y) cos(k_z z) e^{σ τ},   k = |(k_y, k_z)| > 0,

in the code's own variables (lengths by L, τ by L²/a1, P by P* = T0 E1 α1/(1 − 2ν)). A mode
with k > 0 has zero mean over the wall, so p̄ and the body's velocity stay at v0: the
problem is linear with v0 fixed. While the walls stay closed it reads
(docs/plate3d.md §6, *A linear stability analysis of the centre mode*):

* **heat** (eq. 13 with the in-plane diffusion of the plate models):
  σ θ1 = θ1'' − k² θ1 on −1 < x < 1, with the Robin wall flux of eqs. (15), (17) at
  x = ±1, ±θ1' + Bi θ1 = a P1(±1), where a = γ F(v0) v0 is the frictional heat per unit
  pressure (all of it enters the plate: ``heat_partition = 1``) and P1(±1) is the wall
  pressure amplitude of the perturbation (compression positive);
* **elasticity** (the plate models' law s = ν' tr(e) I + κ e − θ I, ν' = ν/(1 − ν),
  κ = (1 − 2ν)/(1 − ν), quasi-static, walls rigid and frictionless: u_x(±1) = 0,
  s_xt(±1) = 0). The layer is isotropic in the wall plane, so cos(k_y y) cos(k_z z) is the
  sum of two plane waves along ±(k_y, ∓k_z), each a plane-strain problem in (x, t) along
  its wave vector with the same P1: u_x = U(x) cos(k t), u_t = V(x) sin(k t),

      U'' + ν' k V' + (κ k/2)(V' − k U) = θ1',
      (κ/2)(V'' − k U') − ν' k U' − k² V = −k θ1,
      U(±1) = 0, V'(±1) = 0,    P1(±1) = θ1(±1) − U'(±1) − ν' k V(±1).

  Closed forms (tested): θ1 uniform in x gives U = 0, V = θ1/k and P1 = κ θ1 at every k;
  as k → 0, P1 → κ θ̄1 (the layer is free along the wave and held along the crest: the
  plane-strain value (1 − 2ν)/(1 − ν), not the 1-D model's κ = 1 nor the free box's base
  state 1 − 2ν).

Both are discretized by Chebyshev collocation on the N + 1 Gauss-Lobatto points of
[−1, 1] (NumPy only). The elastic problem gives P1(±1) = w_± · θ1 (a row of weights per
wall); the heat problem with the two Robin rows eliminated is a standard eigenproblem of
size N − 1 in σ. :func:`growth_rate` returns its eigenvalue of largest real part and
its mode. With a = 0 the eigenvalues are the pure heat modes −(k² + μ_j²), μ tan μ = Bi
(even) and μ cot μ = −Bi (odd).

No DOLFINx here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from fe_frog.core.parameters import ParameterError, check_range

__all__ = [
    "LayerState",
    "TEIMode",
    "box_wavenumber",
    "chebyshev",
    "critical_k",
    "growth_rate",
    "heat_mode_rates",
    "layer_state",
    "long_wave_rate",
    "pressure_weights",
    "sigma_curve",
    "sliding_states",
    "static_gain",
]

#: The default number of Chebyshev intervals across the thickness (σ converged to
#: ~1e-12 at it for k ≤ 10, tests/test_tei.py).
N_DEFAULT = 32
#: The admissible resolutions (below 4 the Robin and elastic rows leave too few nodes;
#: above 256 the collocation matrices lose digits).
N_RANGE = (4, 256)


@dataclass(frozen=True)
class LayerState:
    """The stationary sliding state that is perturbed, in the plate's own units.

    Attributes:
        Bi: Biot number.
        a: the frictional heat per unit wall pressure, γ F(v0) v0 (plate's γ and P*).
        nu: Poisson's ratio ν.
        v0: the sliding velocity ż.
        p0: the mean wall pressure p̄ (by the plate's P*).
        theta0: the uniform temperature θ_st.
        kappa: p̄/θ̄ of the base state (1 − 2ν for a box with every face free).
    """

    Bi: float
    a: float
    nu: float
    v0: float
    p0: float
    theta0: float
    kappa: float

    @property
    def nu_base(self) -> float:
        """a κ/Bi: the base state's feedback ν of eq. (32) (θ_st = 1/(1 − ν_base))."""
        return self.a * self.kappa / self.Bi

    @property
    def nu_long(self) -> float:
        """a κ1/Bi with κ1 = (1 − 2ν)/(1 − ν): the feedback of a long in-plane wave."""
        return self.a * _kappa1(self.nu) / self.Bi


def _kappa1(nu: float) -> float:
    return (1.0 - 2.0 * nu) / (1.0 - nu)


def layer_state(params, friction, kappa: float, *, v_near: float | None = None) -> LayerState:
    """The κ-scaled 1-D layer's stationary state (E1 → κ E1), in the plate's units.

    Args:
        params: the scene's resolved :class:`~fe_frog.core.parameters.Parameters` (the
            plate's E1: γ, m0 of the plate).
        friction: the scene's friction law.
        kappa: p̄/θ̄ of the plate's base state (``tiers.plate_kappa``; 0.4 for the free box).
        v_near: which root of eq. (33) when there are several (the nearest); with one
            root it may be omitted.

    Raises:
        ParameterError: no stationary sliding state, or several and no ``v_near``.
    """
    from fe_frog.analysis.stability.stationary import stationary_solutions

    kappa = check_range("kappa", kappa, 0.0, 1.0, lo_open=True)
    states = [s for s in stationary_solutions(friction, m0=params.m0 / kappa, Bi=params.Bi,
                                              gamma=params.gamma * kappa)
              if s.zone != "stick" and s.v_st > 0.0]  # fmt: skip
    if not states:
        raise ParameterError("m0: the scene has no stationary sliding state to perturb")
    if v_near is None:
        if len(states) > 1:
            raise ParameterError(
                "v_near: the scene has stationary states at v = "
                + ", ".join(f"{s.v_st:.6g}" for s in states)
                + "; name the one to perturb"
            )
        st = states[0]
    else:
        st = min(states, key=lambda s: abs(s.v_st - v_near))
    a = params.gamma * st.F * st.v_st
    return LayerState(Bi=params.Bi, a=a, nu=params.nu1, v0=st.v_st, p0=kappa * st.p_st,
                      theta0=st.theta_st, kappa=kappa)  # fmt: skip


def sliding_states(params, friction, kappa: float) -> list[LayerState]:
    """Every stationary sliding state of the κ-scaled layer (see :func:`layer_state`)."""
    from fe_frog.analysis.stability.stationary import stationary_solutions

    kappa = check_range("kappa", kappa, 0.0, 1.0, lo_open=True)
    roots = [s.v_st for s in stationary_solutions(friction, m0=params.m0 / kappa, Bi=params.Bi,
                                                  gamma=params.gamma * kappa)
             if s.zone != "stick" and s.v_st > 0.0]  # fmt: skip
    return [layer_state(params, friction, kappa, v_near=v) for v in roots]


def chebyshev(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(D, x): the Chebyshev differentiation matrix on x_j = cos(π j/n), j = 0..n."""
    n = _check_n(n)
    x = np.cos(np.pi * np.arange(n + 1) / n)
    c = np.ones(n + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(n + 1)
    dx = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (dx + np.eye(n + 1))
    D -= np.diag(D.sum(axis=1))
    return D, x


def _check_n(n) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer):
        raise ParameterError(f"n = {n!r} must be an integer in [{N_RANGE[0]}, {N_RANGE[1]}]")
    check_range("n", float(n), *N_RANGE)
    return int(n)


def _check_k(k) -> float:
    return check_range("k", k, 0.0, None, lo_open=True)


def _check_nu(nu) -> float:
    return check_range("nu", nu, -1.0, 0.5, lo_open=True, hi_open=True)


def pressure_weights(k: float, nu: float, n: int = N_DEFAULT) -> tuple[np.ndarray, np.ndarray]:
    """The wall pressure amplitudes as functionals of θ1 on the Chebyshev nodes.

    Returns:
        (w_right, w_left): P1(+1) = w_right · θ1, P1(−1) = w_left · θ1 (compression
        positive), θ1 given at x_j = cos(π j/n) (x_0 = +1, x_n = −1).

    Raises:
        ParameterError: k ≤ 0 (the k = 0 mode moves the body: not this problem), ν outside
            (−1, 0.5), n outside N_RANGE.
    """
    k, nu = _check_k(k), _check_nu(nu)
    D, _ = chebyshev(n)
    m = n + 1
    I = np.eye(m)  # noqa: E741 - the identity
    D2 = D @ D
    nup, kap = nu / (1.0 - nu), _kappa1(nu)
    # unknowns [U; V]; rows: eq. 1 at the nodes, eq. 2 at the nodes
    A = np.block([
        [D2 - 0.5 * kap * k * k * I, (nup + 0.5 * kap) * k * D],
        [-(0.5 * kap + nup) * k * D, 0.5 * kap * D2 - k * k * I],
    ])  # fmt: skip
    B = np.vstack([D, -k * I])  # the right-hand sides per unit θ1 at each node
    for j in (0, n):  # the wall rows: U = 0, V' = 0
        A[j] = 0.0
        A[j, j] = 1.0
        B[j] = 0.0
        A[m + j] = 0.0
        A[m + j, m:] = D[j]
        B[m + j] = 0.0
    sol = np.linalg.solve(A, B)  # [U; V] per unit θ1 at each node
    U, V = sol[:m], sol[m:]
    w = []
    for j in (0, n):
        row = -D[j] @ U - nup * k * V[j]
        row[j] += 1.0
        w.append(row)
    return w[0], w[1]


@dataclass(frozen=True)
class TEIMode:
    """The leading mode of one wave number.

    Attributes:
        k: |(k_y, k_z)|.
        sigma: the growth rate (eigenvalue of largest real part; its imaginary part
            is ``sigma_imag``).
        sigma_imag: Im σ (0 for the modes met so far).
        x: the Chebyshev nodes.
        theta: the mode θ1(x) on them, scaled to max |θ1| = 1, θ1(+1) ≥ 0.
        P1: (P1(+1), P1(−1)) of that θ1.
        parity: ``"even"`` or ``"odd"`` in x (by the mode's shape, 1e-6).
        eigenvalues: every eigenvalue, largest real part first.
    """

    k: float
    sigma: float
    sigma_imag: float
    x: np.ndarray
    theta: np.ndarray
    P1: tuple[float, float]
    parity: str
    eigenvalues: np.ndarray


def _heat_operator(k: float, Bi: float, a: float, nu: float, n: int) -> tuple[np.ndarray, ...]:
    """The reduced operator on the interior nodes and the map interior → wall values."""
    D, x = chebyshev(n)
    wr, wl = pressure_weights(k, nu, n)
    L = D @ D - k * k * np.eye(n + 1)
    # Robin rows: θ'(1) + Bi θ(1) − a P1(1) = 0, −θ'(−1) + Bi θ(−1) − a P1(−1) = 0
    R = np.vstack([D[0] - a * wr, -D[n] - a * wl])
    R[0, 0] += Bi
    R[1, n] += Bi
    bnd, inner = [0, n], np.arange(1, n)
    E = -np.linalg.solve(R[:, bnd], R[:, inner])  # θ_bnd = E θ_inner
    A = L[np.ix_(inner, inner)] + L[np.ix_(inner, bnd)] @ E
    return A, E, x, wr, wl


def growth_rate(k: float, Bi: float, a: float, nu: float, n: int = N_DEFAULT) -> TEIMode:
    """σ(k) of the layer: the eigenvalue of largest real part and its mode.

    Args:
        k: the in-plane wave number |(k_y, k_z)| > 0 (by 1/L).
        Bi: Biot number (> 0).
        a: frictional heat per unit pressure γ F(v0) v0 (≥ 0; 0: no coupling).
        nu: Poisson's ratio.
        n: Chebyshev intervals across the thickness.
    """
    k = _check_k(k)
    Bi = check_range("Bi", Bi, 0.0, None, lo_open=True)
    a = check_range("a", a, 0.0, None)
    A, E, x, wr, wl = _heat_operator(k, Bi, a, _check_nu(nu), _check_n(n))
    lam, vec = np.linalg.eig(A)
    order = np.argsort(-lam.real)
    lam, vec = lam[order], vec[:, order]
    v = vec[:, 0]
    v = v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))]))  # make it real
    inner = v.real
    theta = np.concatenate([[0.0], inner, [0.0]])
    theta[[0, -1]] = E @ inner
    theta /= np.max(np.abs(theta))
    if theta[0] < 0.0:
        theta = -theta
    odd = np.max(np.abs(theta + theta[::-1])) < 1e-6
    even = np.max(np.abs(theta - theta[::-1])) < 1e-6
    parity = "even" if even else ("odd" if odd else "mixed")
    return TEIMode(k=k, sigma=float(lam[0].real), sigma_imag=float(lam[0].imag), x=x,
                   theta=theta, P1=(float(wr @ theta), float(wl @ theta)), parity=parity,
                   eigenvalues=lam)  # fmt: skip


def static_gain(k: float, Bi: float, a: float, nu: float, n: int = N_DEFAULT) -> float:
    """G = a P1 of the steady layer under a unit wall flux shape cos(k·r) (both walls).

    The steady response to a frozen flux: θ1'' − k² θ1 = 0, ±θ1' + Bi θ1 = 1 at x = ±1,
    and G = a P1(+1). G = 1 where σ(k) = 0 (the flux the mode's pressure makes is the
    flux that sustains it); G < 1 where the mode decays.
    """
    k = _check_k(k)
    Bi = check_range("Bi", Bi, 0.0, None, lo_open=True)
    a = check_range("a", a, 0.0, None)
    n = _check_n(n)
    D, _ = chebyshev(n)
    wr, _ = pressure_weights(k, _check_nu(nu), n)
    L = D @ D - k * k * np.eye(n + 1)
    rhs = np.zeros(n + 1)
    L[0], L[n] = D[0], -D[n]
    L[0, 0] += Bi
    L[n, n] += Bi
    rhs[[0, n]] = 1.0
    return float(a * (wr @ np.linalg.solve(L, rhs)))


def sigma_curve(ks, Bi: float, a: float, nu: float, n: int = N_DEFAULT) -> np.ndarray:
    """σ at each k of ``ks``."""
    return np.array([growth_rate(float(k), Bi, a, nu, n).sigma for k in np.ravel(ks)])


def critical_k(
    Bi: float, a: float, nu: float, n: int = N_DEFAULT, *, k_max: float = 50.0, k_min: float = 1e-3
) -> float | None:
    """The k_c with σ(k_c) = 0 (the largest one in [k_min, k_max]), or None.

    σ(k) falls like −k² for large k, so above k_c every in-plane mode decays; None when
    σ < 0 already at k_min (no unstable band) or σ > 0 at k_max.
    """
    ks = np.geomspace(k_min, k_max, 97)
    s = sigma_curve(ks, Bi, a, nu, n)
    pos = np.nonzero(s > 0.0)[0]
    if pos.size == 0 or pos[-1] == ks.size - 1:
        return None
    i = pos[-1]

    def f(kk: float) -> float:
        return growth_rate(kk, Bi, a, nu, n).sigma

    return float(brentq(f, ks[i], ks[i + 1], xtol=1e-13, rtol=1e-13))


def box_wavenumber(W: float, H: float, c: float = 1.25) -> float:
    """k of a box's centre mode: (k_y, k_z) = (2π/(c W), 2π/(c H)), W, H by L.

    The assumption (docs/plate3d.md §6): the box's centre mode is one half-wave-like bump of
    wavelength c W across the width and c H across the height (c ≈ 1.25 from the measured
    bump of the W = H = 20 L box); a free face is taken as an antinode.
    """
    W = check_range("W", W, 0.0, None, lo_open=True)
    H = check_range("H", H, 0.0, None, lo_open=True)
    c = check_range("c", c, 0.0, None, lo_open=True)
    return math.hypot(2.0 * math.pi / (c * W), 2.0 * math.pi / (c * H))


def _sbar_cbar(s: float) -> tuple[float, float]:
    """sinh√s/√s and cosh√s for real s (either sign)."""
    if s >= 0.0:
        r = math.sqrt(s)
        return (math.sinh(r) / r if r > 0.0 else 1.0), math.cosh(r)
    r = math.sqrt(-s)
    return math.sin(r) / r, math.cos(r)


def long_wave_rate(Bi: float, a: float, nu: float) -> float:
    """The k → 0 limit of σ(k) + k² for the even mode: P1 = κ1 θ̄1, κ1 = (1 − 2ν)/(1 − ν).

    The largest real root s of s S̄(s) + Bi C̄(s) − a κ1 S̄(s) = 0 (S̄ = sinh√s/√s,
    C̄ = cosh√s): theory.md §5's velocity-driven equation with ν → a κ1/Bi.
    """
    k1 = _kappa1(_check_nu(nu))

    def f(s: float) -> float:
        S, C = _sbar_cbar(s)
        return s * S + Bi * C - a * k1 * S

    # the root lies above −μ0² (μ0 the first Robin root, μ0 < π/2) when a ≥ 0
    lo, hi = -((math.pi / 2.0) ** 2) + 1e-12, max(1.0, a * k1)
    while f(hi) <= 0.0:
        hi *= 2.0
    if f(lo) * f(hi) > 0.0:
        raise ParameterError(f"a = {a!r}: no real root of the long-wave equation bracketed")
    return float(brentq(f, lo, hi, xtol=1e-14, rtol=1e-14))


def heat_mode_rates(k: float, Bi: float, count: int = 4) -> np.ndarray:
    """The uncoupled (a = 0) rates −(k² + μ²), μ the Robin roots, even and odd, sorted."""
    k = _check_k(k)
    Bi = check_range("Bi", Bi, 0.0, None, lo_open=True)
    mus = []
    for j in range(count):
        # even: μ tan μ = Bi on (jπ, jπ + π/2); odd: μ cot μ = −Bi on (jπ + π/2, (j+1)π)
        eps = 1e-12
        mus.append(
            brentq(
                lambda m: m * math.sin(m) - Bi * math.cos(m),
                j * math.pi + eps,
                j * math.pi + math.pi / 2 - eps,
                xtol=1e-15,
            )
        )
        mus.append(
            brentq(
                lambda m: m * math.cos(m) + Bi * math.sin(m),
                j * math.pi + math.pi / 2 + eps,
                (j + 1) * math.pi - eps,
                xtol=1e-15,
            )
        )
    return np.sort(-(k * k + np.array(mus) ** 2))[::-1][:count]
