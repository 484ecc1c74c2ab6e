"""What is computed about a model or a run, rather than by running it.

Stability of the stationary states (:mod:`~fe_frog.analysis.stability`), periodic orbits
and their Floquet multipliers (:mod:`~fe_frog.analysis.shooting`,
:mod:`~fe_frog.analysis.floquet`), diagnostics of a series (regime, period, energy),
the planner that picks model and step for a requested accuracy
(:mod:`~fe_frog.analysis.planner`), and the error estimate and validity warnings of a run.
"""

DOLFINX_FREE = True
