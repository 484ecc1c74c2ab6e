"""The engine of a run is chosen collectively: every rank the same one, or every rank fails.

A build of the compiled loop that fails on one rank only (simulated here: that rank's
loader is told the compiler failed) must put no rank on the compiled loop, because the
Python coupler calls collectives that the compiled loop does not. Under
``mpirun -n 2`` (``mpi`` tests) the ranks are real; serially, one test starts its own
2-rank job.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from conftest import VENV_BIN

from fe_frog.analysis.planner import plan_scene
from fe_frog.cloop import build as cloop
from fe_frog.config import capabilities
from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.engine.coupler import Coupler
from fe_frog.models import make_coupler
from fe_frog.models.compiled import CompiledCoupler

BASE = {"model": "modal", "modes": 8, "scheme": "sdirk2", "dt": 0.125, "tau_end": 2.0,
        "outputs": ["series"], "plots": False, "checkpoint": False}  # fmt: skip
FAIL = "CompileError: command 'cc' failed (simulated)"


def _fail_on(monkeypatch, comm, rank: int) -> None:
    """This rank's build fails (the others build as usual)."""
    if comm.rank == rank:
        monkeypatch.setattr(cloop, "_LIB", None)
        monkeypatch.setattr(cloop, "_LIB_ERROR", FAIL)


@pytest.mark.mpi
@pytest.mark.parametrize("where", ["first", "last"])
def test_a_build_failing_on_one_rank_puts_every_rank_on_the_python_loop(monkeypatch, comm, where):
    bad = 0 if where == "first" else comm.size - 1
    _fail_on(monkeypatch, comm, bad)
    model = make_coupler(comm, Scene.from_dict(BASE))  # engine = "auto"
    engines = comm.allgather(type(model).__name__)
    whys = comm.allgather(model.describe().get("engine_why"))
    assert engines == ["Coupler"] * comm.size
    assert whys == [whys[0]] * comm.size  # one message, on every rank
    where_txt = f" on rank {bad}" if comm.size > 1 else ""
    assert whys[0] == [
        f"the compiled loop could not be built{where_txt} ({FAIL}); it needs cffi and a C compiler"
    ]
    # and the run goes on, on every rank alike
    assert [i.tau for i in model.evolve()][-1] == 2.0


@pytest.mark.mpi
def test_engine_compiled_fails_on_every_rank_with_one_message(monkeypatch, comm):
    _fail_on(monkeypatch, comm, comm.size - 1)
    try:
        make_coupler(comm, Scene.from_dict({**BASE, "engine": "compiled"}))
    except ParameterError as exc:
        message = str(exc)
    else:
        message = None
    messages = comm.allgather(message)
    assert messages[0] is not None and messages == [messages[0]] * comm.size
    assert messages[0].startswith("engine = 'compiled': the compiled loop could not be built")


@pytest.mark.mpi
def test_the_planner_makes_the_same_plan_on_every_rank(monkeypatch, comm):
    # the planner keeps discretization keys a scene gives: leave them all to it
    given = {k: v for k, v in BASE.items() if k not in ("modes", "scheme", "dt")}
    scene = Scene.from_dict({**given, "model": "auto", "tau_end": 40.0, "accuracy_rtol": 1e-2})
    good = plan_scene(scene, comm=comm).choice
    assert good.get("engine") == "compiled"  # the loop builds here: the plan takes it
    _fail_on(monkeypatch, comm, comm.size - 1)
    plans = comm.allgather(plan_scene(scene, comm=comm).choice)
    assert plans == [plans[0]] * comm.size
    assert plans[0].get("engine") != "compiled"


@pytest.mark.mpi
def test_where_every_rank_builds_every_rank_runs_compiled(comm):
    model = make_coupler(comm, Scene.from_dict(BASE))
    assert comm.allgather(isinstance(model, CompiledCoupler)) == [True] * comm.size


def test_a_scene_the_loop_cannot_run_needs_no_collective():
    # decided from the scene alone, which every rank holds: no rank asks the others
    class NoCollectives:
        size, rank = 2, 0

        def __getattr__(self, name):
            raise AssertionError(f"collective {name} called")

    values = Scene.from_dict({**BASE, "coupling": "staggered"}).values
    engine, why = capabilities.choose_engine(NoCollectives(), values)
    assert engine == "python" and why == ["coupling = 'staggered' (implicit only)"]
    values = Scene.from_dict({**BASE, "engine": "python"}).values
    assert capabilities.choose_engine(NoCollectives(), values) == ("python", [])
    model = make_coupler(NoCollectives(), Scene.from_dict({**BASE, "engine": "python"}))
    assert type(model) is Coupler


_SCRIPT = """
from mpi4py import MPI
import fe_frog.cloop.build as cloop
from fe_frog.models import make_coupler
from fe_frog.config.scene import Scene
comm = MPI.COMM_WORLD
if comm.rank == 1:  # the build fails here only
    cloop._LIB, cloop._LIB_ERROR = None, "CompileError: simulated"
model = make_coupler(comm, Scene.from_dict({BASE!r}))
steps = sum(1 for _ in model.evolve())
line = f"{type(model).__name__} {steps} {model.describe()['engine_why']}"
open(f"{OUT}/rank{comm.rank}.txt", "w").write(line)
"""


@pytest.mark.serial  # starts its own 2-rank job
def test_a_build_failing_on_rank_1_only_under_mpirun(tmp_path):
    script = tmp_path / "choice.py"
    script.write_text(_SCRIPT.replace("{BASE!r}", repr(BASE)).replace("{OUT}", str(tmp_path)))
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    cmd = [str(VENV_BIN / "mpirun"), "-n", "2", sys.executable, str(script)]
    subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, check=True)
    lines = [(tmp_path / f"rank{r}.txt").read_text() for r in range(2)]
    why = "the compiled loop could not be built on rank 1 (CompileError: simulated)"
    assert lines == [f"Coupler 16 ['{why}; it needs cffi and a C compiler']"] * 2
