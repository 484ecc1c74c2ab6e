"""The staggered coupler that orders the physics, and what it needs around it.

:mod:`~fe_frog.engine.coupler` -- the time loop (heat, then elasticity and the wall
reaction, then the body; events, adaptivity); :mod:`~fe_frog.engine.timestepping` -- the
schemes and the step controller; :mod:`~fe_frog.engine.checkpoint` -- restart files;
:mod:`~fe_frog.engine.parallel` -- the MPI helpers. The engine talks to a model only
through the ``Thermal`` interface, so it imports no DOLFINx.
"""

DOLFINX_FREE = True
