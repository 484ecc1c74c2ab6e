"""Many runs: parameter sweeps, continuation, bifurcation diagrams and verification.

:mod:`~fe_frog.studies.sweep` -- sweeps over scene keys (spec, schedule, runner, table);
:mod:`~fe_frog.studies.continuation` -- a sweep walked point to point from the previous
state; :mod:`~fe_frog.studies.bifurcation` -- bifurcation diagrams; and
:mod:`~fe_frog.studies.verification` -- convergence studies against the closed forms.

Until 0.1 ``fe_frog.studies`` was the verification module: its names are still found
here (with a DeprecationWarning), resolved from :mod:`~fe_frog.studies.verification` on
first use.
"""

from fe_frog._moved import forwarder as _forwarder

__getattr__ = _forwarder(__name__, "fe_frog.studies.verification")
