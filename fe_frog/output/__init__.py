"""Series, fields and figures: everything a run writes.

:mod:`~fe_frog.output.series` -- the time series, CSV and JSON, atomic writes, and
:func:`~fe_frog.output.series.load_run` to read a run back; :mod:`~fe_frog.output.fields`
-- the XDMF field writer (DOLFINx); :mod:`~fe_frog.output.plotting` -- the run's figures, drawn by
:mod:`~fe_frog.output.plotting_pil` on :mod:`~fe_frog.output.raster` (Pillow, the
default) or :mod:`~fe_frog.output.plotting_mpl` (Matplotlib, no global backend), as the
scene key ``output.plotter`` says.

Until 0.1 ``fe_frog.output`` was the field-writer module: its names are still found here
(with a DeprecationWarning) and resolved from :mod:`~fe_frog.output.fields` on first use,
so importing this package imports no DOLFINx.
"""

from fe_frog._moved import forwarder as _forwarder

__getattr__ = _forwarder(__name__, "fe_frog.output.fields")
