"""Forked children of a single-threaded process: the post-processing worker's parallel jobs.

:func:`can_fork` says whether forking is safe here; :func:`start` runs a function in a
forked child that leaves without the interpreter's teardown, its result the exit code;
:func:`exit_code` waits for it. Imports nothing heavy, so a process can fork before it
imports Matplotlib or SciPy (the children then do not wait for those imports).
"""

from __future__ import annotations

import os

__all__ = ["FAILED", "can_fork", "die_with_parent", "exit_code", "start"]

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


def die_with_parent(parent: int | None = None) -> None:
    """Have the kernel kill this process when its parent dies (Linux; elsewhere nothing).

    A worker or a forked job whose run was killed (``SIGKILL``, no clean-up) would
    otherwise compute on, for a long run's companions minutes, with nobody to read it.
    ``parent``: the parent's pid as the parent saw it before forking (a parent that died
    even earlier is then noticed too); None: this process's parent now.
    """
    import signal

    parent = os.getppid() if parent is None else parent
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before the prctl took
        os._exit(FAILED)


def start(fn) -> int:
    """Run ``fn()`` (an int: the exit code) in a forked child; returns its pid.

    The child leaves with ``os._exit`` (no teardown, no buffers flushed: it must write
    what it writes itself), with :data:`FAILED` if ``fn`` raised.
    """
    parent = os.getpid()
    pid = os.fork()
    if pid == 0:
        code = FAILED
        try:
            die_with_parent(parent)
            code = fn()
        finally:
            os._exit(code)
    return pid


def exit_code(pid: int) -> int:
    """Wait for the child ``pid``; its exit code (:data:`FAILED` if it did not exit)."""
    _, status = os.waitpid(pid, 0)
    return os.WEXITSTATUS(status) if os.WIFEXITED(status) else FAILED
