"""Direct solvers and per-step-size operator caches for the constant FE operators."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from fe_frog.fem._dolfinx import PETSc

__all__ = ["OperatorCache", "SolveError", "lu_solver"]


class SolveError(RuntimeError):
    """A linear solve did not converge; the message carries PETSc's reason."""


#: Below this many global rows a parallel LU is done redundantly (every rank factors
#: the whole small matrix): for the 1-D systems that is 6x faster than MUMPS on 2 ranks
#: (53 vs 345 us per step, benchmarks/bench_core.py).
REDUNDANT_BELOW = 20_000


def lu_solver(A: PETSc.Mat, prefix: str, *, package: str | None = None) -> PETSc.KSP:
    """A KSP that applies a reused LU factorization of ``A``.

    Serially PETSc's own LU; in parallel a redundant LU for small systems
    (< :data:`REDUNDANT_BELOW` rows) and MUMPS otherwise. All give the same result to
    round-off. Options can be overridden at run time through the PETSc options database
    with ``prefix`` (e.g. ``-fe_frog_heat_pc_type``).
    """
    comm = A.getComm()
    ksp = PETSc.KSP().create(comm)
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(A)
    ksp.setType("preonly")
    pc = ksp.getPC()
    if comm.getSize() > 1 and package is None and A.getSize()[0] < REDUNDANT_BELOW:
        pc.setType("redundant")
        opts = PETSc.Options()
        for key, val in (("redundant_ksp_type", "preonly"), ("redundant_pc_type", "lu")):
            if not opts.hasName(prefix + key):  # the user's -prefix options win
                opts[prefix + key] = val
        ksp.setFromOptions()
        ksp.setUp()
        return ksp
    pc.setType("lu")
    pc.setFactorSolverType(package or ("mumps" if comm.getSize() > 1 else "petsc"))
    ksp.setFromOptions()
    ksp.setUp()
    return ksp


def check_solve(ksp: PETSc.KSP, what: str) -> None:
    """Raise :class:`SolveError` when the last solve of ``ksp`` failed."""
    reason = ksp.getConvergedReason()
    if reason < 0:
        raise SolveError(f"{what}: linear solve failed, PETSc KSPConvergedReason = {reason}")


class OperatorCache:
    """A bounded LRU cache of operators keyed by the implicit coefficient c = γ·dt.

    Adaptive stepping draws dt from a ladder of levels, so only a few distinct keys
    occur; event location and milestone steps add one-off keys that the LRU drops.
    """

    def __init__(
        self, build: Callable[[float], Any], destroy: Callable[[Any], None], size: int = 128
    ):
        self._build = build
        self._destroy = destroy
        self._size = size
        self._items: OrderedDict[float, Any] = OrderedDict()
        self._scratch: tuple[float, Any] | None = None
        self.builds = 0

    def __call__(self, c: float, *, keep: bool = True) -> Any:
        """The operator for coefficient c, built on first use.

        With ``keep=False`` (event location, a step shortened to hit an output time) a
        missing operator goes into a single scratch slot instead, so one-off step sizes
        do not evict the ladder levels.
        """
        item = self._items.get(c)
        if item is not None:
            self._items.move_to_end(c)
            return item
        if not keep:
            if self._scratch is not None and self._scratch[0] == c:
                return self._scratch[1]
            if self._scratch is not None:
                self._destroy(self._scratch[1])
            self._scratch = (c, self._build(c))
            self.builds += 1
            return self._scratch[1]
        item = self._build(c)
        self.builds += 1
        self._items[c] = item
        if len(self._items) > self._size:
            _, old = self._items.popitem(last=False)
            self._destroy(old)
        return item

    def __len__(self) -> int:
        return len(self._items)

    def clear(self) -> None:
        """Destroy every cached operator."""
        for item in self._items.values():
            self._destroy(item)
        self._items.clear()
        if self._scratch is not None:
            self._destroy(self._scratch[1])
            self._scratch = None
