"""Thermal contact beyond the paper: exchange laws h(p), h(g), heat partition, conducting walls.

The paper's walls are rigid heat sinks at h_T(τ) that exchange heat with the plate through
one Biot number, and all the frictional heat g = γ F(ż) ż p enters the plate (eqs. 15, 17).
This module holds what replaces each of those assumptions (docs/thermal-contact.md):

- ``Bi_contact``: the wall exchange of a closed contact as a function of the contact
  pressure, Bi_c(p) (a number, a formula in ``p``, or a table [[p, Bi], ...]);
- ``Bi_gap_law``: that of an open gap as a function of the gap width g (by U*), e.g. the
  gas-gap conductance k_gas/(g + g_r) written ``"k/(g + gr)"`` in Biot units;
- ``heat_partition``: the fraction η of the frictional heat that enters the plate; the
  rest, (1 − η) g, enters the walls. ``"contact"`` (conducting walls only): no imposed
  fraction, but equal surface temperatures of plate and wall (perfect thermal contact),
  from which the partition follows (Blok; for two semi-infinite bodies under any flux
  history it is e_1/(e_1 + e_2), e = √(λ ρ c));
- ``wall = "conducting"``: each wall a 1-D layer of conductivity ``wall_lambda``,
  diffusivity ``wall_a`` and thickness ``wall_thickness`` whose far side is held at
  ``wall_theta_far`` (default h_T(τ)); the plate then exchanges heat with the layer's
  surface temperature θ_s instead of with h_T.

Both walls share one wall model unless ``wall_right`` gives the right wall (x = +1) its
own (a table overriding these keys for that face; :func:`right_values`); with one model θ
stays even in x when θ0 is. The stage algebra of walls alike is in
:meth:`Walls.affine`: every option makes the extra wall flux G of the plate's stage (the
flux beyond the known Bo h_T, Bo the operator's Biot number) an affine function of the
frictional flux g, G = a0 + a1 g, for a frozen exchange coefficient h; the coupler solves
the body with that (exact), and iterates h = h(p) (or h(gap)) by the secant method to
round-off; that of walls that differ is :meth:`Walls.face` (per face, the plate's flux
φ_p = α + β g − κ θ_w) solved by :mod:`fe_frog.engine.faces`. No DOLFINx here.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fe_frog.core.expressions import EVAL_ERRORS, Expression, eval_error, parse_load
from fe_frog.core.parameters import ParameterError

__all__ = ["ExchangeLaw", "WallLayer", "Walls", "check_scene", "walls_active"]

#: The keys of this module (scene section ``walls``).
KEYS = ("Bi_contact", "Bi_gap_law", "heat_partition", "wall", "wall_lambda", "wall_a",
        "wall_thickness", "wall_theta_far", "wall_theta0", "wall_cells", "wall_right")  # fmt: skip
#: The keys the plate models take (node by node: fe_frog.models.plate2d.exchange, and the
#: wall layers behind every wall node: fe_frog.models.plate2d.layers).
PLATE_KEYS = KEYS
#: Keys that only a conducting wall uses.
LAYER_KEYS = ("wall_lambda", "wall_a", "wall_thickness", "wall_theta_far")
#: Ranges on which formulas and tables are checked (finite and >= 0): p and gap by their
#: scales. p ~ 1 in the paper's runs; the range covers runaway_p's order of interest.
CHECK_RANGE = {"p": (0.0, 100.0), "g": (0.0, 1000.0)}


class ExchangeLaw:
    """A Biot number as a function of one variable: a number, a formula, or a table.

    A table [[x0, h0], [x1, h1], ...] (x strictly increasing, at least two rows) is
    interpolated linearly and held constant outside [x0, x_last].
    """

    def __init__(self, key: str, value: Any, var: str) -> None:
        self.key, self.var, self.text = key, var, value
        self.const: float | None = None
        self._expr = None
        self._table = None
        if isinstance(value, bool):
            raise ParameterError(f"{key} must be a number, a formula in {var} or a table")
        if isinstance(value, int | float):
            self.const = float(value)
            if not (math.isfinite(self.const) and self.const >= 0.0):
                raise ParameterError(f"{key} = {value!r} must be a finite number >= 0")
        elif isinstance(value, str):
            self._expr = Expression(value, var, key)
        elif isinstance(value, list):
            try:
                arr = np.array(value, dtype=float)
            except (TypeError, ValueError):
                arr = None
            if arr is None or arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 2:
                raise ParameterError(
                    f"{key}: a table is a list of at least two [{var}, Bi] rows, got {value!r}"
                )
            if not np.all(np.isfinite(arr)):
                raise ParameterError(f"{key}: the table has a non-finite entry")
            if not np.all(np.diff(arr[:, 0]) > 0.0):
                raise ParameterError(f"{key}: the table's {var} column must increase strictly")
            if np.any(arr[:, 1] < 0.0):
                raise ParameterError(f"{key}: the table's Bi column must be >= 0")
            self._table = (arr[:, 0].copy(), arr[:, 1].copy())
        else:
            raise ParameterError(
                f"{key} must be a number, a formula in {var} or a table [[{var}, Bi], ...], "
                f"got {value!r}"
            )
        self._check()

    def _check(self) -> None:
        lo, hi = CHECK_RANGE[self.var]
        for x in np.linspace(lo, hi, 2001):
            try:
                h = self(float(x))
            except EVAL_ERRORS as exc:
                raise ParameterError(
                    f"{self.key} = {self.text!r} fails at {self.var} = {x:g}: {eval_error(exc)}"
                    f" (it must be finite and >= 0 for {self.var} in [{lo:g}, {hi:g}])"
                ) from None
            if not (math.isfinite(h) and h >= 0.0):
                raise ParameterError(
                    f"{self.key} = {self.text!r} is {h:.6g} at {self.var} = {x:g}; it must be "
                    f"finite and >= 0 for {self.var} in [{lo:g}, {hi:g}]"
                )

    def __call__(self, x: float) -> float:
        """The Biot number at x (x < 0 is taken as 0: no negative pressure or gap)."""
        x = max(x, 0.0)
        if self.const is not None:
            return self.const
        if self._expr is not None:
            return self._expr(x)
        xs, hs = self._table
        return float(np.interp(x, xs, hs))


def walls_active(v: dict) -> bool:
    """True when a scene's resolved values ask for anything beyond the paper's walls."""
    return (
        v["Bi_contact"] is not None or v["Bi_gap_law"] is not None
        or v["heat_partition"] != 1.0 or v["wall"] != "sink" or v.get("wall_right") is not None
    )  # fmt: skip


#: The keys a conducting layer alone takes (not inherited by a right wall of the other kind).
_LAYER_ALL = (*LAYER_KEYS, "wall_theta0", "wall_cells")
# Every model takes ``wall_right`` (θ not even in x): the 1-D FE model, the modal model
# with its odd modes, the lumped model (θ uniform, each face against θ̄), the plates, and
# ``auto`` (the planner then chooses fe or modal only, or a plate tier).
#: The plate models (a wall model per wall node: fe_frog.models.plate2d.layers).
PLATE_MODELS = ("plate2d", "plate3d")
#: The models the planner (``model = "auto"``) considers for ``wall_right``, and what it says.
PLAN_FACE_MODELS = ("fe", "modal")
PLAN_FACE_NOTE = (
    "wall_right (walls that differ): only fe and modal (M even + M odd modes, costed as 2M "
    "amplitudes) resolve the two faces; lumped (θ uniform) is not considered. The error "
    "models were measured with walls alike: the odd modes' truncation is taken to be the "
    "even ones'"
)


def right_values(v: dict) -> dict:
    """The right wall's resolved values: the flat (left) keys overridden by ``wall_right``.

    When ``wall_right`` changes the kind of wall (sink/conducting), the right wall takes
    none of the left's layer keys nor its ``heat_partition = "contact"``.
    """
    wr = v["wall_right"]
    rv = {**v, "wall_right": None}
    if wr.get("wall", v["wall"]) != v["wall"]:
        for k in _LAYER_ALL:
            rv[k] = _DEFAULTS[k]
        if v["heat_partition"] == "contact":
            rv["heat_partition"] = _DEFAULTS["heat_partition"]
    rv.update(wr)
    return rv


def check_scene(v: dict, Bi: float) -> None:
    """The cross-checks of the ``walls`` keys (exit 2 with the key named)."""
    if v.get("wall_right") is not None:
        try:
            check_scene(right_values(v), Bi)
        except ParameterError as exc:
            raise ParameterError(f"wall_right: {exc}") from None
    eta = v["heat_partition"]
    if isinstance(eta, str) and eta != "contact":
        raise ParameterError(f"heat_partition = {eta!r}: a number in [0, 1] or 'contact'")
    if v["Bi_contact"] is not None:
        ExchangeLaw("Bi_contact", v["Bi_contact"], "p")
    if v["Bi_gap_law"] is not None:
        ExchangeLaw("Bi_gap_law", v["Bi_gap_law"], "g")
        if v["Bi_gap"] is not None:
            raise ParameterError("give either Bi_gap (a constant) or Bi_gap_law, not both")
    if all(v[k] == _DEFAULTS[k] for k in KEYS):
        return
    if v["coupling"] != "implicit":
        raise ParameterError(
            f"coupling = {v['coupling']!r}: the thermal-contact options (Bi_contact, "
            "Bi_gap_law, heat_partition, wall) are solved with coupling = 'implicit' only"
        )
    if v["wall"] == "conducting":
        missing = [k for k in ("wall_lambda", "wall_a", "wall_thickness") if v[k] is None]
        if missing:
            raise ParameterError(f"wall = 'conducting' needs {', '.join(missing)}")
        if v["scheme"] in ("etd1", "etd2"):
            raise ParameterError(
                f"scheme = {v['scheme']!r}: the conducting wall layer has no exponential step; "
                "use be, bdf2 or sdirk2 with wall = 'conducting'"
            )
        if v["wall_theta_far"] is not None:
            parse_load("wall_theta_far", v["wall_theta_far"])
    else:
        given = [k for k in LAYER_KEYS if v[k] is not None]
        given += [k for k in ("wall_theta0", "wall_cells") if v[k] != _DEFAULTS[k]]
        if given:
            raise ParameterError(f"{given[0]} applies to wall = 'conducting' only, not 'sink'")
        if eta == "contact":
            raise ParameterError(
                "heat_partition = 'contact' (equal surface temperatures) needs wall = "
                "'conducting': a heat sink has no surface temperature of its own"
            )
    if eta == "contact" and v["Bi_contact"] is not None:
        raise ParameterError(
            "heat_partition = 'contact' is perfect thermal contact (equal surface "
            "temperatures); it takes no Bi_contact"
        )


_DEFAULTS = {"Bi_contact": None, "Bi_gap_law": None, "heat_partition": 1.0, "wall": "sink",
             "wall_lambda": None, "wall_a": None, "wall_thickness": None,
             "wall_theta_far": None, "wall_theta0": 0.0, "wall_cells": 32,
             "wall_right": None}  # fmt: skip


class WallLayer:
    """A 1-D conducting wall, in the plate's units: (k/a) θ_τ = k θ_ξξ on ξ ∈ (0, d).

    ξ = distance from the contact face by L, k = λ_w/λ1, a = a_w/a1, d = thickness/L.
    −k θ_ξ(0) = φ (the flux into the wall, plate units λ1 T0/L) and θ(d) = θ_far(τ).
    P1 elements with lumped mass on a uniform grid of ``cells`` cells (nodes 0..n, node
    n the far side). A stage (C + c K) Θ = C r + c φ e_0 is tridiagonal; its LU factors
    (LAPACK gttrf) and the unit response are cached per c, like the plate's operators.
    """

    def __init__(self, k: float, a: float, d: float, cells: int) -> None:
        self.k, self.a, self.d, self.n = float(k), float(a), float(d), int(cells)
        n = self.n
        hx = self.d / n
        self.hx = hx
        self.cap = self.k / self.a  # ρc by ρ1c1
        ml = np.full(n + 1, hx)
        ml[0] = ml[-1] = 0.5 * hx
        self.ml = ml  # lumped mass ∫φ_i
        self._ops: dict[float, tuple] = {}
        self.builds = 0

    def _op(self, c: float):
        op = self._ops.get(c)
        if op is not None:
            return op
        from scipy.linalg import lapack

        n, k, hx = self.n, self.k, self.hx
        # interior system on nodes 0..n-1 (node n Dirichlet)
        diag = self.cap * self.ml[:n] + c * k * np.full(n, 2.0 / hx)
        diag[0] = self.cap * self.ml[0] + c * k / hx
        off = np.full(n - 1, -c * k / hx)
        dl, d, du, du2, ipiv, info = lapack.dgttrf(off.copy(), diag, off.copy())
        if info != 0:
            raise ArithmeticError(f"wall layer factorization failed (info = {info})")
        coupling = -c * k / hx  # A[n-1, n]
        rhs = np.zeros(n)
        rhs[0] = c
        unit = np.zeros(n + 1)
        unit[:n] = lapack.dgttrs(dl, d, du, du2, ipiv, rhs)[0]
        op = (dl, d, du, du2, ipiv, coupling, unit)
        if len(self._ops) >= 8:
            self._ops.pop(next(iter(self._ops)))
        self._ops[c] = op
        self.builds += 1
        return op

    def stage_hom(self, c: float, r: np.ndarray, far: float, out: np.ndarray) -> None:
        """out = the stage without contact flux: (C + cK) Θ = C r, Θ_n = far."""
        from scipy.linalg import lapack

        dl, d, du, du2, ipiv, coupling, _ = self._op(c)
        n = self.n
        rhs = self.cap * self.ml[:n] * r[:n]
        rhs[n - 1] -= coupling * far
        out[:n] = lapack.dgttrs(dl, d, du, du2, ipiv, rhs)[0]
        out[n] = far

    def stage_hom_many(self, c: float, r: np.ndarray, far: float, out: np.ndarray) -> None:
        """:meth:`stage_hom` of many layers at once: rows of ``r``, ``out`` (N, n + 1).

        One tridiagonal factorization, the N right-hand sides as columns of one solve
        (the layers behind the wall nodes of a plate).
        """
        from scipy.linalg import lapack

        dl, d, du, du2, ipiv, coupling, _ = self._op(c)
        n = self.n
        if r.shape[0] == 0:
            return
        rhs = (self.cap * self.ml[:n]) * r[:, :n]
        rhs[:, n - 1] -= coupling * far
        out[:, :n] = lapack.dgttrs(dl, d, du, du2, ipiv, np.ascontiguousarray(rhs.T))[0].T
        out[:, n] = far

    def far_flux_many(self, c: float, r: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """:meth:`far_flux` of many layers (rows)."""
        n, k, hx = self.n, self.k, self.hx
        return (self.cap * self.ml[n] * (theta[:, n] - r[:, n]) / c
                + k * (theta[:, n] - theta[:, n - 1]) / hx)  # fmt: skip

    def heat_many(self, theta: np.ndarray) -> np.ndarray:
        """:meth:`heat` of many layers (rows)."""
        return self.cap * (theta @ self.ml)

    def unit(self, c: float) -> np.ndarray:
        """The stage response to a unit contact flux (Θ_n = 0)."""
        return self._op(c)[6]

    def far_flux(self, c: float, r: np.ndarray, theta: np.ndarray) -> float:
        """The flux into the wall through its far side over the stage (the Dirichlet reaction)."""
        n, k, hx = self.n, self.k, self.hx
        return self.cap * self.ml[n] * (theta[n] - r[n]) / c + k * (theta[n] - theta[n - 1]) / hx

    def heat(self, theta: np.ndarray) -> float:
        """The stored heat (ρc/ρ1c1) ∫θ dξ of one wall."""
        return self.cap * float(self.ml @ theta)


#: The wall ledger of a snapshot: totals (and their increments since the step's start).
LEDGER = ("Fric", "Win", "Far")


class Walls:
    """The thermal-contact model of a scene (see the module docstring)."""

    def __init__(self, scene, values: dict | None = None) -> None:
        v = scene.values if values is None else values
        p = scene.params
        self.Bi = scene.groups["Bi"]
        self.Bi_gap = self.Bi if v["Bi_gap"] is None else float(v["Bi_gap"])
        hc = v["Bi_contact"]
        self.h_contact = ExchangeLaw("Bi_contact", hc, "p") if hc is not None else None
        hg = v["Bi_gap_law"]
        self.h_gap = ExchangeLaw("Bi_gap_law", hg, "g") if hg is not None else None
        eta = v["heat_partition"]
        self.perfect = eta == "contact"
        self.eta = 1.0 if self.perfect else float(eta)
        self.layer: WallLayer | None = None
        self.theta_far = scene.h_T
        self.theta0 = float(v["wall_theta0"])
        if v["wall"] == "conducting":
            lam1 = p.lambda1
            self.layer = WallLayer(v["wall_lambda"] / lam1, v["wall_a"] / p.a1,
                                   v["wall_thickness"] / p.L, v["wall_cells"])  # fmt: skip
            if v["wall_theta_far"] is not None:
                self.theta_far, _ = parse_load("wall_theta_far", v["wall_theta_far"])
        #: the right wall's own model (``wall_right``); None: both walls are this one
        self.right: Walls | None = None
        if v.get("wall_right") is not None:
            self.right = Walls(scene, right_values(v))

    @property
    def ledger(self) -> tuple[str, ...]:
        """The ledger keys of a snapshot: :data:`LEDGER`, and the right wall's part of two."""
        return LEDGER if self.right is None else (*LEDGER, "WinR", "FarR")

    #: the stored heat of a model whose layers are per wall node (the plates), ext -> float
    node_heat = None

    def stored_heat(self, ext: dict) -> float:
        """The heat stored in both walls' layers of a snapshot's wall part (0 for sinks)."""
        if self.node_heat is not None:
            return self.node_heat(ext)
        if self.right is None:
            return 2.0 * self.layer.heat(ext["layer"]) if self.layer is not None else 0.0
        left = self.layer.heat(ext["layer"]) if self.layer is not None else 0.0
        lr = self.right.layer
        return left + (lr.heat(ext["layer_R"]) if lr is not None else 0.0)

    def sink_inflow(self, ext: dict) -> float:
        """The heat that went into the walls that are sinks (it leaves plate and layers)."""
        if self.right is None:
            return ext["Win"] if self.layer is None else 0.0
        left = (ext["Win"] - ext["WinR"]) if self.layer is None else 0.0
        return left + (ext["WinR"] if self.right.layer is None else 0.0)

    def face(self, h: float, S: float, U: float, *, open_: bool) -> tuple[float, float, float]:
        """(α, β, κ): the flux into the plate at this wall's face is φ_p = α + β g − κ θ_w.

        For a frozen exchange h and the layer's stage s = S + U φ_w (S = h_T, U = 0 for a
        sink), with φ_w = g − φ_p the flux into the wall (the interface conserves heat):
        sink: φ_p = η g + h (h_T − θ_w); conducting: eliminating s from φ_p = η g + h (s −
        θ_w) gives κ = h/(1 + U h), α = κ S, β = η + κ U (1 − η); perfect contact (s = θ_w):
        κ = 1/U, α = S/U, β = 1. While the contact is open, η = 0 (and g = 0).
        """
        eta = 0.0 if open_ else self.eta
        if self.layer is None:
            return h * S, eta, h
        if self.perfect and not open_:
            return S / U, 1.0, 1.0 / U
        kap = h / (1.0 + U * h)
        return kap * S, eta + kap * U * (1.0 - eta), kap

    @property
    def effusivity_partition(self) -> float | None:
        """Blok's partition e1/(e1 + e_w) of two semi-infinite bodies (conducting walls)."""
        if self.layer is None:
            return None
        e_w = self.layer.k / math.sqrt(self.layer.a)
        return 1.0 / (1.0 + e_w)

    def exchange(self, open_: bool, x: float) -> float:
        """The exchange Biot number: of the contact at p = x, or of the gap of width x."""
        if open_:
            return self.h_gap(x) if self.h_gap is not None else self.Bi_gap
        return self.h_contact(x) if self.h_contact is not None else self.Bi

    def varies(self, open_: bool) -> bool:
        """True when the exchange of this phase depends on the state (an iteration)."""
        law = self.h_gap if open_ else self.h_contact
        return law is not None and law.const is None

    def affine(self, h: float, Bo: float, hT: float, A: float, B: float, S: float, U: float,
               *, open_: bool):  # fmt: skip
        """G = a0 + a1 g, plate wall temperature T = t0 + t1 g, wall flux φ = f0 + f1 g.

        A, B: the stage's plate wall temperature without and per unit extra flux (θ_w =
        A + B G); S, U: the same for the wall layer's surface and its contact flux; Bo: the
        operator's Biot number (Θ_hom carries Bo h_T); h: the exchange coefficient.
        ``g`` is the frictional flux per face; φ is the flux into the wall at its face.
        """
        eta = 0.0 if open_ else self.eta
        if self.layer is None:  # a heat sink at h_T: G = ηg + (h − Bo)(h_T − θ_w)
            den = 1.0 + (h - Bo) * B
            a0 = (h - Bo) * (hT - A) / den
            a1 = eta / den
            t0, t1 = A + B * a0, B * a1
            # φ into the sink = g − φ_p, φ_p = G + Bo (h_T − T)
            f0 = -(a0 + Bo * (hT - t0))
            f1 = 1.0 - (a1 - Bo * t1)  # (g = 0 while the contact is open)
            return a0, a1, t0, t1, f0, f1
        if self.perfect and not open_:  # θ_s = θ_w = T, φ_p + φ = g
            den = U + B - B * Bo * U
            t0 = (U * A + B * S - U * B * Bo * hT) / den
            t1 = U * B / den
            f0, f1 = (t0 - S) / U, t1 / U
            # G = φ_p + Bo (T − h_T), φ_p = g − φ
            a0 = -f0 + Bo * (t0 - hT)
            a1 = 1.0 - f1 + Bo * t1
            return a0, a1, t0, t1, f0, f1
        # conducting, exchange h between θ_w = T and θ_s = s:
        # G = ηg + h (s − T) + Bo (T − h_T),  T = A + B G,  s = S + U ((1 − η) g + h (T − s))
        a11, a12 = 1.0 + B * (h - Bo), -B * h
        a21, a22 = -U * h, 1.0 + U * h
        det = a11 * a22 - a12 * a21
        r1_0, r1_1 = A - B * Bo * hT, B * eta
        r2_0, r2_1 = S, U * (1.0 - eta)
        t0 = (r1_0 * a22 - a12 * r2_0) / det
        t1 = (r1_1 * a22 - a12 * r2_1) / det
        s0 = (a11 * r2_0 - a21 * r1_0) / det
        s1 = (a11 * r2_1 - a21 * r1_1) / det
        a0 = h * (s0 - t0) + Bo * (t0 - hT)
        a1 = eta + h * (s1 - t1) + Bo * t1
        f0 = h * (t0 - s0)
        f1 = (1.0 - eta) + h * (t1 - s1)
        return a0, a1, t0, t1, f0, f1

    def share(self, g: float) -> float:
        """The frictional flux counted as entering the plate (W): η g (g: perfect contact)."""
        return g if self.perfect else self.eta * g

    def describe(self) -> dict:
        """The wall model, for the summary."""
        d: dict[str, Any] = {
            "Bi_contact": self.h_contact.text if self.h_contact is not None else self.Bi,
            "Bi_gap": self.h_gap.text if self.h_gap is not None else self.Bi_gap,
            "heat_partition": "contact" if self.perfect else self.eta,
            "wall": "conducting" if self.layer is not None else "sink",
        }
        if self.layer is not None:
            L = self.layer
            d.update(conductivity_ratio=L.k, diffusivity_ratio=L.a, thickness_by_L=L.d,
                     cells=L.n, blok_partition=self.effusivity_partition)  # fmt: skip
        if self.right is not None:
            d["right"] = self.right.describe()
        return d
