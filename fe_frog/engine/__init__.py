"""The staggered coupler that orders the physics, and what it needs around it.

:mod:`~fe_frog.engine.coupler` -- the time loop (heat, then elasticity and the wall
reaction, then the body; adaptivity, the guards), built from :mod:`~fe_frog.engine.stages`
(the coupled stage solves) and :mod:`~fe_frog.engine.events` (stick/slip, contact loss and
closure, located inside the step); :mod:`~fe_frog.engine.state` -- the data it carries
(State, StepInfo, Counters); :mod:`~fe_frog.engine.thermal` -- the interface a model
implements; :mod:`~fe_frog.engine.timestepping` -- the
schemes and the step controller; :mod:`~fe_frog.engine.checkpoint` -- restart files;
:mod:`~fe_frog.engine.parallel` -- the MPI helpers. The engine talks to a model only
through the ``Thermal`` interface, so it imports no DOLFINx.
"""

DOLFINX_FREE = True
