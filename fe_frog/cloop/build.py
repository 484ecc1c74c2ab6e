"""The compiled loop as a library: built at install time, else on first use; loaded collectively.

``loop.c`` (next to this module) is compiled with cffi into the extension
``fe_frog.cloop._loop``:

* **at install time**: ``setup.py`` names :func:`ffibuilder` in ``cffi_modules``, so
  ``pip install`` (editable or not) and ``pip wheel`` build the extension with the
  package. cffi runs this file by path then, before the package can be imported, so
  at module level it imports only the standard library and ``layout.py``.
* **on first use**, as a fallback (an install without a compiler, or a ``loop.c`` edited
  since the install): the same source with the same flags is built into
  :func:`cache_dir` (``$FE_FROG_CACHE``, default ``$XDG_CACHE_HOME/fe_frog``) and kept.

Each build carries a tag, a hash of ``loop.c``, the generated header and the flags: an
installed extension whose tag is not that of the source next to it is stale and is not
used. ``loop_layout.h`` is generated from :mod:`fe_frog.cloop.layout` into the
build directory each time; it is not a file of the repository.

Loading is collective (:func:`load`), as in DOLFINx's form JIT: rank 0 builds (or finds)
the loop first, then one broadcast tells the other ranks whether it worked, they load it
(from a shared cache, or building their own), and one allgather of the outcome gives
every rank the same answer. A build that fails on one rank only thus puts no rank on the
compiled loop, instead of leaving the ranks in different engines (the Python engine
calls collectives every step: a hang).
"""

from __future__ import annotations

import atexit
import hashlib
import importlib
import importlib.util
import os
import platform
import shutil
import sys
import tempfile
from pathlib import Path

_HERE = Path(__file__).resolve().parent
if __name__ == "__cffi__":  # run by path from setup.py: the package is not importable yet
    _spec = importlib.util.spec_from_file_location(
        "_fe_frog_loop_layout", _HERE / "layout.py"
    )
    layout = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(layout)
else:
    from fe_frog.cloop import layout
__all__ = [
    "CDEF",
    "CFLAGS",
    "EXTENSION",
    "SOURCE",
    "SOURCE_BANDED",
    "SOURCE_FACES",
    "SOURCE_WALLS",
    "cache_dir",
    "error",
    "ffibuilder",
    "library",
    "load",
    "origin",
    "tag",
]  # fmt: skip

#: the C source of the loop
SOURCE = _HERE / "loop.c"
#: the banded FE heat stage and its loop (fe_frog.models.fe.banded), appended to loop.c's text
SOURCE_BANDED = _HERE / "loop_banded.c"
#: the wall model's stage (fe_frog.physics.walls), appended after it
SOURCE_WALLS = _HERE / "loop_walls.c"
#: walls that differ between the faces (fe_frog.engine.faces), appended after that
SOURCE_FACES = _HERE / "loop_faces.c"
#: the module the install-time build produces
EXTENSION = "fe_frog.cloop._loop"
#: what Python calls (cffi parses int64_t as the fixed-width type)
CDEF = """
int fe_frog_run(double *xn, double *xp, int n, double *Sn, double *Sp, double *ctl,
                double *mp, int64_t *cnt, const double *lam, const double *beta,
                const double *sx, const double *wx, const double *prm, const double *lp,
                const double *phi, int nphi, const double *code, double *out, int out_rows,
                double *sbuf, double *res);
int fe_frog_run_banded(double *xn, double *xp, int n, double *Sn, double *Sp, double *ctl,
                       double *mp, int64_t *cnt, int kb, int lumped, const double *Kb,
                       const double *Mb, const double *vec, double *cache, int slots,
                       const double *Kb_gap, double *cache_gap, const double *prm,
                       const double *lp, const double *code, double *out, int out_rows,
                       double *sbuf, double *res);
void fe_frog_band_unit(int n, int kb, int lumped, const double *Kb, const double *Mb,
                       const double *vec, double c, double *slot);
void fe_frog_band_stage(int n, int kb, int lumped, const double *Mb, const double *vec,
                        const double *slot, double c, const double *r, double q,
                        double *out);
double fe_frog_expr(const double *code, double t, int *err);
const char *fe_frog_loop_tag(void);
"""
#: flags: no floating-point contraction (FMA), so every operation rounds as in Python
CFLAGS = ["-O2", "-ffp-contract=off", "-fno-fast-math"]

_LIB: tuple | None = None  #: (ffi, lib) once loaded in this process
_LIB_ERROR: str | None = None  #: why it could not be, once tried
_ORIGIN: str | None = None  #: "installed" or the cached file it was loaded from


def cache_dir() -> Path:
    """Where the first-use build is kept: $FE_FROG_CACHE, else $XDG_CACHE_HOME/fe_frog."""
    if os.environ.get("FE_FROG_CACHE"):
        return Path(os.environ["FE_FROG_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "fe_frog"


def _source_text() -> str:
    """What is compiled: ``loop.c``, then ``loop_banded.c``, ``loop_walls.c``, ``loop_faces.c``.

    They use loop.c's helpers (and loop_faces.c loop_walls.c's).
    """
    return "\n".join(p.read_text() for p in (SOURCE, SOURCE_BANDED, SOURCE_WALLS, SOURCE_FACES))


def tag() -> str:
    """The hash of what the loop is built from: the C sources, the generated header, the flags."""
    text = "|".join([_source_text(), layout.header(), *CFLAGS])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def ffibuilder(
    module: str = EXTENSION, header_dir: str | Path | None = None, *, optional: bool = True
):
    """The cffi builder of the loop (what ``setup.py``'s ``cffi_modules`` names).

    Args:
        module: the module name of the extension.
        header_dir: where to write the generated ``loop_layout.h`` (default: a temporary
            directory removed when the process exits, as the install-time build wants).
        optional: a failed compilation does not fail the install (setuptools' optional
            extension): without a compiler the package installs, and ``engine = "auto"``
            runs the Python loop.

    Returns:
        A ``cffi.FFI`` with the loop's declarations and source set.
    """
    import cffi

    if header_dir is None:
        header_dir = tempfile.mkdtemp(prefix="fe_frog_loop_")
        atexit.register(shutil.rmtree, header_dir, ignore_errors=True)
    (Path(header_dir) / "loop_layout.h").write_text(layout.header())
    src = _source_text()
    src += f'\nconst char *fe_frog_loop_tag(void) {{ return "{tag()}"; }}\n'
    ffi = cffi.FFI()
    ffi.cdef(CDEF)
    ffi.set_source(module, src, include_dirs=[str(header_dir)], extra_compile_args=CFLAGS,
                   libraries=["m"], optional=optional)  # fmt: skip
    return ffi


def _installed():
    """(ffi, lib) of the install-time build when it is there and of this source, else None."""
    try:
        mod = importlib.import_module(EXTENSION)
    except ImportError:
        return None
    if mod.ffi.string(mod.lib.fe_frog_loop_tag()).decode() != tag():
        return None  # loop.c or the layout changed since the install: build it afresh
    return mod.ffi, mod.lib


def _cached():
    """(ffi, lib) of the first-use build: built in :func:`cache_dir` unless there already.

    The file name carries the tag and the cffi and Python versions, so a changed source
    is rebuilt. Processes that build at the same time each build in their own directory
    and move the result into place atomically.
    """
    import cffi

    key = "|".join([tag(), cffi.__version__, sys.version, platform.machine()])
    name = "_fe_frog_loop_" + hashlib.sha256(key.encode()).hexdigest()[:16]
    cache = cache_dir()
    found = sorted(cache.glob(name + ".*so")) if cache.is_dir() else []
    if found:
        path = found[0]
    else:
        cache.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=cache) as tmp:
            ffi = ffibuilder(name, header_dir=tmp, optional=False)
            built = Path(ffi.compile(tmpdir=tmp, verbose=False))
            path = cache / built.name
            os.replace(built, path)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return (mod.ffi, mod.lib), str(path)


def library():
    """(ffi, lib) of the loop in this process, or None (then :func:`error` says why).

    Not collective: the engine choice of a run goes through :func:`load`.
    """
    global _LIB, _LIB_ERROR, _ORIGIN
    if _LIB is not None or _LIB_ERROR is not None:
        return _LIB
    try:
        lib = _installed()
        if lib is not None:
            _LIB, _ORIGIN = lib, "installed"
        else:
            _LIB, _ORIGIN = _cached()
    except Exception as exc:  # no compiler, no cffi, unwritable cache: say which
        _LIB_ERROR = f"{type(exc).__name__}: {exc}".strip()[:300]
    return _LIB


def error() -> str | None:
    """Why :func:`library` returned None in this process (None if it did not, or not yet)."""
    return _LIB_ERROR


def origin() -> str | None:
    """Where the loaded loop came from: ``"installed"``, or the path of the cached build."""
    return _ORIGIN


def _reason(failed: list[tuple[int, str]], size: int) -> str:
    """One message for every rank: the first rank that failed, its error, how many more."""
    rank, err = failed[0]
    where = ""
    if size > 1:
        others = f" and {len(failed) - 1} other rank(s)" if len(failed) > 1 else ""
        where = f" on rank {rank}{others}"
    return f"the compiled loop could not be built{where} ({err}); it needs cffi and a C compiler"


def load(comm=None) -> tuple[tuple | None, str | None]:
    """((ffi, lib), None) on every rank of ``comm``, or (None, the reason) on every rank.

    Collective on ``comm`` when it has more than one rank: every rank must call it.
    Rank 0 builds first; the others load after it succeeded (from the shared cache, or
    by building their own where the cache is not shared); one allgather of the outcome
    makes the answer the same on every rank.

    Args:
        comm: the communicator of the run (None: this process alone).
    """
    if comm is None or comm.size == 1:
        lib = library()
        return (lib, None) if lib is not None else (None, _reason([(0, _LIB_ERROR)], 1))
    first = None
    if comm.rank == 0:
        library()
        first = _LIB_ERROR
    first = comm.bcast(first, root=0)
    if first is None and comm.rank != 0:
        library()
    # ranks that did not try (rank 0 failed) report None: the message names who failed
    outcomes = comm.allgather(_LIB_ERROR if (comm.rank == 0 or first is None) else None)
    failed = [(r, e) for r, e in enumerate(outcomes) if e is not None]
    if failed:
        return None, _reason(failed, comm.size)
    return _LIB, None
