"""The scene keys as data: each key's section, default, allowed values and meaning.

:data:`SPEC` is the one table of the scene's keys (the paper's material and loads, the
non-dimensional groups of eqs. (11)-(12), the friction law of eq. (43), the initial state
of eq. (16), the time and space discretization, the plate models, the output and the
requested accuracy); :class:`SceneKey` is one of its entries and the ``_num``, ``_int``,
``_choice``, ... factories make the range checks the entries carry. ``_toml_value`` and
``_toml_escape`` write a value back as TOML that ``tomllib`` reads as the same value.
:class:`~fe_frog.config.scene.Scene` validates a scene against this table. This module
imports no DOLFINx.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from fe_frog.config.capabilities import ENGINES
from fe_frog.core.expressions import Expression, parse_load
from fe_frog.core.parameters import STEEL, ParameterError, check_range

__all__ = [
    "ACCURACY_QUANTITIES", "LOAD_KEYS", "PLATE3D_MAX_DOFS",
    "PLATE3D_MUMPS_MAX_DOFS",
    "SCHEMES_EXPONENTIAL", "SPEC", "SceneKey",
]  # fmt: skip

#: Largest structured plate3d mesh (elastic dofs) a scene may give the direct solver.
PLATE3D_MUMPS_MAX_DOFS = 600_000
#: Largest structured plate3d mesh (elastic dofs) for any solver (CG + GAMG: 3.5 GiB per 1e6
#: dofs on 1 rank, 5.3 GiB on 2, docs/plate3d.md §7).
PLATE3D_MAX_DOFS = 2_000_000
#: Schemes that need a backend with an exponential heat step (modal, lumped).
SCHEMES_EXPONENTIAL = ("etd1", "etd2")
#: The keys the loads over the run depend on (``Scene._check_loads_over_run``).
LOAD_KEYS = frozenset({"h_T", "h_F", "drive", "zdot_drive", "tau_end"})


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
        from fe_frog.physics.walls import ExchangeLaw

        ExchangeLaw(name, v, var)
        return v

    return check


def _partition(name, v):
    if v == "contact":
        return v
    if isinstance(v, str):
        raise ParameterError(f"{name} = {v!r}: a number in [0, 1] or 'contact'")
    return check_range(name, v, 0.0, 1.0)


#: The keys ``wall_right`` may give the right wall (x = +L): the wall model of one face.
WALL_RIGHT_KEYS = ("wall", "wall_lambda", "wall_a", "wall_thickness", "wall_theta_far",
                   "wall_theta0", "wall_cells", "Bi_contact", "Bi_gap_law",
                   "heat_partition")  # fmt: skip


def _wall_right(name, v):
    """A table of walls keys for the right wall, each checked by its own key's check."""
    if v is None:
        return None
    if not isinstance(v, dict):
        raise ParameterError(
            f"{name} must be a table of the right wall's keys ({', '.join(WALL_RIGHT_KEYS)}), "
            f"e.g. {{wall = 'conducting', wall_lambda = 50, ...}}, got {v!r}"
        )
    out = {}
    for key, item in v.items():
        if key not in WALL_RIGHT_KEYS:
            allowed = ", ".join(WALL_RIGHT_KEYS)
            raise ParameterError(f"{name}.{key} is not a key of the right wall; allowed: {allowed}")
        out[key] = SPEC[key].check(f"{name}.{key}", item)
    return out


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
        "Biot number of the wall exchange while the contact is open (default: Bi; 0: insulated; "
        "plate2d, plate3d: at each open wall node)",
    ),
    # thermal contact beyond the paper (docs/thermal-contact.md; fe_frog/physics/walls.py)
    "Bi_contact": SceneKey(
        "walls", None, _exchange("p"),
        "wall exchange of the closed contact vs pressure: number, formula in p or table "
        "[[p, Bi], ...] (default: Bi; plate2d, plate3d: h(P) of each wall node's own P)",
    ),
    "Bi_gap_law": SceneKey(
        "walls", None, _exchange("g"),
        "wall exchange of the open gap vs gap width g (by U*): formula in g, e.g. "
        "'k/(g + gr)', or table [[g, Bi], ...] (default: Bi_gap; plates: each open node's gap)",
    ),
    "heat_partition": SceneKey(
        "walls", 1.0, _partition,
        "fraction of the frictional heat entering the plate (1: the paper; the rest enters "
        "the walls), or 'contact': equal surface temperatures with conducting walls",
    ),
    "wall": SceneKey(
        "walls", "sink", _choice("sink", "conducting"),
        "the walls: heat sinks at h_T (the paper) or 1-D conducting layers (plates: one "
        "behind every wall node, constant Bi_contact / Bi_gap)",
    ),
    "wall_lambda": SceneKey("walls", None, _POS_OPT, "conducting wall: conductivity [W/(m K)]"),
    "wall_a": SceneKey("walls", None, _POS_OPT, "conducting wall: diffusivity [m^2/s]"),
    "wall_thickness": SceneKey("walls", None, _POS_OPT, "conducting wall: thickness [m]"),
    "wall_theta_far": SceneKey(
        "walls", None, _optional_load, "conducting wall: far-side temperature (default h_T)"
    ),
    "wall_theta0": SceneKey("walls", 0.0, _num(), "conducting wall: initial temperature"),
    "wall_cells": SceneKey("walls", 32, _int(2, 100_000), "conducting wall: P1 cells"),
    "wall_right": SceneKey(
        "walls", None, _wall_right,
        "the right wall (x = +L) its own wall model: a table overriding the walls keys above "
        "for that face (wall, wall_lambda, wall_a, wall_thickness, wall_theta_far, "
        "wall_theta0, wall_cells, Bi_contact, Bi_gap_law, heat_partition); the flat keys are "
        "then the left wall's (default: both walls alike; model = 'fe', 'plate2d', 'plate3d')",
    ),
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
        "time loop of fe/modal/lumped: compiled (C: the Python coupler's algorithm for every"
        " scheme the model has, both frictions with events, adaptivity, both drives, loads"
        " and formulas it can translate, unilateral contact, the [walls] options; implicit"
        " coupling), python (every feature), or auto: compiled where it applies and can be"
        " built (the summary says why not)",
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
    "mesh_edge_zone": SceneKey(
        "plate", 0.0, _num(0.0, 1e3),
        "structured: depth (by L) of the zone at each free face (z: ends; plate3d y: sides) "
        "with cells mesh_edge_h, then cells doubling up to mesh_edge_hmax (the graded "
        "meshes of docs/plate3d.md §6); 0 = equal cells (mesh_nz, mesh_ny)",
    ),
    "mesh_edge_h": SceneKey(
        "plate", None, _num(1e-4, 1.0, optional=True),
        "structured, mesh_edge_zone > 0: the cell size (by L) within the zone (default "
        "2/cells, the thickness's cell size)",
    ),
    "mesh_edge_hmax": SceneKey(
        "plate", 1.0, _num(1e-4, 1e3),
        "structured, mesh_edge_zone > 0: the largest cell (by L) beyond the zone (never "
        "below mesh_edge_h)",
    ),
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
        "plate2d (plane strain or generalized), plate3d: the wall friction traction "
        "-F(zdot) P along z in the elastic problem, in slip (docs/thermal-contact.md §6)",
    ),
    "drive_point": SceneKey(
        "plate", None, _choice(None, "bottom", "top", "distributed"),
        "plate2d, plate3d with friction_shear: where the drive acts (bottom end z = 0 "
        "pushing, the default; top end z = H pulling; distributed body force)",
    ),
    "shape_tol": SceneKey("plate", 1e-4, _num(0.0, 1.0), "max change of P/p̄ before re-solving"),
    "contact_tol": SceneKey("plate", 1e-9, _num(0.0, 1e-2), "active-set tolerance (relative)"),
    "heat_solver": SceneKey(
        "plate", "auto", _choice("auto", "mumps", "cg-gamg", "cg-jacobi"),
        "plate heat solver; auto: mumps in 2-D; in 3-D per operator (per c and open set) "
        "cg-jacobi where its stiffness number c max(Kt_ii/m_i) is small, cg-gamg above "
        "(fe_frog/core/solver_costs.py, docs/plate3d.md §7)",
    ),
    "elastic_solver": SceneKey(
        "plate", "auto", _choice("auto", "mumps", "cg-gamg"),
        "plate elasticity solver; auto: mumps in 2-D; in 3-D mumps where its set-up is "
        "cheap, cg-gamg where mumps would not fit, and between them cg-gamg that moves a "
        "contact set's operator to mumps once it has served enough solves to pay for the "
        "factorization (fe_frog/core/solver_costs.py, docs/plate3d.md §7)",
    ),
    "ksp_rtol": SceneKey("plate", 1e-10, _num(1e-14, 1e-4), "iterative solvers: rtol"),
    # output
    "output_dtau": SceneKey("output", 0.5, _POS, "interval of fields and checkpoints"),
    "series_dtau": SceneKey(
        "output", 0.01, _num(0.0, None), "CSV row interval (0: every step); events always"
    ),
    "fields": SceneKey("output", True, _bool, "write fields.xdmf"),
    "plots": SceneKey("output", True, _bool, "write PNG plots"),
    "plotter": SceneKey(
        "output", "pillow", _choice("pillow", "matplotlib"),
        "what draws the 1-D run's PNGs: pillow (fast, no Matplotlib import) or matplotlib "
        "(publication quality)",
    ),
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
    if isinstance(value, dict):  # an inline table (wall_right)
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    return str(value)
