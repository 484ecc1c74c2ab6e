"""The summary's commit, read from ``.git`` without starting git: the commit git names."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from fe_frog.output.provenance import _read_git_head, git_commit

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="needs git")


def _git(repo, *args) -> str:
    env = {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@x", "GIT_COMMITTER_NAME": "t",
           "GIT_COMMITTER_EMAIL": "t@x", "HOME": str(repo), "PATH": "/usr/bin:/bin"}  # fmt: skip
    res = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True,
                         env=env, check=True)  # fmt: skip
    return res.stdout.strip()


def test_the_commit_is_gits_on_every_layout(tmp_path):
    repo = tmp_path / "repo"
    repo.mkdir()
    _git(repo, "init", "-q", "-b", "main")
    (repo / "a").write_text("1")
    _git(repo, "add", "a")
    _git(repo, "commit", "-q", "-m", "one")
    seen = {"loose branch": _read_git_head(repo / ".git") == _git(repo, "rev-parse", "HEAD")}
    (repo / "a").write_text("2")
    _git(repo, "commit", "-q", "-am", "two")
    _git(repo, "pack-refs", "--all")
    seen["packed"] = _read_git_head(repo / ".git") == _git(repo, "rev-parse", "HEAD")
    _git(repo, "worktree", "add", "-q", str(tmp_path / "wt"), "-b", "side", "HEAD~1")
    wt = tmp_path / "wt"
    seen["worktree"] = _read_git_head(wt / ".git") == _git(wt, "rev-parse", "HEAD")
    seen["worktree is not main"] = _git(wt, "rev-parse", "HEAD") != _git(repo, "rev-parse", "HEAD")
    _git(repo, "checkout", "-q", "--detach", "HEAD~1")
    seen["detached"] = _read_git_head(repo / ".git") == _git(repo, "rev-parse", "HEAD")
    assert seen == dict.fromkeys(seen, True)
    assert _read_git_head(tmp_path / "nothing" / ".git") is None


def test_this_checkouts_commit_is_gits():
    from pathlib import Path

    import fe_frog

    root = Path(fe_frog.__file__).resolve().parents[1]
    if not (root / ".git").exists():
        pytest.skip("not a git checkout")
    assert git_commit() == _git(root, "rev-parse", "HEAD")
