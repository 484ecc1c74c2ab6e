"""The DOLFINx discretisation of the 1-D problem: mesh, heat forms, elasticity forms.

:mod:`~fe_frog.fem._dolfinx` is the one door to DOLFINx (it imports ``dolfinx_solver``
first, as the wheel requires); :mod:`~fe_frog.fem.mesh`, :mod:`~fe_frog.fem.heat` (eqs. 13,
15, 17), :mod:`~fe_frog.fem.elasticity` (eqs. 2, 8; the wall reaction of eq. 9) and
:mod:`~fe_frog.fem.linalg` (KSP set-up) build on it. The 2-D and 3-D plates reuse them.
"""
