"""fe_frog: a FEniCSx code for the thermo-mechanical frog-slider (Awrejcewicz & Pyr'yev).

The package is laid out by concern, lowest layer first (docs/architecture.md):

- :mod:`fe_frog.core` -- the parameter set, the safe expression language, input files;
- :mod:`fe_frog.cloop` -- the compiled time loop: its shared layout table, C sources, build;
- :mod:`fe_frog.physics` -- friction f(v), the rigid body (eq. 14), the wall exchange;
- :mod:`fe_frog.fem` -- the DOLFINx forms and meshes of the 1-D heat and elasticity problems;
- :mod:`fe_frog.config` -- scenes, built-in scenes and what each engine can run;
- :mod:`fe_frog.output` -- series, fields, figures;
- :mod:`fe_frog.engine` -- the staggered coupler, time stepping, checkpoints, MPI helpers;
- :mod:`fe_frog.models` -- lumped, modal, FE, compiled, 2-D and 3-D plate models;
- :mod:`fe_frog.analysis` -- stability, shooting, diagnostics, the planner, error estimates;
- :mod:`fe_frog.run` -- one run, scene to files; :mod:`fe_frog.studies` -- many runs;
- :mod:`fe_frog.cli` -- the ``fe-frog`` command.

Importing :mod:`fe_frog` imports nothing heavy. The packages marked DOLFINx-free (their
``DOLFINX_FREE = True``) never import DOLFINx themselves; the finite-element parts import
it through :mod:`fe_frog.fem._dolfinx`, which loads ``dolfinx_solver`` first, as the wheel
requires. The old flat module names (``fe_frog.scene``, ``fe_frog.io``, ...) still import,
with a DeprecationWarning (:mod:`fe_frog._moved`).
"""

from fe_frog import _moved

__version__ = "0.1.0"
__all__ = ["__version__"]

_moved.install()
