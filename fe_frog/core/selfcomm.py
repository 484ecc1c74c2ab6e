"""A communicator of this process alone that needs no MPI library: :class:`SelfComm`.

The models that replicate their work on every rank (modal, lumped, the compiled loops;
:mod:`fe_frog.models.base`) use a communicator only for its rank and size and for
collectives that are identities on one process. Importing mpi4py costs a run about 0.09 s
(loading the MPI library and ``MPI_Init``, this machine), as much as the default scene's
whole solve; the error estimate's companion runs, each in a forked child of the
post-processing worker, therefore run on a :class:`SelfComm` instead of ``MPI.COMM_SELF``.

Only the methods these models call exist. Anything else (a DOLFINx mesh, a PETSc solver,
``Abort``) needs a real communicator and fails with an ``AttributeError``/``TypeError`` that
names it, never silently.
"""

from __future__ import annotations

from typing import Any

__all__ = ["SelfComm"]


class SelfComm:
    """``MPI.COMM_SELF``'s semantics for one process, without MPI: rank 0 of size 1.

    The object collectives return what they are given (``bcast``, ``allreduce``) or a list
    of it (``gather`` on the root, ``allgather``), as mpi4py's do on one rank.
    """

    rank = 0
    size = 1

    def Get_rank(self) -> int:
        """0."""
        return 0

    def Get_size(self) -> int:
        """1."""
        return 1

    def bcast(self, obj: Any, root: int = 0) -> Any:
        """``obj`` (the root's object is everyone's)."""
        self._root(root)
        return obj

    def allreduce(self, obj: Any, op: Any = None) -> Any:
        """``obj`` (the reduction over one value, whatever ``op``)."""
        return obj

    def gather(self, obj: Any, root: int = 0) -> list:
        """``[obj]`` on the root."""
        self._root(root)
        return [obj]

    def allgather(self, obj: Any) -> list:
        """``[obj]``."""
        return [obj]

    def barrier(self) -> None:
        """Nothing to wait for."""

    Barrier = barrier

    def _root(self, root: int) -> None:
        if root != 0:
            raise ValueError(f"root = {root}: a communicator of one process has rank 0 only")

    def __repr__(self) -> str:
        return "SelfComm()"
