"""Friction laws f(v_r) and the non-dimensional friction F(ż) = f(v* ż) of eq. (12).

A *law* gives the magnitude f(v) ≥ 0 for a sliding speed v ≥ 0 in m/s (paper notes §5):

* :class:`Stribeck` -- the paper's eq. (43), which falls from F0 to a minimum at
  v_min and then rises again;
* :class:`Coulomb` -- a constant coefficient;
* :class:`Tabulated` -- f(v) read from a CSV file, interpolated by a monotone cubic
  (Fritsch-Carlson), constant beyond the last point.

:class:`Friction` turns a law into the non-dimensional, signed F(ż):

* ``mode = "regularized"``: sgn is replaced by eq. (44) acting on the
  non-dimensional ż with width ε0 (paper notes §8), so F is continuous and
  F'(0) = 2 F0 / ε0;
* ``mode = "set-valued"``: F(ż) = sgn(ż) f(v*|ż|) for ż ≠ 0, and at ż = 0 the
  friction coefficient may take any value in [-F0, F0]; the rigid-body solver
  enforces sticking (see :mod:`fe_frog.physics.body`).

The hot loop calls :meth:`Friction.value_and_slope` with Python floats, so the laws
are written with :mod:`math`, not NumPy. This module imports no DOLFINx.
"""

from __future__ import annotations

import bisect
import csv
import io
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from fe_frog.core.inputfiles import read_text
from fe_frog.core.parameters import ParameterError, check_range

__all__ = [
    "LAWS",
    "Coulomb",
    "Friction",
    "FrictionLaw",
    "Stribeck",
    "Tabulated",
    "make_law",
    "sgn_eps",
]


class FrictionLaw:
    """Base class: a friction magnitude f(v) for v ≥ 0 [m/s]."""

    name = "base"

    def value_and_slope(self, v: float) -> tuple[float, float]:
        """Return (f(v), df/dv) for a speed v ≥ 0 in m/s."""
        raise NotImplementedError

    def value(self, v: float) -> float:
        """Return f(v)."""
        return self.value_and_slope(v)[0]

    @property
    def F0(self) -> float:
        """Static level f(0+), the bound of the set-valued law at rest."""
        return self.value(0.0)

    def kinks(self) -> list[float]:
        """Speeds [m/s] where df/dv jumps (root finders split their brackets there)."""
        return []

    def describe(self) -> dict:
        """Parameters for the summary."""
        raise NotImplementedError


class Stribeck(FrictionLaw):
    """The paper's Stribeck law, eq. (43); b1, b2, b3 in s/m and v_min in m/s."""

    name = "stribeck"

    def __init__(
        self,
        *,
        F0: float = 0.12,
        fmin: float = 0.05,
        b1: float = 140.0,
        b2: float = 10.0,
        b3: float = 2.0,
        vmin: float = 0.035,
    ) -> None:
        self.fmin = check_range("fmin", fmin, 0.0, None)
        self._F0 = check_range(f"F0 (must be >= fmin = {self.fmin:g})", F0, self.fmin, None)
        if self._F0 <= 0.0:
            raise ParameterError(f"F0 = {F0!r} is outside its allowed range (0, inf)")
        self.b1 = check_range("b1", b1, 0.0, None)
        self.b2 = check_range("b2", b2, 0.0, None)
        self.b3 = check_range("b3", b3, 0.0, None)
        self.vmin = check_range("vmin", vmin, 0.0, None, lo_open=True)
        self._f_at_vmin = self.fmin + (self._F0 - self.fmin) * math.exp(-self.b1 * self.vmin)

    @property
    def F0(self) -> float:  # noqa: D102
        return self._F0

    def value_and_slope(self, v: float) -> tuple[float, float]:  # noqa: D102
        if v < self.vmin:
            e = (self._F0 - self.fmin) * math.exp(-self.b1 * v)
            return self.fmin + e, -self.b1 * e
        d = v - self.vmin
        den = 1.0 + self.b2 * d
        return (
            self._f_at_vmin + self.b2 * self.b3 * d * d / den,
            self.b2 * self.b3 * d * (2.0 + self.b2 * d) / (den * den),
        )

    def kinks(self) -> list[float]:  # noqa: D102
        return [self.vmin]

    def describe(self) -> dict:  # noqa: D102
        return {
            "law": self.name,
            "F0": self._F0,
            "fmin": self.fmin,
            "b1": self.b1,
            "b2": self.b2,
            "b3": self.b3,
            "vmin": self.vmin,
        }


class Coulomb(FrictionLaw):
    """Constant friction coefficient f(v) = fc."""

    name = "coulomb"

    def __init__(self, *, fc: float = 0.1) -> None:
        self.fc = check_range("fc", fc, 0.0, None, lo_open=True)

    def value_and_slope(self, v: float) -> tuple[float, float]:  # noqa: D102
        return self.fc, 0.0

    def describe(self) -> dict:  # noqa: D102
        return {"law": self.name, "fc": self.fc}


class Tabulated(FrictionLaw):
    """f(v) from a table, by monotone piecewise-cubic Hermite interpolation.

    Fritsch-Carlson monotone slopes (the weighted harmonic mean of Fritsch and Butland,
    as scipy's PchipInterpolator; zero at a data extremum) keep the interpolant monotone
    wherever the data are, so no spurious extrema appear between table points. Beyond
    the last speed the law is extended by its last value (slope 0).

    Args:
        v: speeds [m/s], strictly increasing, starting at 0.
        f: friction coefficients, finite and ≥ 0.
        source: where the table came from (for the summary).
    """

    name = "table"

    def __init__(self, v, f, *, source: str = "inline") -> None:
        v = np.asarray(v, dtype=float)
        f = np.asarray(f, dtype=float)
        if v.ndim != 1 or v.shape != f.shape or v.size < 2:
            raise ParameterError("friction table needs two columns of equal length >= 2 (v, f)")
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(f))):
            raise ParameterError("friction table contains a non-finite value")
        if v[0] != 0.0:
            raise ParameterError(f"friction table v must start at 0 (got {v[0]:g} m/s)")
        if np.any(np.diff(v) <= 0.0):
            raise ParameterError("friction table v must be strictly increasing")
        if np.any(f < 0.0) or f[0] <= 0.0:
            raise ParameterError("friction table f must be >= 0, with f(0) > 0")
        self.v = v
        self.f = f
        self.source = source
        h = np.diff(v)
        delta = np.diff(f) / h
        m = np.zeros_like(f)
        m[0], m[-1] = delta[0], delta[-1]
        for k in range(1, len(v) - 1):
            if delta[k - 1] * delta[k] <= 0.0:
                m[k] = 0.0
            else:  # weighted harmonic mean (Fritsch-Butland), monotone
                w1, w2 = 2 * h[k] + h[k - 1], h[k] + 2 * h[k - 1]
                m[k] = (w1 + w2) / (w1 / delta[k - 1] + w2 / delta[k])
        for k in (0, len(v) - 1):
            j = 0 if k == 0 else len(v) - 2
            if delta[j] == 0.0 or m[k] * delta[j] < 0.0:
                m[k] = 0.0
            elif abs(m[k]) > 3 * abs(delta[j]):
                m[k] = 3 * delta[j]
        self._m = m
        self._vl = v.tolist()
        self._fl = f.tolist()
        self._ml = m.tolist()

    @classmethod
    def from_csv(cls, path: str | Path) -> Tabulated:
        """Read a two-column CSV (speed in m/s, coefficient); a header row is allowed."""
        path = Path(path)
        text = read_text(path, "friction table file")
        rows = []
        try:
            for row in csv.reader(io.StringIO(text, newline="")):
                if not row or row[0].strip().startswith("#"):
                    continue
                try:
                    rows.append((float(row[0]), float(row[1])))
                except (ValueError, IndexError):
                    if rows:
                        raise ParameterError(f"friction table {path}: bad row {row!r}") from None
        except csv.Error as exc:  # e.g. a field longer than the csv module's limit
            raise ParameterError(f"friction table {path} is not CSV: {exc}") from None
        if not rows:
            raise ParameterError(f"friction table {path} has no data rows")
        arr = np.array(rows)
        return cls(arr[:, 0], arr[:, 1], source=str(path))

    def value_and_slope(self, v: float) -> tuple[float, float]:  # noqa: D102
        vl = self._vl
        if v >= vl[-1]:
            return self._fl[-1], 0.0
        k = max(bisect.bisect_right(vl, v) - 1, 0)
        h = vl[k + 1] - vl[k]
        t = (v - vl[k]) / h
        f0, f1, m0, m1 = self._fl[k], self._fl[k + 1], self._ml[k], self._ml[k + 1]
        t2, t3 = t * t, t * t * t
        val = (
            (2 * t3 - 3 * t2 + 1) * f0
            + (t3 - 2 * t2 + t) * h * m0
            + (-2 * t3 + 3 * t2) * f1
            + (t3 - t2) * h * m1
        )
        der = (
            (6 * t2 - 6 * t) * f0
            + (3 * t2 - 4 * t + 1) * h * m0
            + (-6 * t2 + 6 * t) * f1
            + (3 * t2 - 2 * t) * h * m1
        ) / h
        return val, der

    def kinks(self) -> list[float]:  # noqa: D102
        return [float(self.v[-1])]

    def describe(self) -> dict:  # noqa: D102
        return {"law": self.name, "source": self.source, "points": int(self.v.size)}


LAWS: dict[str, Callable[..., FrictionLaw]] = {
    "stribeck": Stribeck,
    "coulomb": Coulomb,
}


def make_law(name: str, **kwargs) -> FrictionLaw:
    """Build a law by name: ``stribeck`` (43), ``coulomb``, or ``table`` (needs ``table``)."""
    if name == "table":
        if "table" not in kwargs:
            raise ParameterError("friction law 'table' needs table = 'path/to/file.csv'")
        return Tabulated.from_csv(kwargs["table"])
    if name not in LAWS:
        raise ParameterError(
            f"law = {name!r} is not a friction law; allowed: {sorted([*LAWS, 'table'])}"
        )
    return LAWS[name](**kwargs)


def sgn_eps(x: float, eps0: float) -> tuple[float, float]:
    """Regularized sign, eq. (44), and its derivative."""
    ax = abs(x)
    if ax >= eps0:
        return (1.0 if x > 0 else -1.0), 0.0
    return (2.0 - ax / eps0) * x / eps0, 2.0 * (1.0 - ax / eps0) / eps0


class Friction:
    """Non-dimensional signed friction F(ż) = sgn(ż) f(v* |ż|), eq. (12).

    Args:
        law: the magnitude f(v) in SI.
        v_star: velocity scale v* [m/s].
        mode: ``"regularized"`` (eq. 44) or ``"set-valued"``.
        eps0: regularization width on the non-dimensional ż (paper notes §8).
    """

    MODES = ("regularized", "set-valued")

    def __init__(
        self, law: FrictionLaw, v_star: float, *, mode: str = "regularized", eps0: float = 1e-4
    ) -> None:
        if mode not in self.MODES:
            raise ParameterError(f"friction = {mode!r} is not allowed; use one of {self.MODES}")
        self.law = law
        self.v_star = check_range("v_star", v_star, 0.0, None, lo_open=True)
        self.mode = mode
        self.eps0 = check_range("eps0", eps0, 0.0, 1.0, lo_open=True)
        self.regularized = mode == "regularized"
        self.F0 = law.F0

    def magnitude(self, w: float) -> tuple[float, float]:
        """Return (f(v*|w|), d/d|w| of it) for the non-dimensional speed |w|."""
        f, df = self.law.value_and_slope(self.v_star * abs(w))
        return f, df * self.v_star

    def value_and_slope(self, w: float) -> tuple[float, float]:
        """Return (F(w), F'(w)). In set-valued mode F(0) = 0 (the set is the body's job)."""
        f, df = self.law.value_and_slope(self.v_star * abs(w))
        df *= self.v_star
        if self.regularized:
            s, ds = sgn_eps(w, self.eps0)
            return s * f, ds * f + (s if w >= 0.0 else -s) * df
        if w > 0.0:
            return f, df
        if w < 0.0:
            return -f, df
        return 0.0, 0.0

    def __call__(self, w: float) -> float:
        """F(w)."""
        return self.value_and_slope(w)[0]

    def array(self, w) -> np.ndarray:
        """F evaluated elementwise on an array (for plots and tables)."""
        return np.array([self.value_and_slope(float(x))[0] for x in np.ravel(w)]).reshape(
            np.shape(w)
        )

    def slope_array(self, w) -> np.ndarray:
        """F' evaluated elementwise on an array."""
        return np.array([self.value_and_slope(float(x))[1] for x in np.ravel(w)]).reshape(
            np.shape(w)
        )

    def kinks(self) -> list[float]:
        """Non-dimensional speeds where F' jumps (law kinks, and ±ε0 when regularized)."""
        out = [k / self.v_star for k in self.law.kinks()]
        if self.regularized:
            out.append(self.eps0)
        return sorted(out)

    def describe(self) -> dict:
        """Law and mode for the summary."""
        d = dict(self.law.describe())
        d["mode"] = self.mode
        if self.regularized:
            d["eps0"] = self.eps0
        return d
