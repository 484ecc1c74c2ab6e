"""Where a run's numbers come from: versions, the commit, the MPI size (``summary.json``).

The commit is read from the checkout's ``.git`` files where they are plain (a branch, a
detached HEAD, a worktree, packed refs): starting ``git`` cost a run about 10 ms. Anything
else asks ``git rev-parse HEAD``; outside a checkout the commit is None.
"""

from __future__ import annotations

import platform
import subprocess
import sys
import time
from pathlib import Path

import fe_frog

__all__ = ["git_commit", "provenance"]


def git_commit() -> str | None:
    """The checkout's commit: read from ``.git`` (no process), else ``git rev-parse HEAD``."""
    try:
        sha = _read_git_head(Path(fe_frog.__file__).resolve().parents[1] / ".git")
    except (OSError, ValueError, UnicodeDecodeError):
        sha = None
    if sha is not None:
        return sha
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(fe_frog.__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def _read_git_head(dot_git: Path) -> str | None:
    """HEAD's commit from the files of a repository or worktree (None: not plain enough).

    A detached HEAD holds the sha; a branch is a loose ref or a line of ``packed-refs``,
    in the common directory of a worktree. Anything else (no ``.git``, a symbolic ref to a
    ref that is not there) is None, and :func:`git_commit` asks git.
    """
    if not dot_git.exists():
        return None
    git_dir = dot_git
    if dot_git.is_file():  # a worktree or submodule: "gitdir: PATH"
        text = dot_git.read_text().strip()
        if not text.startswith("gitdir:"):
            return None
        git_dir = (dot_git.parent / text[len("gitdir:"):].strip()).resolve()
    head = (git_dir / "HEAD").read_text().strip()
    if not head.startswith("ref:"):
        return head if _is_sha(head) else None
    ref = head[len("ref:"):].strip()
    common = git_dir
    if (git_dir / "commondir").is_file():
        common = (git_dir / (git_dir / "commondir").read_text().strip()).resolve()
    for base in (git_dir, common):
        loose = base / ref
        if loose.is_file():
            sha = loose.read_text().strip()
            return sha if _is_sha(sha) else None
    packed = common / "packed-refs"
    if packed.is_file():
        for line in packed.read_text().splitlines():
            parts = line.split()
            if len(parts) == 2 and parts[1] == ref and _is_sha(parts[0]):
                return parts[0]
    return None


def _is_sha(text: str) -> bool:
    return len(text) in (40, 64) and all(c in "0123456789abcdef" for c in text)


def provenance(comm) -> dict:
    """Versions, commit and MPI size for summaries.

    DOLFINx and PETSc versions are reported when they were loaded (the FE model); a
    reduced model never imports them, and they are reported as ``None``.
    """
    dolfinx_v = petsc_v = None
    if "dolfinx" in sys.modules:
        from fe_frog.fem._dolfinx import PETSc, dolfinx

        dolfinx_v = dolfinx.__version__
        petsc_v = ".".join(str(v) for v in PETSc.Sys.getVersion())
    return {
        "fe_frog": fe_frog.__version__,
        "dolfinx": dolfinx_v,
        "petsc": petsc_v,
        "python": platform.python_version(),
        "git_commit": git_commit(),
        "mpi_size": comm.size,
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
