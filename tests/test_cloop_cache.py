"""The first-use build of the compiled loop when several processes build it at once.

`make test` runs the fast tier on two pytest-xdist workers, and `mpirun -n 2` starts two
ranks: on a machine whose install-time build is missing or stale both reach
``fe_frog.cloop.build._cached`` together, with the same empty cache. Each must end with a
loadable loop of this source, and the cache with exactly one library and no leftovers.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest
from conftest import ROOT

from fe_frog.cloop import build

#: a child: wait for the start file (all children start together), build, report
_CHILD = """
import os, sys, time
from pathlib import Path
go = Path(sys.argv[1])
while not go.exists():
    time.sleep(0.01)
from fe_frog.cloop import build
(ffi, lib), path = build._cached()  # the first-use build, whatever is installed
print(path)
print(ffi.string(lib.fe_frog_loop_tag()).decode())
"""


@pytest.mark.serial  # starts its own processes
def test_processes_that_build_at_once_all_load_one_library(tmp_path):
    cache = tmp_path / "cache"
    go = tmp_path / "go"
    path = [str(ROOT), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    env = {**os.environ, "FE_FROG_CACHE": str(cache), "OMP_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join(path)}  # fmt: skip
    env = {k: v for k, v in env.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    procs = [subprocess.Popen([sys.executable, "-c", _CHILD, str(go)], env=env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for _ in range(2)]  # fmt: skip
    time.sleep(1.0)  # let every child import and wait
    go.touch()
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (_, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err[-2000:]
    reports = [out.split() for out, _ in outs]
    assert {r[1] for r in reports} == {build.tag()}  # each loaded a library of this source
    assert len({r[0] for r in reports}) == 1  # the same file
    # one library, no temporary directory or partial file left beside it
    assert [p.name for p in cache.iterdir()] == [os.path.basename(reports[0][0])]
