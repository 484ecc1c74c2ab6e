"""The package's layout holds: layers, no import cycles, DOLFINx-free packages, small modules.

docs/architecture.md draws the house; these tests keep it standing. The import graph is
read from the source with :mod:`ast`, so imports inside functions (lazy imports) and
under ``TYPE_CHECKING`` count as much as those at the top of a module.
"""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from fe_frog._moved import new_name

PKG = Path(__file__).resolve().parents[1] / "fe_frog"

#: lowest first; a module may import its own package and any package of a lower layer
LAYERS = (
    ("_moved",),
    ("core",),
    ("cloop",),
    ("physics", "fem"),
    ("config", "output"),
    ("engine",),
    ("models",),
    ("analysis",),
    ("postprocess",),
    ("run",),
    ("studies",),
    ("cli",),
)
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}

#: the marked packages: their modules import no DOLFINx, PETSc or UFL, not even lazily
DOLFINX_FREE = ("core", "cloop", "physics", "config", "engine", "analysis")
DOLFINX_MODULES = ("dolfinx", "dolfinx_solver", "petsc4py", "slepc4py", "ufl", "basix", "ffcx")
#: fe_frog modules that import DOLFINx; a DOLFINx-free module may not import them either
DOLFINX_USERS = ("fe_frog.fem", "fe_frog.models.fe", "fe_frog.models.plate2d",
                 "fe_frog.models.plate3d", "fe_frog.output.fields")  # fmt: skip

MAX_LINES = 600


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Every module ``name`` imports, as dotted names, wherever the import statement is."""
    tree = ast.parse(path.read_text(), str(path))
    is_pkg = path.name == "__init__.py"
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[: len(base) - node.level + (1 if is_pkg else 0)]
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module
            found.add(mod)
            for a in node.names:  # `from pkg import module` imports pkg.module
                if f"{mod}.{a.name}" in MODULES or new_name(f"{mod}.{a.name}"):
                    found.add(f"{mod}.{a.name}")
    return found


GRAPH = {name: {m for m in _imports(name, p) if m in MODULES} for name, p in MODULES.items()}


def _unit(module: str) -> str:
    """The layer unit of a module: its subpackage, or the top-level module's own name."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_every_unit_has_a_layer():
    units = {_unit(m) for m in MODULES} - {""}
    assert units <= set(LAYER), f"modules outside the layer table: {units - set(LAYER)}"


def test_imports_run_downward():
    wrong = []
    for name, deps in GRAPH.items():
        for dep in deps:
            a, b = _unit(name), _unit(dep)
            if not a or not b or a == b:
                continue
            if LAYER[b] >= LAYER[a]:
                wrong.append(f"{name} -> {dep}")
    assert not wrong, "imports that run sideways or upward:\n" + "\n".join(sorted(wrong))


def test_no_import_cycle():
    # a package's __init__ and its own submodules may name each other (re-exports); every
    # other cycle, lazy imports included, is a design error
    def edges(name):
        for dep in GRAPH[name]:
            if dep == name or name.startswith(dep + ".") or dep.startswith(name + "."):
                continue
            yield dep

    state, stack, cycles = {}, [], []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for d in edges(n):
            if state.get(d) == 1:
                cycles.append(" -> ".join([*stack[stack.index(d) :], d]))
            elif d not in state:
                visit(d)
        stack.pop()
        state[n] = 2

    for n in sorted(GRAPH):
        if n not in state:
            visit(n)
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


@pytest.mark.parametrize("package", DOLFINX_FREE)
def test_marked_packages_import_no_dolfinx_in_source(package):
    mod = importlib.import_module(f"fe_frog.{package}")
    assert getattr(mod, "DOLFINX_FREE", False) is True
    bad = []
    for name, path in MODULES.items():
        if not (name == f"fe_frog.{package}" or name.startswith(f"fe_frog.{package}.")):
            continue
        for dep in _imports(name, path):
            if dep.split(".")[0] in DOLFINX_MODULES or any(
                dep == u or dep.startswith(u + ".") for u in DOLFINX_USERS
            ):
                bad.append(f"{name} imports {dep}")
    assert not bad, "\n".join(bad)


def test_unmarked_packages_say_so():
    for unit in set(LAYER) - set(DOLFINX_FREE):
        path = PKG / unit / "__init__.py"
        if path.exists():
            mod = importlib.import_module(f"fe_frog.{unit}")
            assert not getattr(mod, "DOLFINX_FREE", False), unit


@pytest.mark.serial
def test_marked_packages_load_no_dolfinx():
    names = [m for m in MODULES if _unit(m) in DOLFINX_FREE]
    code = (
        "import sys\n"
        f"for m in {names!r}: __import__(m)\n"
        f"bad = [m for m in sys.modules if m.split('.')[0] in {DOLFINX_MODULES!r}]\n"
        "print(bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


@pytest.mark.parametrize("name", sorted(MODULES))
def test_module_is_small(name):
    lines = MODULES[name].read_text().count("\n")
    assert lines <= MAX_LINES, f"{name} has {lines} lines (at most {MAX_LINES})"


def test_old_names_are_the_new_modules():
    from fe_frog._moved import MOVED

    for old, new in MOVED.items():
        if old in ("output", "studies"):  # the new packages forward the old contents
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            old_mod = importlib.import_module(f"fe_frog.{old}")
        new_mod = importlib.import_module(f"fe_frog.{new}")
        assert old_mod is new_mod, old
        assert new_mod.__spec__.name == f"fe_frog.{new}"
        assert new_name(f"fe_frog.{old}") == f"fe_frog.{new}"
        if caught:  # only the first import of the old name warns
            assert "moved to" in str(caught[0].message)
    # a module below a moved package moves with it
    import fe_frog.models.plate2d.mesh as new_mesh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        old_mesh = importlib.import_module("fe_frog.plate2d.mesh")
        from fe_frog.io import load_run
        from fe_frog.output import FieldWriter
    assert old_mesh is new_mesh
    from fe_frog.output.fields import FieldWriter as new_writer
    from fe_frog.output.series import load_run as new_load_run

    assert FieldWriter is new_writer and load_run is new_load_run


def test_a_submodule_of_a_forwarding_package_imports_only_itself():
    # ``from fe_frog.output import forking`` asks the package's forwarder first; it must
    # not look the name up in the old module's new place (fields: DOLFINx)
    code = (
        "import sys\n"
        "from fe_frog.output import forking\n"
        f"print([m for m in sys.modules if m.split('.')[0] in {DOLFINX_MODULES!r}])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_own_code_uses_the_new_names():
    # the old names are for users' code; ours would hide a dependency from the layer check
    root = PKG.parent
    old = []
    for folder in ("fe_frog", "tests", "benchmarks", "demos", "tools"):
        for path in sorted((root / folder).rglob("*.py")):
            name = ".".join(path.relative_to(root).with_suffix("").parts)
            for dep in _imports(name, path):
                if dep and new_name(dep) is not None and "_moved" not in name \
                        and path.name != "test_architecture.py":  # fmt: skip
                    old.append(f"{path.relative_to(root)}: {dep} (now {new_name(dep)})")
    assert not old, "\n".join(old)
