# fe_frog: all set-up goes through this file.
#   make demo      create/refresh .venv, run the default scene (paper case 4) on 2 ranks
#   make test      create/refresh .venv, run the fast test tier (on 2 pytest-xdist workers),
#                  then its mpi tests on 2 ranks
#   make test-all  the fast tier plus the slow studies
#   make bench     the benchmarks (tables in results/benchmarks)
#   make verify    docs/verification.md from the convergence studies
#   make figures   the figure gallery in docs/img
SHELL := /bin/bash
VENV ?= .venv
PYTHON ?= $(shell tools/find-python.sh)
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.fe_frog-installed
CONSTRAINTS := requirements/constraints.txt
NP ?= 2
MPIRUN := $(VENV)/bin/mpirun -n $(NP)
PYTEST_MPI := $(MPIRUN) $(VPY) -m mpi4py -m pytest -p no:cacheprovider
WORKERS ?= 2
XDIST := $(if $(filter 0,$(WORKERS)),-p no:xdist,-n $(WORKERS) --dist loadfile)
OUT ?= results/default
export OMP_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1

.PHONY: FORCE all venv demo test test-all test-serial test-mpi lint bench figures verify clean distclean

all: test

# The venv is stale when its interpreter is gone or older than 3.12 (checked on every
# make run: a removed base Python breaks the venv without touching any file here), or
# when pyproject.toml / the constraints changed since the last install.
VPY_WORKS := [ -x $(VPY) ] && $(VPY) -c 'import sys; sys.exit(sys.version_info < (3, 12))' 2>/dev/null
VENV_OK := $(shell $(VPY_WORKS) && echo yes)
ifneq ($(VENV_OK),yes)
$(STAMP): FORCE
endif
FORCE:

$(STAMP): pyproject.toml $(CONSTRAINTS)
	@if [ -z "$(PYTHON)" ]; then exit 1; fi
	@if ! { $(VPY_WORKS); }; then \
	  echo "creating $(VENV) with $(PYTHON)"; rm -rf $(VENV); $(PYTHON) -m venv $(VENV) || exit 1; \
	fi
	$(VPY) -m pip install --quiet --upgrade pip
	$(VPY) -m pip install --quiet -c $(CONSTRAINTS) -e '.[test]'
	@touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(MPIRUN) $(VENV)/bin/fe-frog run --out $(OUT)

test: $(STAMP) lint test-serial test-mpi

lint: $(STAMP)
	$(VENV)/bin/ruff check fe_frog tests demos benchmarks meshes tools

# the fast tier on WORKERS pytest-xdist processes (WORKERS=0: one process, no xdist);
# --dist loadfile keeps a file on one worker, so a module fixture is computed once
test-serial: $(STAMP)
	$(VPY) -m pytest $(XDIST) -m "not slow" tests

# only the tests whose behaviour depends on the communicator (marked mpi); every other
# test runs once, serially, in test-serial
test-mpi: $(STAMP)
	$(PYTEST_MPI) -m "mpi and not slow and not serial" tests

test-all: $(STAMP) lint
	$(VPY) -m pytest tests
	$(PYTEST_MPI) -m "mpi and not serial" tests

bench: $(STAMP)
	$(VPY) benchmarks/run_all.py $(if $(QUICK),--quick,)

# docs/verification.md from the convergence studies and regression comparisons
verify: $(STAMP)
	$(VPY) tools/verify.py

# the gallery: the paper's Figs. 3-8 and what it lacks, into docs/img (docs/gallery.md)
figures: $(STAMP)
	$(VPY) tools/figures.py

clean:
	rm -rf results .pytest_cache build *.egg-info
distclean: clean
	rm -rf $(VENV)
