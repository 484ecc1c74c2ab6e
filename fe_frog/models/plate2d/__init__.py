"""The 2-D plate cross-section model (``model = "plate2d"``), see docs/plate2d.md.

Modules: :mod:`~fe_frog.models.plate2d.mesh` (gmsh and tensor meshes), :mod:`~.heat2d`,
:mod:`~.elasticity2d` (reactions, unilateral contact), :mod:`~.solvers`, :mod:`~.model`
(the coupler backend), :mod:`~.static` (given-θ contact), :mod:`~.writer` (XDMF, P(z)).
Nothing is imported here: importing the package does no DOLFINx work.
"""
