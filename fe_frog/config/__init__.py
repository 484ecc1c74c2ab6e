"""What a run is asked to do: scenes, the built-in scenes, what each engine can run.

:mod:`~fe_frog.config.spec` -- every scene key, its default and allowed range, and the TOML
value writer; :mod:`~fe_frog.config.scene` -- the :class:`~fe_frog.config.scene.Scene` (a
TOML file or a dict), validated key by key; ``scenes/`` -- the built-in scenes
(``default``, ``paper``, the paper's four cases); :mod:`~fe_frog.config.capabilities` --
the one table of which engine runs which scene, used by the scene, the model factory and
the planner.
"""

DOLFINX_FREE = True
