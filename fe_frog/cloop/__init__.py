"""The compiled time loop of the reduced and banded models, as a build artefact.

:mod:`~fe_frog.cloop.layout` is the one table of what C and Python share (array layouts,
status codes, tolerances); :mod:`~fe_frog.cloop.build` builds ``loop.c`` +
``loop_banded.c`` into ``fe_frog.cloop._loop`` at install time (cffi, from ``setup.py``) or
on first use, and loads it collectively; :mod:`~fe_frog.cloop.loadcode` compiles load
formulas to the loop's stack bytecode. The Python side of the engine is
:mod:`fe_frog.models.compiled`.
"""

DOLFINX_FREE = True
