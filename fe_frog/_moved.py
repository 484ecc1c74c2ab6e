"""Old module names, kept importable after the package was laid out by concern.

Until version 0.1 the modules sat flat in :mod:`fe_frog` (``fe_frog.scene``,
``fe_frog.coupler``, ``fe_frog.io``, ...). They now live in subpackages
(docs/architecture.md). Code written against the old names keeps working: importing an
old name returns the module at its new place (the same module object, so classes and
isinstance checks agree) and issues a :class:`DeprecationWarning` that names the new
place. :data:`MOVED` is the one table of the moves; ``fe_frog/__init__.py`` installs the
finder. Standard library only.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import importlib.util
import sys
import warnings

__all__ = ["MOVED", "forwarder", "install", "new_name"]

#: old dotted name below ``fe_frog`` -> new dotted name below ``fe_frog``
MOVED: dict[str, str] = {
    "_dolfinx": "fem._dolfinx",
    "banded": "models.fe.banded",
    "bifurcation": "studies.bifurcation",
    "body": "physics.body",
    "checkpoint": "engine.checkpoint",
    "continuation": "studies.continuation",
    "coupler": "engine.coupler",
    "diagnostics": "analysis.diagnostics",
    "elasticity": "fem.elasticity",
    "error_estimate": "analysis.error_estimate",
    "expressions": "core.expressions",
    "floquet": "analysis.floquet",
    "friction": "physics.friction",
    "heat": "fem.heat",
    "inputfiles": "core.inputfiles",
    "io": "output.series",
    "linalg": "fem.linalg",
    "mesh": "fem.mesh",
    "models.capabilities": "config.capabilities",
    "models.cloop": "cloop.build",
    "models.loadcode": "cloop.loadcode",
    "models.loop_layout": "cloop.layout",
    "output": "output.fields",
    "parallel": "engine.parallel",
    "parameters": "core.parameters",
    "petsc_backend": "models.fe.petsc_backend",
    "planner": "analysis.planner",
    "plate2d": "models.plate2d",
    "plate3d": "models.plate3d",
    "plate3d.tiers": "analysis.tiers",
    "plotting": "output.plotting",
    "problem": "models.fe.problem",
    "scene": "config.scene",
    "shooting": "analysis.orbits",
    "stability": "analysis.stability",
    "stability_figures": "analysis.stability_figures",
    "studies": "studies.verification",
    "sweep": "studies.sweep",
    "timestepping": "engine.timestepping",
    "validity": "analysis.validity",
    "walls": "physics.walls",
}


#: old module names that are new packages; their ``__getattr__`` forwards the old contents
_NOW_PACKAGES = ("output", "studies")


def new_name(fullname: str) -> str | None:
    """The new dotted name of an old ``fe_frog.…`` module name, or None if it did not move.

    A name below a moved package moves with it (``fe_frog.plate2d.mesh`` ->
    ``fe_frog.models.plate2d.mesh``). New names are never rewritten: ``fe_frog.output``
    and ``fe_frog.studies`` are packages now, and only their old *module* contents are
    forwarded (by their ``__getattr__``).
    """
    if not fullname.startswith("fe_frog."):
        return None
    rest = fullname[len("fe_frog.") :]
    for old in sorted(MOVED, key=len, reverse=True):
        if old in _NOW_PACKAGES:
            continue
        if rest == old or rest.startswith(old + "."):
            return "fe_frog." + MOVED[old] + rest[len(old) :]
    return None


class _Alias:
    """Finds an old name and loads it as the module at the new name.

    A meta path finder and loader by protocol (``find_spec``, ``create_module``,
    ``exec_module``), not by subclassing ``importlib.abc``: that import (it brings
    importlib.resources) took 37 ms of every run's start.
    """

    def __init__(self):
        self._specs = {}

    def find_spec(self, fullname, path=None, target=None):
        new = new_name(fullname)
        if new is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, self, origin=new)

    def create_module(self, spec):
        warnings.warn(
            f"{spec.name} moved to {spec.origin}; import it from there",
            DeprecationWarning,
            stacklevel=3,
        )
        module = importlib.import_module(spec.origin)
        self._specs[spec.name] = module.__spec__
        return module

    def exec_module(self, module):
        # the module is the new one, already executed; the import system has just set its
        # __spec__ to the alias spec: give it back its own
        module.__spec__ = self._specs.pop(module.__spec__.name, module.__spec__)


def install() -> None:
    """Put the alias finder first on :data:`sys.meta_path` (once)."""
    if not any(isinstance(f, _Alias) for f in sys.meta_path):
        sys.meta_path.insert(0, _Alias())


def forwarder(package: str, target: str):
    """A module ``__getattr__`` for a package that replaced a module of the same name.

    The old module's names are looked up in ``target`` on first use (so importing the
    package imports nothing more), with a DeprecationWarning that names their new place.
    A submodule of the package is not looked up there: ``from package import submodule``
    asks the package first, and looking in ``target`` would import it (for
    ``fe_frog.output``, DOLFINx) before the submodule is found.
    """

    def __getattr__(name: str):
        if name.startswith("__") or importlib.util.find_spec(f"{package}.{name}") is not None:
            raise AttributeError(name)
        module = importlib.import_module(target)
        if not hasattr(module, name):
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        warnings.warn(f"{package}.{name} moved to {target}.{name}", DeprecationWarning,
                      stacklevel=2)  # fmt: skip
        return getattr(module, name)

    return __getattr__
