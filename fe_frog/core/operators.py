"""DOLFINx-free pieces of the linear algebra: the per-c operator cache, the redundant threshold.

:class:`OperatorCache` keeps the factorized stage operators of every model (PETSc's in
:mod:`fe_frog.fem`, the compiled loop's band slots); :data:`REDUNDANT_BELOW` decides where
a parallel 1-D system is solved redundantly. They are here, not in :mod:`fe_frog.fem.linalg`
(which re-exports them), so that a run on cached operators imports no DOLFINx.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from typing import Any

__all__ = ["REDUNDANT_BELOW", "OperatorCache"]

#: Below this many global rows a parallel LU is done redundantly (every rank factors
#: the whole small matrix): for the 1-D systems that is 6x faster than MUMPS on 2 ranks
#: (53 vs 345 us per step, benchmarks/bench_core.py).
REDUNDANT_BELOW = 20_000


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
