"""Forked children of a single-threaded process: the post-processing worker's parallel jobs.

:func:`can_fork` says whether forking is safe here; :func:`start` runs a function in a
forked child that leaves without the interpreter's teardown, its result the exit code;
:func:`exit_code` waits for it. Imports nothing heavy, so a process can fork before it
imports Matplotlib or SciPy (the children then do not wait for those imports).
"""

from __future__ import annotations

import os

__all__ = ["FAILED", "can_fork", "exit_code", "start"]

#: the exit code of a child whose function raised (or that died)
FAILED = 1


def can_fork() -> bool:
    """Whether this process may fork safely: POSIX, and a single thread (Linux: /proc).

    A forked child of a multi-threaded process holds only the forking thread, and locks
    another thread held stay locked in it; the post-processing worker runs one thread.
    """
    try:
        return hasattr(os, "fork") and len(os.listdir("/proc/self/task")) == 1
    except OSError:
        return False


def start(fn) -> int:
    """Run ``fn()`` (an int: the exit code) in a forked child; returns its pid.

    The child leaves with ``os._exit`` (no teardown, no buffers flushed: it must write
    what it writes itself), with :data:`FAILED` if ``fn`` raised.
    """
    pid = os.fork()
    if pid == 0:
        code = FAILED
        try:
            code = fn()
        finally:
            os._exit(code)
    return pid


def exit_code(pid: int) -> int:
    """Wait for the child ``pid``; its exit code (:data:`FAILED` if it did not exit)."""
    _, status = os.waitpid(pid, 0)
    return os.WEXITSTATUS(status) if os.WIFEXITED(status) else FAILED
