"""The lowest layer: the parameter set, the safe expression language and input files.

:mod:`~fe_frog.core.parameters` holds the paper's non-dimensional groups and
:class:`~fe_frog.core.parameters.ParameterError`; :mod:`~fe_frog.core.expressions` the load
formulas in τ and x; :mod:`~fe_frog.core.inputfiles` reads a user's files with one-line
errors. Standard library and NumPy only; imports nothing else of fe_frog.
"""

DOLFINX_FREE = True
