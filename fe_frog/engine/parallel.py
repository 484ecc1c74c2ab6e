"""No rank waits forever for one that raised.

An exception raised on every rank alike (a :class:`~fe_frog.core.parameters.ParameterError`
from validation, a :class:`~fe_frog.engine.coupler.RunStopped` diagnosis agreed by the ranks)
propagates normally. Any other exception may be raised on one rank only, while the
others sit in a collective that never completes; under ``mpirun -n K`` (K > 1) the guard
prints its traceback and calls ``MPI_Abort`` so that the job ends instead of hanging.
Serially it only re-raises.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Iterator
from contextlib import contextmanager

from fe_frog.core.parameters import ParameterError

__all__ = ["COLLECTIVE_ERRORS", "abort_on_error"]

#: exceptions that every rank raises together (they are decided before or by collectives)
COLLECTIVE_ERRORS: tuple[type[BaseException], ...] = (ParameterError, KeyboardInterrupt)


@contextmanager
def abort_on_error(comm, *, collective: tuple[type[BaseException], ...] = ()) -> Iterator[None]:
    """Abort the whole job when a non-collective exception escapes on a parallel ``comm``.

    Args:
        comm: the communicator whose ranks would wait for each other.
        collective: further exception types raised on every rank together.
    """
    try:
        yield
    except (*COLLECTIVE_ERRORS, *collective):
        raise
    except Exception:
        if comm.size > 1:
            print(f"fe_frog: rank {comm.rank} of {comm.size} failed; aborting the job",
                  file=sys.stderr)  # fmt: skip
            traceback.print_exc()
            sys.stderr.flush()
            comm.Abort(1)
        raise
