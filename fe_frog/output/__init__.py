"""Series, fields and figures: everything a run writes.

:mod:`~fe_frog.output.series` -- the time series, CSV and JSON, atomic writes, and
:func:`~fe_frog.output.series.load_run` to read a run back; :mod:`~fe_frog.output.fields`
-- the XDMF field writer (DOLFINx); :mod:`~fe_frog.output.plotting` -- the figures, through
:class:`matplotlib.figure.Figure` with no global backend.

Until 0.1 ``fe_frog.output`` was the field-writer module: its names are still found here
(with a DeprecationWarning) and resolved from :mod:`~fe_frog.output.fields` on first use,
so importing this package imports no DOLFINx.
"""

import importlib as _importlib
import warnings as _warnings


def __getattr__(name):
    if name.startswith("__"):
        raise AttributeError(name)
    fields = _importlib.import_module("fe_frog.output.fields")
    if not hasattr(fields, name):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    _warnings.warn(
        f"fe_frog.output.{name} moved to fe_frog.output.fields.{name}",
        DeprecationWarning,
        stacklevel=2,
    )
    return getattr(fields, name)
