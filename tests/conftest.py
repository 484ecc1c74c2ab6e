"""Shared fixtures.

Every test runs serially (``make test-serial``). Tests whose behaviour depends on the
communicator are marked ``mpi`` and also run under
``mpirun -n 2 python -m mpi4py -m pytest -m mpi`` (``make test-mpi``): distributed =
serial comparisons, parallel output and restarts across rank counts, sweeps over
sub-communicators, errors that every rank must raise. A test that requests
:func:`shared_tmp` is about several ranks sharing files: mark it ``mpi``. Tests marked
``serial`` start their own processes and are skipped under mpirun.
"""

from __future__ import annotations

import gc
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
# The compiled FE model's operators are built, not read from a user's cache, so a test's
# outcome does not depend on what earlier runs left there (the CLI processes the tests
# start inherit this); tests/test_operator_cache.py turns the cache on in a tmp directory.
os.environ["FE_FROG_OPERATOR_CACHE"] = "off"


def _comm():
    from mpi4py import MPI

    return MPI.COMM_WORLD


@pytest.fixture(scope="session")
def comm():
    """MPI.COMM_WORLD."""
    return _comm()


def pytest_configure(config):
    config.addinivalue_line("markers", "skip_in_parallel: runs only serially")


def pytest_collection_modifyitems(config, items):
    if _comm().size > 1:
        skip = pytest.mark.skip(reason="serial only")
        for item in items:
            if "skip_in_parallel" in item.keywords or "serial" in item.keywords:
                item.add_marker(skip)


#: models a test made through :func:`tracked`, destroyed when it ends, in creation order
_TRACKED: list = []


def tracked(model):
    """``model``, destroyed when the test ends (collective: every rank made the same ones).

    A plate model holds PETSc solvers that Python's collector cannot free (the C side
    keeps references), each MUMPS factorization with communicators of its own: left to
    the collector, the plate models of the MPI tier used up MPICH's 2048 communicators
    (measured: 38 runs of test_plate_walls' h(P) scene on 2 ranks, ~54 each).
    """
    _TRACKED.append(model)
    return model


def restarted_tail(make, rows, tmp_path, at: float):
    """A run made by ``make()`` whole, and again restarted at τ = ``at`` from a checkpoint.

    Asserts that the restarted rows (``rows(model)``, the model evolved to its τ_end) are
    the whole run's tail, bit for bit; returns (whole, restarted) for further checks.
    """
    import numpy as np

    from fe_frog.engine.checkpoint import load_checkpoint, save_checkpoint

    whole = make()
    a = rows(whole)
    first = make()
    for _ in first.evolve(tau_end=at):
        pass
    save_checkpoint(first, tmp_path / "ck.npz", series_rows=0)
    second = make()
    load_checkpoint(second, tmp_path / "ck.npz")
    b = rows(second)
    assert np.array_equal(a[-len(b) :], b)
    return whole, second


@pytest.fixture(autouse=True)
def _gc_barrier():
    """Free PETSc objects collectively after each test (as dolfinx's conftest does).

    petsc4py does not destroy a parallel object when Python collects it (the ranks would
    do so at different times): it keeps it until ``PETSc.garbage_cleanup``, collective.
    Objects the C side still references are not freed so: see :func:`tracked`.
    """
    yield
    while _TRACKED:
        _TRACKED.pop(0).destroy()
    gc.collect()
    petsc = sys.modules.get("petsc4py.PETSc")
    if petsc is not None:
        petsc.garbage_cleanup(_comm())
    _comm().barrier()


@pytest.fixture
def shared_tmp(tmp_path_factory, comm):
    """A temporary directory that is the same on every rank."""
    path = tmp_path_factory.mktemp("shared") if comm.rank == 0 else None
    return Path(comm.bcast(str(path) if path else None, root=0))


def run_cli(*args: str, np: int = 1, timeout: float = 600, env: dict | None = None, **kw):
    """Run ``fe-frog`` in a subprocess (``np`` > 1 under mpirun); returns CompletedProcess.

    Tests that call this are marked ``serial``: they start their own MPI jobs.
    """
    exe = [str(VENV_BIN / "fe-frog")]
    if np > 1:
        exe = [str(VENV_BIN / "mpirun"), "-n", str(np), *exe]
    # a child of an MPI process must not inherit its PMI connection
    base = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "PMIX_", "HYDRA"))}
    full_env = {**base, "OMP_NUM_THREADS": "1", **(env or {})}
    return subprocess.run(
        [*exe, *args], capture_output=True, text=True, timeout=timeout, env=full_env, **kw
    )
