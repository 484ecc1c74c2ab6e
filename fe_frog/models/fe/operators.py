"""The banded FE model's operators as plain arrays, and their cache on disk.

:class:`~fe_frog.models.fe.banded.BandedFEThermal` runs on a handful of arrays that
DOLFINx assembles once (:class:`BandedOperators`): M and K + Bi B in band form, the
vectors ∫φ_i, b, the pressure weights s, θ0, the right face's vector and, when the scene
writes fields, the linear maps from Θ to the fields the XDMF file holds (θ and u at the
vertices, σ_xx per cell, with the contact held and open). Nothing else of DOLFINx is read
in the time loop or at the output times, so a run whose arrays are cached needs no
DOLFINx at all: its import and the set-up were most of a planned run's time (issue 14).

The cache (:func:`cached`) is keyed by what the set-up reads (the scene's
:data:`~fe_frog.models.fe.banded.SETUP_KEYS`, Bi and whether fields are written: a test
records that it reads nothing else), the number of ranks (DOLFINx's parallel solves
round differently), the source of the set-up code and the installed DOLFINx, FFCx, Basix,
UFL and petsc4py (their files' sizes and times). A hit loads the very arrays a build
would make, so a run from the cache equals a run that builds them, bit for bit
(``tests/test_operator_cache.py``). Files go to :func:`directory`: ``cache_dir()/operators``
(the C loop's cache directory: ``$FE_FROG_CACHE``, else ``$XDG_CACHE_HOME/fe_frog``), or
the directory ``$FE_FROG_OPERATOR_CACHE`` names; they are written atomically.
``FE_FROG_OPERATOR_CACHE=off`` builds every time and writes nothing (the test suite runs
so, except the tests of the cache). Only small systems are cached (:data:`MAX_DOFS`: the
field maps are dense).

No DOLFINx here: building is the caller's ``build`` function.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

__all__ = ["MAX_DOFS", "BandedOperators", "cache_key", "cached", "directory", "enabled"]

#: Systems up to this many dofs get field maps and a cache entry (4 dense maps of
#: ~n/2 × n doubles: 1 MB at this size; the planner's largest 1-D choice has 257 dofs).
MAX_DOFS = 257
#: a format tag of the cache files (bump it when BandedOperators changes meaning)
FORMAT = "1"
#: the packages whose installation the cached arrays depend on
PACKAGES = ("dolfinx", "basix", "ffcx", "ufl", "petsc4py")
#: the set-up's own source (relative to the package root)
SOURCES = ("fem", "models/fe")


@dataclass
class BandedOperators:
    """What the banded FE model runs on, in the dofs' order along x.

    ``maps``: (name, the map's rows, its columns n) → ``Ft``, ``Fu``, ``Fs`` (contact
    held) and ``Fu_free``, ``Fs_free`` (open: the free expansion, centred), each
    with ``xv`` (vertices) and ``xc`` (cell midpoints) sorted, or empty without fields.
    """

    n: int
    kb: int
    lumped: bool
    x: np.ndarray
    Kb: np.ndarray
    Mb: np.ndarray | None
    vec: np.ndarray  #: [∫φ_i | b | s]
    bR: np.ndarray
    theta0: np.ndarray
    Kb_gap: np.ndarray | None
    describe: dict
    maps: dict = field(default_factory=dict)

    def save(self, path: Path) -> None:
        """Write the arrays to ``path`` (``.npz``, atomically: a reader sees all or nothing)."""
        import json

        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "maps"}
        arrays = {k: v for k, v in arrays.items() if v is not None}
        arrays["describe"] = np.array(json.dumps(self.describe))
        arrays.update({f"map_{k}": v for k, v in self.maps.items()})
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> BandedOperators:
        """The arrays :meth:`save` wrote."""
        import json

        with np.load(path, allow_pickle=False) as d:
            got = {k: d[k] for k in d.files}
        maps = {k[4:]: got.pop(k) for k in list(got) if k.startswith("map_")}
        kw = {f.name: got.get(f.name) for f in fields(cls) if f.name != "maps"}
        kw.update(n=int(kw["n"]), kb=int(kw["kb"]), lumped=bool(kw["lumped"]),
                  describe=json.loads(str(kw["describe"])))  # fmt: skip
        return cls(**kw, maps=maps)


_OFF, _ON = ("off", "0", "no", "false"), ("", "on", "1", "yes", "true")


def enabled() -> bool:
    """Whether the cache is on (``FE_FROG_OPERATOR_CACHE`` is not ``off``/``0``/``no``)."""
    return os.environ.get("FE_FROG_OPERATOR_CACHE", "on").strip().lower() not in _OFF


def directory() -> Path:
    """Where the cache files go: ``$FE_FROG_OPERATOR_CACHE`` if it names a directory."""
    from fe_frog.cloop.build import cache_dir

    value = os.environ.get("FE_FROG_OPERATOR_CACHE", "").strip()
    return cache_dir() / "operators" if value.lower() in _ON else Path(value)


def _installed() -> list[str]:
    """The installed packages the arrays depend on: each module file's size and time."""
    out = []
    for name in PACKAGES:
        spec = importlib.util.find_spec(name)
        origin = spec.origin if spec is not None else None
        st = os.stat(origin) if origin else None
        out.append(f"{name}:{origin}:{st.st_size if st else 0}:{st.st_mtime_ns if st else 0}")
    return out


def _source() -> list[str]:
    root = Path(__file__).resolve().parents[2]
    files = sorted(p for d in SOURCES for p in (root / d).glob("*.py"))
    return [hashlib.sha256(p.read_bytes()).hexdigest() for p in files]


def cache_key(setup_key: tuple, ranks: int) -> str:
    """The cache file's name for a set-up (its :meth:`Setups.key`) on ``ranks`` ranks."""
    text = "|".join([FORMAT, repr(setup_key), str(ranks), *_installed(), *_source()])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def cached(comm, setup_key: tuple, dofs: int, build) -> tuple[BandedOperators, object]:
    """The operators of a set-up: from the cache, or ``build()`` (collective) and cached.

    ``build()`` returns ``(BandedOperators, fe)`` (``fe``: the DOLFINx model it built,
    kept for the large systems' field output); a hit returns ``(operators, None)``.
    Rank 0 looks the file up and every rank learns the answer, so either every rank
    builds (collectively) or none does.
    """
    use = enabled() and dofs <= MAX_DOFS
    path = directory() / f"{cache_key(setup_key, comm.size)}.npz" if use else None
    ops = None
    if use and comm.rank == 0 and path.is_file():
        try:
            ops = BandedOperators.load(path)
        except Exception:  # a damaged entry is rebuilt (and replaced)
            ops = None
    hit = ops is not None
    if comm.size > 1:
        hit = comm.bcast(hit, root=0)
        if hit:
            ops = comm.bcast(ops, root=0)
    if hit:
        return ops, None
    ops, fe = build()
    if use and comm.rank == 0:
        try:
            ops.save(path)
        except OSError:  # a read-only cache: the run goes on, it only builds next time too
            pass
    return ops, fe
