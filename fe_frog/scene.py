"""A scene: what to model, from which state, how finely, and what to write -- as data.

Scenes are TOML files. Sections only group keys for readability; every key name is
unique across sections, so ``--set eps1=400`` needs no section (``--set
groups.eps1=400`` also works). The built-in default scene is the paper's fourth case
(m0 = 0.14, Bi = 5, steel γ, ε1 = 800, from rest with θ = 0, τ ∈ [0, 40]).

Every value is validated when the scene is built, before any MPI collective, and an
unknown key is an error, so a typo is never silently ignored. This module imports no
DOLFINx.
"""

from __future__ import annotations

import copy
import difflib
import math
import tomllib
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fe_frog.expressions import EVAL_ERRORS, Expression, eval_error, parse_load
from fe_frog.friction import Friction, FrictionLaw, make_law
from fe_frog.inputfiles import read_toml
from fe_frog.models.capabilities import ENGINES, check_supported
from fe_frog.parameters import STEEL, ParameterError, Parameters, check_range

__all__ = ["ACCURACY_QUANTITIES", "SPEC", "Scene", "SceneKey", "builtin_scenes", "parse_set"]

#: Largest structured plate3d mesh (elastic dofs) a scene may give the direct solver.
PLATE3D_MUMPS_MAX_DOFS = 600_000

#: Schemes that need a backend with an exponential heat step (modal, lumped).
SCHEMES_EXPONENTIAL = ("etd1", "etd2")


@dataclass(frozen=True)
class SceneKey:
    """One scene key: its section, default, allowed values and meaning."""

    section: str
    default: Any
    check: Callable[[str, Any], Any]
    doc: str


def _num(lo=None, hi=None, *, lo_open=False, hi_open=False, optional=False):
    def check(name, v):
        if v is None and optional:
            return None
        return check_range(name, v, lo, hi, lo_open=lo_open, hi_open=hi_open)

    return check


def _int(lo, hi):
    def check(name, v):
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ParameterError(f"{name} must be an integer in [{lo}, {hi}], got {v!r}")
        if isinstance(v, float) and not (math.isfinite(v) and v == int(v)):
            raise ParameterError(f"{name} must be an integer in [{lo}, {hi}], got {v!r}")
        v = int(v)
        if not lo <= v <= hi:
            raise ParameterError(f"{name} = {v} is outside its allowed range [{lo}, {hi}]")
        return v

    return check


def _choice(*options):
    def check(name, v):
        if v not in options:
            raise ParameterError(f"{name} = {v!r} is not allowed; choose one of {list(options)}")
        return v

    return check


def _bool(name, v):
    if not isinstance(v, bool):
        raise ParameterError(f"{name} must be true or false, got {v!r}")
    return v


def _load(name, v):
    parse_load(name, v)
    return v


def _optional_load(name, v):
    return None if v is None else _load(name, v)


def _theta0(name, v):
    if isinstance(v, bool):
        raise ParameterError(f"{name} must be a number or a formula in x, got {v!r}")
    if isinstance(v, int | float):
        return check_range(name, v)
    if isinstance(v, str):
        Expression(v, "x", name)
        return v
    raise ParameterError(f"{name} must be a number or a formula in x, got {v!r}")


def _path(name, v):
    if v is None:
        return None
    if not isinstance(v, str):
        raise ParameterError(f"{name} must be a file path string, got {v!r}")
    return v


def _list_of_str(name, v):
    if not isinstance(v, list) or not all(isinstance(s, str) for s in v):
        raise ParameterError(f"{name} must be a list of strings, got {v!r}")
    return v


#: Quantities the accuracy planner knows error models for.
ACCURACY_QUANTITIES = ("period", "zdot_max", "p_max")


def _quantities(name, v):
    v = _list_of_str(name, v)
    bad = [q for q in v if q not in ACCURACY_QUANTITIES]
    if bad or not v:
        raise ParameterError(
            f"{name} = {v!r}: choose a non-empty list from {list(ACCURACY_QUANTITIES)}"
        )
    return v


def _optional_int(lo, hi):
    check = _int(lo, hi)

    def opt(name, v):
        return None if v is None else check(name, v)

    return opt


def _exchange(var):
    def check(name, v):
        if v is None:
            return None
        from fe_frog.walls import ExchangeLaw

        ExchangeLaw(name, v, var)
        return v

    return check


def _partition(name, v):
    if v == "contact":
        return v
    if isinstance(v, str):
        raise ParameterError(f"{name} = {v!r}: a number in [0, 1] or 'contact'")
    return check_range(name, v, 0.0, 1.0)


_POS = _num(0.0, None, lo_open=True)
_POS_OPT = _num(0.0, None, lo_open=True, optional=True)
_NONNEG_OPT = _num(0.0, None, optional=True)

#: All scene keys. Order is the order of the resolved scene in summaries.
SPEC: dict[str, SceneKey] = {
    # material (SI), the paper's steel
    "E1": SceneKey("material", STEEL["E1"], _POS, "Young's modulus [Pa]"),
    "nu1": SceneKey(
        "material", STEEL["nu1"], _num(-1.0, 0.5, lo_open=True, hi_open=True), "Poisson ratio"
    ),
    "alpha1": SceneKey("material", STEEL["alpha1"], _POS, "thermal expansion [1/K]"),
    "lambda1": SceneKey("material", None, _POS_OPT, "conductivity [W/(m K)] (steel: 21)"),
    "a1": SceneKey("material", STEEL["a1"], _POS, "thermal diffusivity [m^2/s]"),
    # geometry and loading (SI)
    "L": SceneKey("geometry", 0.01, _POS, "half-thickness [m]"),
    "T0": SceneKey("loading", 5.0, _POS, "temperature scale [K]"),
    "m": SceneKey("loading", None, _POS_OPT, "mass per contact area [kg/m^2] (or eps1)"),
    "F_star": SceneKey("loading", None, _NONNEG_OPT, "force per contact area [Pa] (or m0)"),
    "alpha_T": SceneKey("loading", None, _NONNEG_OPT, "heat transfer coeff. [W/(m^2 K)] (or Bi)"),
    "h_T": SceneKey("loading", "step", _load, "wall temperature history h_T(tau)"),
    "h_F": SceneKey("loading", "step", _load, "force history h_F(tau)"),
    # non-dimensional groups, eqs. (11)-(12); used when the SI counterpart is not given
    "eps1": SceneKey("groups", None, _POS_OPT, "eps1 = 2 P* t*^2/(m L) (default 800)"),
    "gamma": SceneKey("groups", None, _POS_OPT, "gamma (default: from the material)"),
    "Bi": SceneKey("groups", None, _NONNEG_OPT, "Biot number (default 5)"),
    "m0": SceneKey("groups", None, _NONNEG_OPT, "m0 = F*/(2 P*) (default 0.14)"),
    "Bi_gap": SceneKey(
        "groups", None, _NONNEG_OPT,
        "Biot number of the wall exchange while the contact is open (default: Bi; 0: insulated)",
    ),
    # thermal contact beyond the paper (docs/thermal-contact.md; fe_frog/walls.py)
    "Bi_contact": SceneKey(
        "walls", None, _exchange("p"),
        "wall exchange of the closed contact vs pressure: number, formula in p or table "
        "[[p, Bi], ...] (default: Bi)",
    ),
    "Bi_gap_law": SceneKey(
        "walls", None, _exchange("g"),
        "wall exchange of the open gap vs gap width g (by U*): formula in g, e.g. "
        "'k/(g + gr)', or table [[g, Bi], ...] (default: Bi_gap)",
    ),
    "heat_partition": SceneKey(
        "walls", 1.0, _partition,
        "fraction of the frictional heat entering the plate (1: the paper), or 'contact': "
        "equal surface temperatures with conducting walls",
    ),
    "wall": SceneKey(
        "walls", "sink", _choice("sink", "conducting"),
        "the walls: heat sinks at h_T (the paper) or 1-D conducting layers",
    ),
    "wall_lambda": SceneKey("walls", None, _POS_OPT, "conducting wall: conductivity [W/(m K)]"),
    "wall_a": SceneKey("walls", None, _POS_OPT, "conducting wall: diffusivity [m^2/s]"),
    "wall_thickness": SceneKey("walls", None, _POS_OPT, "conducting wall: thickness [m]"),
    "wall_theta_far": SceneKey(
        "walls", None, _optional_load, "conducting wall: far-side temperature (default h_T)"
    ),
    "wall_theta0": SceneKey("walls", 0.0, _num(), "conducting wall: initial temperature"),
    "wall_cells": SceneKey("walls", 32, _int(2, 100_000), "conducting wall: P1 cells"),
    # what is modelled
    "model": SceneKey(
        "model",
        "fe",
        _choice("fe", "modal", "lumped", "auto", "plate2d", "plate3d"),
        "fe (1-D FE, DOLFINx), modal (Robin eigenmodes), lumped (0-D); auto: the planner; "
        "plate2d (2-D cross-section, DOLFINx, [plate] keys); plate3d (3-D box, docs/plate3d.md)",
    ),
    "drive": SceneKey("model", "force", _choice("force", "velocity"), "force or velocity drive"),
    "zdot_drive": SceneKey("model", None, _optional_load, "prescribed zdot(tau), velocity drive"),
    "friction": SceneKey(
        "model", "regularized", _choice("regularized", "set-valued"), "friction at zdot = 0"
    ),
    "pressure": SceneKey(
        "model",
        "auto",
        _choice("auto", "reaction", "eq9"),
        "p from the elasticity reaction, or eq. (9); auto: reaction when fields are output",
    ),
    "coupling": SceneKey(
        "model",
        "implicit",
        _choice("implicit", "fixed-point", "staggered"),
        "heat-body coupling: exact (Newton), fixed-point sub-iterations, or one lagged pass",
    ),
    "coupling_tol": SceneKey(
        "model", 1e-12, _num(1e-16, 1e-2), "fixed-point: relative tolerance on the flux g"
    ),
    "coupling_max_iter": SceneKey(
        "model", 50, _int(1, 10_000), "fixed-point: sub-iterations before the step is too long"
    ),
    "contact": SceneKey(
        "model",
        "unilateral",
        _choice("unilateral", "bilateral"),
        "wall contact: unilateral (p = max(0, wall reaction); the plate can leave the walls) "
        "or bilateral (the paper's: the walls also pull)",
    ),
    "runaway_p": SceneKey("model", 1e6, _POS, "stop when p exceeds this (runaway)"),
    "engine": SceneKey(
        "model",
        "auto",
        _choice(*ENGINES),
        "time loop of fe/modal/lumped: compiled (C: fixed steps of every scheme the model"
        " has, regularized friction, force drive, constant or step loads), python (every"
        " feature), or auto: compiled where it applies and can be built",
    ),
    # friction law
    "law": SceneKey("friction", "stribeck", _choice("stribeck", "coulomb", "table"), "law"),
    "F0": SceneKey("friction", 0.12, _POS, "static coefficient, eq. (43)"),
    "fmin": SceneKey("friction", 0.05, _num(0.0, None), "minimum coefficient, eq. (43)"),
    "b1": SceneKey("friction", 140.0, _num(0.0, None), "eq. (43) [s/m]"),
    "b2": SceneKey("friction", 10.0, _num(0.0, None), "eq. (43) [s/m]"),
    "b3": SceneKey("friction", 2.0, _num(0.0, None), "eq. (43) [s/m]"),
    "vmin": SceneKey("friction", 0.035, _POS, "eq. (43) [m/s]"),
    "fc": SceneKey("friction", 0.1, _POS, "Coulomb coefficient (law = coulomb)"),
    "table": SceneKey("friction", None, _path, "CSV (v [m/s], f) for law = table"),
    "eps0": SceneKey("friction", 1e-4, _num(0.0, 1.0, lo_open=True), "eq. (44) width on zdot"),
    # initial state, eq. (16)
    "theta0": SceneKey("initial", 0.0, _theta0, "theta(x, 0): number or formula in x"),
    "z0": SceneKey("initial", 0.0, _num(), "z(0)"),
    "zdot0": SceneKey("initial", 0.0, _num(), "zdot(0)"),
    # time stepping
    "tau_end": SceneKey("time", 40.0, _num(0.0, 1e7, lo_open=True), "end time"),
    "dt": SceneKey("time", 2e-3, _POS, "time step (initial step when adaptive)"),
    "scheme": SceneKey(
        "time",
        "bdf2",
        _choice("be", "bdf2", "sdirk2", "etd1", "etd2"),
        "time scheme (etd1/etd2: exact heat, for model = modal or lumped)",
    ),
    "adaptive": SceneKey("time", False, _bool, "adaptive time stepping (sdirk2)"),
    "rtol": SceneKey("time", 1e-4, _num(1e-12, 1.0), "adaptive relative tolerance"),
    "atol": SceneKey("time", 1e-6, _num(1e-14, 1.0), "adaptive absolute tolerance"),
    "dt_min": SceneKey("time", 1e-12, _POS, "smallest step before giving up"),
    "dt_max": SceneKey("time", None, _POS_OPT, "largest step (default: output_dtau)"),
    # space
    "cells": SceneKey("discretization", 64, _int(1, 10_000_000), "number of cells"),
    "degree": SceneKey("discretization", 1, _int(1, 2), "Lagrange degree"),
    "mass": SceneKey("discretization", "lumped", _choice("lumped", "consistent"), "heat mass"),
    "modes": SceneKey("discretization", 16, _int(1, 4096), "eigenmodes (model = modal)"),
    # the 2-D plate cross-section (model = plate2d), see docs/plate2d.md
    "aspect": SceneKey("plate", 4.0, _num(0.0, 1e3, lo_open=True), "H/L, height by half-thickness"),
    "H": SceneKey("plate", None, _POS_OPT, "height along the sliding direction [m] (or aspect)"),
    "ends": SceneKey(
        "plate", "free", _choice("free", "constrained"), "top/bottom: traction free or u_z = 0"
    ),
    "plate_mesh": SceneKey(
        "plate", "gmsh", _choice("gmsh", "structured"), "gmsh graded, or tensor grid (cells x nz)"
    ),
    "mesh_h": SceneKey("plate", 0.1, _num(1e-5, 1.0), "gmsh: bulk cell size (by L)"),
    "mesh_h_corner": SceneKey("plate", 0.02, _num(1e-6, 1.0), "gmsh: size at the 4 wall corners"),
    "mesh_h_wall": SceneKey("plate", None, _POS_OPT, "gmsh: size along the walls (default h)"),
    "mesh_cell": SceneKey(
        "plate",
        None,
        _choice(None, "triangle", "quadrilateral", "tetrahedron", "hexahedron"),
        "plate cells (default: triangle for gmsh, quadrilateral for structured; plate3d: "
        "tetrahedron for gmsh, hexahedron for structured)",
    ),
    "mesh_nz": SceneKey("plate", None, _optional_int(1, 100_000), "structured: cells along z"),
    # generalized plane strain (plate2d) and the 3-D box (plate3d), see docs/plate3d.md
    "plane": SceneKey(
        "plate", None, _choice(None, "strain", "generalized"),
        "plate2d: plane strain across the width (strain, the default) or generalized plane "
        "strain (e_yy = e0 + e1 (z - H/2), zero force and moment across the width)",
    ),
    "width_aspect": SceneKey(
        "plate", None, _num(0.0, 1e3, lo_open=True, optional=True),
        "plate3d: W/L, width by half-thickness (default 4; or W)",
    ),
    "W": SceneKey(
        "plate", None, _POS_OPT, "plate3d: width across the sliding [m] (or width_aspect)"
    ),
    "sides": SceneKey(
        "plate", None, _choice(None, "free", "constrained"),
        "plate3d: the y faces traction free (the default) or a frictionless roller u_y = 0",
    ),
    "mesh_ny": SceneKey(
        "plate", None, _optional_int(1, 100_000), "plate3d structured: cells across the width"
    ),
    "friction_shear": SceneKey(
        "plate", False, _bool,
        "plate2d: the wall friction traction -F(zdot) P(z) in the elastic problem, in slip "
        "(docs/thermal-contact.md)",
    ),
    "drive_point": SceneKey(
        "plate", None, _choice(None, "bottom", "top", "distributed"),
        "plate2d with friction_shear: where the drive acts (bottom end pushing, the "
        "default; top end pulling; distributed body force)",
    ),
    "shape_tol": SceneKey("plate", 1e-4, _num(0.0, 1.0), "max change of P/p̄ before re-solving"),
    "contact_tol": SceneKey("plate", 1e-9, _num(0.0, 1e-2), "active-set tolerance (relative)"),
    "heat_solver": SceneKey(
        "plate", "mumps", _choice("mumps", "cg-gamg", "cg-jacobi"), "2-D heat solver"
    ),
    "elastic_solver": SceneKey(
        "plate", "mumps", _choice("mumps", "cg-gamg"), "2-D elasticity solver"
    ),
    "ksp_rtol": SceneKey("plate", 1e-10, _num(1e-14, 1e-4), "iterative solvers: rtol"),
    # output
    "output_dtau": SceneKey("output", 0.5, _POS, "interval of fields and checkpoints"),
    "series_dtau": SceneKey(
        "output", 0.01, _num(0.0, None), "CSV row interval (0: every step); events always"
    ),
    "fields": SceneKey("output", True, _bool, "write fields.xdmf"),
    "plots": SceneKey("output", True, _bool, "write PNG plots"),
    "checkpoint": SceneKey("output", True, _bool, "write a checkpoint at output steps"),
    "error_estimate": SceneKey(
        "output",
        True,
        _bool,
        "measure the error of period, amplitudes and final state on companions (1-D models)",
    ),
    "outputs": SceneKey(
        "output",
        ["series", "fields"],
        _list_of_str,
        "what the scene needs: series (scalar histories) and/or fields",
    ),
    # requested accuracy (model = "auto" and `fe-frog plan`); in TOML also
    # accuracy = {quantities = [...], rtol = 1e-3}
    "accuracy_quantities": SceneKey(
        "accuracy",
        ["period", "zdot_max", "p_max"],
        _quantities,
        "quantities the planner must get right: period, zdot_max, p_max",
    ),
    "accuracy_rtol": SceneKey(
        "accuracy",
        None,
        _num(1e-8, 0.5, optional=True),
        "relative error the planner plans for (model = auto; default 1e-3)",
    ),
}

#: Keys that moved to another section and are still read from their old one.
_FORMER_SECTIONS = {"contact": "plate"}

#: Short names accepted inside the [accuracy] section (``accuracy.rtol``).
_ACCURACY_ALIASES = {"quantities": "accuracy_quantities", "rtol": "accuracy_rtol"}

_SECTIONS = sorted({k.section for k in SPEC.values()})


def _suggest(name: str) -> str:
    close = difflib.get_close_matches(name, SPEC.keys(), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def parse_set(item: str) -> tuple[str, Any]:
    """Parse a ``NAME=VALUE`` override. VALUE is read as TOML, else as a bare string.

    VALUE must be one TOML value: a VALUE that goes on to a second line with another
    key (``eps1=400``, newline, ``Bi=3``) is an error, not two keys.
    """
    if "=" not in item:
        raise ParameterError(f"--set expects NAME=VALUE, got {item!r}")
    name, raw = (s.strip() for s in item.split("=", 1))
    if not name:
        raise ParameterError(f"--set expects NAME=VALUE, got {item!r} (no NAME)")
    if "." in name:
        section, name = name.split(".", 1)
        if section not in _SECTIONS:
            raise ParameterError(f"unknown scene section {section!r}; sections: {_SECTIONS}")
        if section == "accuracy":
            name = _ACCURACY_ALIASES.get(name, name)
    try:
        doc = tomllib.loads(f"v = {raw}")
    except (tomllib.TOMLDecodeError, ValueError, RecursionError):
        doc = {"v": raw}  # not TOML: a bare string, which the key's check accepts or not
    if list(doc) != ["v"]:
        raise ParameterError(f"--set {name}: the value must be one TOML value, got {raw!r}")
    return name, doc["v"]


class Scene:
    """A validated scene. Build with :meth:`from_toml`, :meth:`default` or :meth:`from_dict`.

    Attributes:
        values: the resolved key -> value mapping (defaults filled in).
        params: the resolved :class:`~fe_frog.parameters.Parameters`.
        friction: the non-dimensional :class:`~fe_frog.friction.Friction`.
        source: where the scene came from.
    """

    def __init__(self, values: dict[str, Any], *, source: str = "built-in default") -> None:
        self.source = source
        #: the keys the scene's author gave (file, --set, dict), whatever their values:
        #: the planner (model = "auto") keeps them and chooses only the others
        self.explicit = frozenset(values)
        self.values = self._validate(values)
        v = self.values
        self.params = Parameters.resolve(
            **{
                k: v[k]
                for k in (
                    "E1", "nu1", "alpha1", "lambda1", "a1", "L", "T0",
                    "m", "F_star", "alpha_T", "eps1", "gamma", "Bi", "m0",
                )
                if v[k] is not None
            }
        )
        self.law: FrictionLaw = self._make_law()
        self.friction = Friction(
            self.law, self.params.v_star, mode=v["friction"], eps0=v["eps0"]
        )
        self.h_T, _ = parse_load("h_T", v["h_T"])
        self.h_F, _ = parse_load("h_F", v["h_F"])
        self.zdot_drive = None
        if v["drive"] == "velocity":
            if v["zdot_drive"] is None:
                raise ParameterError("drive = 'velocity' needs zdot_drive (a number or formula)")
            self.zdot_drive, _ = parse_load("zdot_drive", v["zdot_drive"])
        self._cross_checks()

    # ------------------------------------------------------------------ building
    @staticmethod
    def _validate(values: dict[str, Any]) -> dict[str, Any]:
        out = {}
        for name, value in values.items():
            if name not in SPEC:
                raise ParameterError(f"unknown scene key {name!r}{_suggest(name)}")
            out[name] = SPEC[name].check(name, value)
        for name, key in SPEC.items():
            if name not in out:
                out[name] = copy.deepcopy(key.default)
        return out

    def _make_law(self) -> FrictionLaw:
        v = self.values
        if v["law"] == "stribeck":
            return make_law(
                "stribeck", **{k: v[k] for k in ("F0", "fmin", "b1", "b2", "b3", "vmin")}
            )
        if v["law"] == "coulomb":
            return make_law("coulomb", fc=v["fc"])
        if v["table"] is None:
            raise ParameterError("law = 'table' needs table = 'path/to/friction.csv'")
        path = Path(v["table"])
        if not path.is_absolute() and self.source.endswith(".toml"):
            path = Path(self.source).parent / path
        return make_law("table", table=str(path))

    def _cross_checks(self) -> None:
        v = self.values
        if v["dt"] > v["tau_end"]:
            raise ParameterError(
                f"dt = {v['dt']:g} is outside its allowed range (0, tau_end = {v['tau_end']:g}]"
            )
        if v["adaptive"] and v["scheme"] != "sdirk2":
            raise ParameterError(
                f"adaptive = true needs scheme = 'sdirk2' (embedded error estimate), "
                f"got scheme = {v['scheme']!r}"
            )
        if v["scheme"] in SCHEMES_EXPONENTIAL and v["model"] == "fe":
            raise ParameterError(
                f"scheme = {v['scheme']!r} integrates the heat exactly in a diagonal basis; "
                "it needs model = 'modal' or 'lumped' (or 'auto')"
            )
        if v["dt_max"] is not None and v["dt_max"] < v["dt"]:
            raise ParameterError(f"dt_max = {v['dt_max']:g} must be >= dt = {v['dt']:g}")
        if v["friction"] == "set-valued" and v["law"] == "stribeck" and v["F0"] < v["fmin"]:
            raise ParameterError(f"F0 = {v['F0']:g} must be >= fmin = {v['fmin']:g}")
        unknown = set(v["outputs"]) - {"series", "fields"}
        if unknown:
            raise ParameterError(f"outputs: unknown entries {sorted(unknown)}; use series, fields")
        if v["engine"] == "compiled":
            check_supported(v)
        if v["model"] in ("plate2d", "plate3d"):
            self._plate_checks()
        self._plate_model_keys()
        from fe_frog.walls import check_scene

        check_scene(v, self.groups["Bi"])
        if isinstance(v["theta0"], str):
            import numpy as np

            x = np.linspace(-1.0, 1.0, 101)
            with np.errstate(all="ignore"):
                vals = Expression(v["theta0"], "x", "theta0").array(x)
            if not np.all(np.isfinite(vals)):
                raise ParameterError(f"theta0 = {v['theta0']!r} is not finite on [-1, 1]")
        if v["dt"] < v["dt_min"]:
            raise ParameterError(f"dt = {v['dt']:g} must be >= dt_min = {v['dt_min']:g}")
        self._check_loads_over_run()

    def _check_loads_over_run(self, samples: int = 2001) -> None:
        """The loads must be finite over the whole run, not only where parse_load looked."""
        v = self.values
        loads = [("h_T", self.h_T), ("h_F", self.h_F)]
        if self.zdot_drive is not None:
            loads.append(("zdot_drive", self.zdot_drive))
        for key, fun in loads:
            for k in range(samples):
                tau = v["tau_end"] * k / (samples - 1)
                try:
                    val = fun(tau)
                except EVAL_ERRORS as exc:
                    raise ParameterError(
                        f"{key} = {v[key]!r} fails at tau = {tau:g}: {eval_error(exc)}"
                    ) from None
                if not math.isfinite(val):
                    raise ParameterError(f"{key} = {v[key]!r} is not finite at tau = {tau:g}")

    def _plate_checks(self) -> None:
        v = self.values
        m = v["model"]
        if v["H"] is not None and v["aspect"] != SPEC["aspect"].default:
            raise ParameterError("give either H (SI) or aspect (H/L), not both")
        if v["degree"] != 1:
            raise ParameterError(f"model = {m!r} needs degree = 1, got {v['degree']}")
        if v["mass"] != "lumped":
            raise ParameterError(f"model = {m!r} needs mass = 'lumped', got {v['mass']!r}")
        if v["pressure"] == "eq9":
            raise ParameterError(f"model = {m!r} takes p from reactions, not pressure = 'eq9'")
        if v["scheme"] in SCHEMES_EXPONENTIAL:
            raise ParameterError(f"model = {m!r} cannot use scheme = {v['scheme']!r}")
        if v["Bi_gap"] is not None and v["Bi_gap"] != self.groups["Bi"]:
            raise ParameterError(
                f"Bi_gap = {v['Bi_gap']:g}: model = {m!r} exchanges heat with Bi at every "
                f"wall node, in contact or not; Bi_gap must be left at Bi = {self.groups['Bi']:g}"
            )
        if v["mesh_h_corner"] > v["mesh_h"]:
            raise ParameterError(
                f"mesh_h_corner = {v['mesh_h_corner']:g} must be <= mesh_h = {v['mesh_h']:g}"
            )
        if v["mesh_h_wall"] is not None and v["mesh_h_wall"] > v["mesh_h"]:
            raise ParameterError(f"mesh_h_wall = {v['mesh_h_wall']:g} must be <= mesh_h")
        cells = {"plate2d": ("triangle", "quadrilateral"), "plate3d": ("tetrahedron", "hexahedron")}
        if v["mesh_cell"] is not None and v["mesh_cell"] not in cells[m]:
            raise ParameterError(
                f"mesh_cell = {v['mesh_cell']!r} is not a cell of model = {m!r}; choose one of "
                f"{list(cells[m])}"
            )
        if m == "plate3d" and v["plate_mesh"] == "gmsh" and v["mesh_cell"] == "hexahedron":
            raise ParameterError("model = 'plate3d': plate_mesh = 'gmsh' makes tetrahedra only; "
                                 "use plate_mesh = 'structured' for mesh_cell = 'hexahedron'")
        if m == "plate3d" and v["plate_mesh"] == "structured" and v["elastic_solver"] == "mumps":
            # a 3-D direct factorization: 1.4 GB at 1e5 dofs, growing like n^(4/3)
            A = v["H"] / self.params.L if v["H"] is not None else float(v["aspect"])
            if v["W"] is not None:
                Wa = v["W"] / self.params.L
            else:
                Wa = 4.0 if v["width_aspect"] is None else float(v["width_aspect"])
            nx = v["cells"]
            ny = v["mesh_ny"] if v["mesh_ny"] is not None else max(1, round(nx * Wa / 2.0))
            nz = v["mesh_nz"] if v["mesh_nz"] is not None else max(1, round(nx * A / 2.0))
            dofs = 3 * (nx + 1) * (ny + 1) * (nz + 1)
            if dofs > PLATE3D_MUMPS_MAX_DOFS:
                raise ParameterError(
                    f"model = 'plate3d': cells = {nx}, mesh_ny = {ny}, mesh_nz = {nz} give "
                    f"{dofs:,} elastic dofs, more than {PLATE3D_MUMPS_MAX_DOFS:,} for the direct "
                    "solver (elastic_solver = 'mumps'); lower cells (8-16 is typical), "
                    "mesh_ny, mesh_nz, or use elastic_solver = 'cg-gamg'"
                )

    def _plate_model_keys(self) -> None:
        """Keys of one plate model given with another model: an error (docs/plate3d.md)."""
        v = self.values
        m = v["model"]
        # model = "auto" takes them too: the planner picks the plate's tier (plate3d/tiers.py)
        own = {"plane": ("plate2d", "auto"), "sides": ("plate3d", "auto"),
               "width_aspect": ("plate3d", "auto"), "W": ("plate3d", "auto"),
               "mesh_ny": ("plate3d", "auto")}  # fmt: skip
        for key, models in own.items():
            if v[key] is not None and m not in models:
                raise ParameterError(
                    f"{key} = {v[key]!r} applies to model = {' or '.join(map(repr, models))} "
                    f"only, not model = {m!r}"
                )
        if v["friction_shear"] and (m != "plate2d" or v["plane"] == "generalized"):
            where = f"model = {m!r}" if m != "plate2d" else "plane = 'generalized'"
            raise ParameterError(
                f"friction_shear = true applies to model = 'plate2d' in plane strain only, not "
                f"{where} (the 1-D models' stress is uniaxial, eq. 8: no shear to add)"
            )
        if v["drive_point"] is not None and not v["friction_shear"]:
            raise ParameterError(
                f"drive_point = {v['drive_point']!r} needs friction_shear = true (without the "
                "wall shear the drive's point of application does not enter the model)"
            )
        if v["W"] is not None and v["width_aspect"] is not None:
            raise ParameterError("give either W (SI) or width_aspect (W/L), not both")
        box = [k for k in ("width_aspect", "W", "sides", "mesh_ny") if v[k] is not None]
        if m == "auto" and v["plane"] is not None and box:
            raise ParameterError(f"plane = {v['plane']!r} (the 2-D cross-section) and "
                                 f"{', '.join(box)} (the 3-D box) describe different plates")

    @classmethod
    def default(cls, overrides: Iterable[tuple[str, Any]] = ()) -> Scene:
        """The paper's fourth case (stick-slip), with optional overrides."""
        return cls.from_dict({}, overrides=overrides)

    @classmethod
    def from_dict(
        cls,
        data: dict[str, Any],
        *,
        overrides: Iterable[tuple[str, Any]] = (),
        source: str = "built-in default",
    ) -> Scene:
        """Build from a flat or sectioned dict (as parsed from TOML) plus overrides."""
        flat: dict[str, Any] = {}
        for key, value in data.items():
            if isinstance(value, dict):  # a [section] (no key takes a table value)
                if key not in _SECTIONS:
                    raise ParameterError(
                        f"unknown scene section [{key}]; sections: {', '.join(_SECTIONS)}"
                    )
                for name, item in value.items():
                    if key == "accuracy":
                        name = _ACCURACY_ALIASES.get(name, name)
                    if name in SPEC and SPEC[name].section != key and (
                        _FORMER_SECTIONS.get(name) != key
                    ):
                        raise ParameterError(
                            f"scene key {name!r} belongs in [{SPEC[name].section}], not [{key}]"
                        )
                    if name in flat:
                        raise ParameterError(f"scene key {name!r} is given twice")
                    flat[name] = item
            else:
                if key in flat:
                    raise ParameterError(f"scene key {key!r} is given twice")
                flat[key] = value
        for name, value in overrides:
            flat[name] = value
        return cls(flat, source=source)

    @classmethod
    def from_toml(cls, path: str | Path, overrides: Iterable[tuple[str, Any]] = ()) -> Scene:
        """Read a scene file, or a built-in scene by name (:func:`builtin_scenes`).

        Overrides are (name, value) pairs applied on top.
        """
        path = Path(path)
        if str(path) in builtin_scenes() and not path.is_file():  # names are short
            path = _BUILTIN_DIR / f"{path}.toml"
        data = read_toml(
            path, "scene file", missing=f" (built-in scenes: {', '.join(builtin_scenes())})"
        )
        return cls.from_dict(data, overrides=overrides, source=str(path))

    def replace(self, **changes: Any) -> Scene:
        """A copy with some keys changed (validated again)."""
        given = {k: v for k, v in self.given().items() if k not in changes}
        given.update(changes)
        out = Scene(given, source=self.source)
        out.explicit = self.explicit | frozenset(changes)
        return out

    # ------------------------------------------------------------------ views
    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def given(self) -> dict[str, Any]:
        """Keys that differ from their defaults (a minimal equivalent scene)."""
        return {k: v for k, v in self.values.items() if v != SPEC[k].default}

    @property
    def groups(self) -> dict[str, float]:
        """eps1, gamma, Bi, m0 of the resolved parameters."""
        return self.params.groups()

    def resolved(self) -> dict[str, Any]:
        """Sectioned, fully resolved scene for summaries (TOML-compatible)."""
        out: dict[str, dict[str, Any]] = {}
        p = self.params
        resolved_si = p.as_dict()
        for name, key in SPEC.items():
            value = self.values[name]
            if name in resolved_si:
                value = resolved_si[name]
            elif name in ("eps1", "gamma", "Bi", "m0"):
                value = getattr(p, name)
            if value is None:
                continue
            out.setdefault(key.section, {})[name] = value
        return out

    def to_toml(self) -> str:
        """The scene as loadable TOML: every key, defaults filled in.

        Of each SI/group pair (m/eps1, lambda1/gamma, alpha_T/Bi, F_star/m0) the form the
        scene used is written and the other follows as a comment, so the text loads
        back to the same scene and a user can edit either form.
        """
        pairs = {"m": "eps1", "lambda1": "gamma", "alpha_T": "Bi", "F_star": "m0"}
        pairs.update({g: s for s, g in pairs.items()})
        p = self.params
        derived = {**p.as_dict(), **p.groups()}
        lines = [f"# fe_frog scene (from: {_toml_escape(self.source)})"]  # one comment line
        section = None
        for name, key in SPEC.items():
            if key.section != section:
                section = key.section
                lines.append(f"\n[{section}]")
            value = self.values[name]
            if name in pairs:
                is_si = name in ("m", "lambda1", "alpha_T", "F_star")
                si = name if is_si else pairs[name]
                # the material's λ1 is the default form of gamma; the groups are for the rest
                uses_si = self.values[si] is not None or (
                    si == "lambda1" and self.values["gamma"] is None
                )
                if uses_si != is_si:
                    lines.append(f"# {name} = {_toml_value(derived[name])}  (derived)")
                    continue
                value = derived[name]
            if value is None:
                lines.append(f"# {name} =   ({key.doc})")
                continue
            lines.append(f"{name} = {_toml_value(value)}")
        return "\n".join(lines) + "\n"

    def describe_loads(self) -> dict[str, str]:
        """How h_T, h_F (and a velocity drive) are given."""
        d = {"h_T": str(self.values["h_T"]), "h_F": str(self.values["h_F"])}
        if self.zdot_drive is not None:
            d["zdot_drive"] = str(self.values["zdot_drive"])
        return d


_BUILTIN_DIR = Path(__file__).resolve().parent / "scenes"


def builtin_scenes() -> list[str]:
    """Names of the scenes shipped in ``fe_frog/scenes`` (the paper's cases)."""
    return sorted(p.stem for p in _BUILTIN_DIR.glob("*.toml"))


#: TOML's short escapes (spec 1.0, basic strings); other control characters are \\uXXXX
_TOML_ESCAPES = {"\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r",
                 '"': '\\"', "\\": "\\\\"}  # fmt: skip


def _toml_escape(text: str) -> str:
    """``text`` with every character a TOML basic string may not hold escaped."""
    out = []
    for ch in text:
        if ch in _TOML_ESCAPES:
            out.append(_TOML_ESCAPES[ch])
        elif ch < " " or ch == "\x7f":
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)  # any other Unicode character stands for itself (UTF-8)
    return "".join(out)


def _toml_value(value: Any) -> str:
    """A TOML value that ``tomllib`` reads back as ``value`` (bool, int, float, str, list)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + _toml_escape(value) + '"'
    if isinstance(value, float):
        if math.isfinite(value):
            return repr(value)
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return str(value)
