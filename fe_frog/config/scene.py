"""A scene: what to model, from which state, how finely, and what to write -- as data.

Scenes are TOML files. Sections only group keys for readability; every key name is
unique across sections, so ``--set eps1=400`` needs no section (``--set
groups.eps1=400`` also works). The built-in default scene is the paper's fourth case
(m0 = 0.14, Bi = 5, steel γ, ε1 = 800, from rest with θ = 0, τ ∈ [0, 40]).

Every value is validated when the scene is built, before any MPI collective, and an
unknown key is an error, so a typo is never silently ignored. The keys themselves (their
sections, defaults and ranges) are data, in :mod:`fe_frog.config.spec`; their names are
importable from here too. This module imports no DOLFINx.
"""

from __future__ import annotations

import copy
import difflib
import math
import tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from fe_frog.config.capabilities import check_supported
from fe_frog.config.spec import (
    _ACCURACY_ALIASES,
    _FORMER_SECTIONS,
    _SECTIONS,
    ACCURACY_QUANTITIES,
    LOAD_KEYS,
    PLATE3D_MAX_DOFS,
    PLATE3D_MUMPS_MAX_DOFS,
    SCHEMES_EXPONENTIAL,
    SPEC,
    SceneKey,
    _toml_escape,
    _toml_value,
)
from fe_frog.config.spec import _NONNEG_OPT as _NONNEG_OPT
from fe_frog.config.spec import _POS as _POS
from fe_frog.config.spec import _POS_OPT as _POS_OPT
from fe_frog.config.spec import _TOML_ESCAPES as _TOML_ESCAPES
from fe_frog.config.spec import _bool as _bool
from fe_frog.config.spec import _choice as _choice
from fe_frog.config.spec import _exchange as _exchange
from fe_frog.config.spec import _int as _int
from fe_frog.config.spec import _list_of_str as _list_of_str
from fe_frog.config.spec import _load as _load
from fe_frog.config.spec import _num as _num
from fe_frog.config.spec import _optional_int as _optional_int
from fe_frog.config.spec import _optional_load as _optional_load
from fe_frog.config.spec import _partition as _partition
from fe_frog.config.spec import _path as _path
from fe_frog.config.spec import _quantities as _quantities
from fe_frog.config.spec import _theta0 as _theta0
from fe_frog.core.expressions import EVAL_ERRORS, Expression, eval_error, parse_load
from fe_frog.core.grading import structured_lines
from fe_frog.core.inputfiles import read_toml
from fe_frog.core.parameters import ParameterError, Parameters
from fe_frog.physics.friction import Friction, FrictionLaw, make_law

__all__ = ["ACCURACY_QUANTITIES", "SPEC", "Scene", "SceneKey", "builtin_scenes", "parse_set"]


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
        params: the resolved :class:`~fe_frog.core.parameters.Parameters`.
        friction: the non-dimensional :class:`~fe_frog.physics.friction.Friction`.
        source: where the scene came from.
    """

    def __init__(self, values: dict[str, Any], *, source: str = "built-in default",
                 _loads_checked: bool = False) -> None:  # fmt: skip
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
        self._cross_checks(check_loads=not _loads_checked)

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
                d = key.default  # the lists are copied (the numbers and strings are immutable)
                out[name] = copy.deepcopy(d) if isinstance(d, list | dict) else d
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

    def _cross_checks(self, check_loads: bool = True) -> None:
        v = self.values
        if v["dt"] > v["tau_end"]:
            raise ParameterError(
                f"dt = {v['dt']:g} is outside its allowed range (0, tau_end = {v['tau_end']:g}]"
            )
        planned_scheme = v["model"] == "auto" and "scheme" not in self.explicit
        if v["adaptive"] and v["scheme"] != "sdirk2" and not planned_scheme:  # auto: sdirk2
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
        from fe_frog.physics.walls import check_scene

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
        if check_loads:
            self._check_loads_over_run()

    def _check_loads_over_run(self, samples: int = 2001) -> None:
        """The loads must be finite over the whole run, not only where parse_load looked.

        It reads the keys :data:`LOAD_KEYS` only (:meth:`replace` relies on that).
        """
        v = self.values
        loads = [("h_T", self.h_T), ("h_F", self.h_F)]
        if self.zdot_drive is not None:
            loads.append(("zdot_drive", self.zdot_drive))
        for key, fun in loads:
            if not isinstance(v[key], str) or v[key].strip() == "step":
                continue  # a number (parse_load checked it is finite) or the unit step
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
        if m == "plate3d" and v["Bi_gap"] is not None and v["Bi_gap"] != self.groups["Bi"] \
                and v["sides"] != "constrained":  # fmt: skip
            raise ParameterError(
                f"Bi_gap = {v['Bi_gap']:g}: model = {m!r} takes Bi_gap != Bi only with "
                "sides = 'constrained' (with free sides the active set and the open nodes' "
                "heat operator did not settle near a contact loss, docs/plate3d.md §2); "
                f"leave Bi_gap at Bi = {self.groups['Bi']:g}"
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
        if m == "plate3d" and v["plate_mesh"] == "structured":
            # a 3-D direct factorization: 1.4 GiB at 1e5 dofs, 5.2 GiB at 2.9e5; CG + GAMG
            # 3.5 GiB (1 rank) to 5.3 GiB (2 ranks) at 1.07e6 (docs/plate3d.md §7)
            A = v["H"] / self.params.L if v["H"] is not None else float(v["aspect"])
            if v["W"] is not None:
                Wa = v["W"] / self.params.L
            else:
                Wa = 4.0 if v["width_aspect"] is None else float(v["width_aspect"])
            nx = v["cells"]
            lines = structured_lines(v, "plate3d", A, Wa)  # equal or graded (mesh_edge_*)
            ny, nz = lines["y"].size - 1, lines["z"].size - 1
            dofs = 3 * (nx + 1) * (ny + 1) * (nz + 1)
            solver = v["elastic_solver"]
            limit = PLATE3D_MUMPS_MAX_DOFS if solver == "mumps" else PLATE3D_MAX_DOFS
            if dofs > limit:
                what = ("the direct solver (elastic_solver = 'mumps')" if solver == "mumps"
                        else f"elastic_solver = {solver!r} (CG + GAMG: 3.5-5.3 GiB per 1e6 dofs)")
                raise ParameterError(
                    f"model = 'plate3d': cells = {nx}, mesh_ny = {ny}, mesh_nz = {nz} give "
                    f"{dofs:,} elastic dofs, more than {limit:,} for {what}; lower cells "
                    "(8-16 is typical), mesh_ny, mesh_nz"
                    + (", or use elastic_solver = 'cg-gamg'" if solver == "mumps" else "")
                )  # fmt: skip

    def _plate_model_keys(self) -> None:
        """Keys of one plate model given with another model: an error (docs/plate3d.md)."""
        v = self.values
        m = v["model"]
        self._graded_keys()
        # model = "auto" takes them too: the planner picks the plate's tier (analysis/tiers.py)
        own = {"plane": ("plate2d", "auto"), "sides": ("plate3d", "auto"),
               "width_aspect": ("plate3d", "auto"), "W": ("plate3d", "auto"),
               "mesh_ny": ("plate3d", "auto")}  # fmt: skip
        for key, models in own.items():
            if v[key] is not None and m not in models:
                raise ParameterError(
                    f"{key} = {v[key]!r} applies to model = {' or '.join(map(repr, models))} "
                    f"only, not model = {m!r}"
                )
        # model = "auto" with a plate's geometry keys plans a plate tier (analysis/tiers.py:
        # PLATE_GEOMETRY_KEYS), never the 1-D layer with the shear on
        plate_auto = m == "auto" and any(
            v[k] is not None for k in ("width_aspect", "W", "sides", "mesh_ny", "plane", "H"))
        if v["friction_shear"] and m not in ("plate2d", "plate3d") and not plate_auto:
            raise ParameterError(
                f"friction_shear = true applies to model = 'plate2d' or 'plate3d' (or 'auto' "
                f"with a plate's keys) only, not model = {m!r} (the 1-D models' stress is "
                "uniaxial, eq. 8: no shear to add)"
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

    def _graded_keys(self) -> None:
        """The graded structured mesh's keys (mesh_edge_*): where they mean something."""
        v = self.values
        m, keys = v["model"], ("mesh_edge_zone", "mesh_edge_h", "mesh_edge_hmax")
        given = [k for k in keys if v[k] != SPEC[k].default]
        if not given:
            return
        if m not in ("plate2d", "plate3d", "auto"):
            raise ParameterError(
                f"{given[0]} = {v[given[0]]!r} applies to model = 'plate2d', "
                f"'plate3d' or 'auto' only, not model = {m!r}"
            )
        if v["plate_mesh"] != "structured":
            raise ParameterError(
                f"{given[0]} = {v[given[0]]!r} grades the structured mesh; it needs "
                "plate_mesh = 'structured' (a gmsh mesh is graded by mesh_h_corner, "
                "mesh_h_wall, mesh_h)"
            )
        if v["mesh_edge_zone"] == 0.0:
            raise ParameterError(
                f"{given[0]} = {v[given[0]]!r} needs mesh_edge_zone > 0 "
                "(the depth of the refined zone, by L; 0 = equal cells)"
            )
        if m == "plate3d" and v["mesh_cell"] == "tetrahedron":
            raise ParameterError(
                "mesh_cell = 'tetrahedron': mesh_edge_zone > 0 makes hexahedra only (the "
                "tensor box of docs/plate3d.md §6); leave mesh_cell unset or 'hexahedron'"
            )
        graded = {"mesh_nz": v["ends"] == "free"}
        if m != "plate2d":
            graded["mesh_ny"] = (v["sides"] or "free") == "free"
        if not any(graded.values()):
            raise ParameterError(
                f"mesh_edge_zone = {v['mesh_edge_zone']:g} grades toward the free faces, and "
                "every face pair is constrained (ends"
                + (", sides" if m != "plate2d" else "")
                + " = 'constrained'): leave mesh_edge_zone at 0"
            )
        for k, on in graded.items():
            if on and v[k] is not None:
                raise ParameterError(
                    f"{k} = {v[k]}: with mesh_edge_zone > 0 the cells toward the free faces "
                    f"are mesh_edge_h, mesh_edge_zone, mesh_edge_hmax; leave {k} unset"
                )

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
            if isinstance(value, dict) and (key in _SECTIONS or key not in SPEC):  # a [section]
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
        """A copy with some keys changed (validated again).

        The loads are sampled over the run again only when a key they depend on
        (:data:`LOAD_KEYS`) changed: this scene's were checked when it was made.
        """
        given = {k: v for k, v in self.given().items() if k not in changes}
        given.update(changes)
        out = Scene(given, source=self.source, _loads_checked=not set(changes) & LOAD_KEYS)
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
    """Names of the scenes shipped in ``fe_frog/config/scenes`` (the paper's cases)."""
    return sorted(p.stem for p in _BUILTIN_DIR.glob("*.toml"))

