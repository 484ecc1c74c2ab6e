"""The 1-D finite-element model: DOLFINx forms, the PETSc stage solver, the banded path.

:mod:`~fe_frog.models.fe.problem` -- :class:`~fe_frog.models.fe.problem.FrogSlider1D`, the
FE model of eqs. (13)-(17) with the elastic reaction (eq. 9);
:mod:`~fe_frog.models.fe.petsc_backend` -- its implicit stage on assembled PETSc operators;
:mod:`~fe_frog.models.fe.banded` -- the same operators extracted once as banded matrices
for the compiled loop.
"""
