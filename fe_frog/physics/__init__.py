"""The physical laws, free of any discretisation.

:mod:`~fe_frog.physics.friction` -- the Stribeck law f(v) (eq. 3) and its set-valued form;
:mod:`~fe_frog.physics.body` -- the rigid-body ODE (eq. 14) and its implicit stage;
:mod:`~fe_frog.physics.walls` -- the wall exchange (the Robin condition of eqs. 15/17),
contact and gap conductance, heat partition and conducting walls.
"""

DOLFINX_FREE = True
