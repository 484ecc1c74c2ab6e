"""The 3-D plate model (``model = "plate3d"``), see docs/plate3d.md.

Modules: :mod:`~fe_frog.models.plate3d.mesh` (structured boxes and gmsh), :mod:`~.elasticity3d`
(3-D thermo-elasticity, wall reactions P(y, z), unilateral contact, the exact null space),
:mod:`~.model` (the coupler backend), :mod:`~.static` (given-θ contact), :mod:`~.writer`
(XDMF, the wall pressure map), :mod:`~.render` (fields_3d.png). Nothing is imported here.
"""
