"""Many runs: parameter sweeps, continuation, bifurcation diagrams and verification.

:mod:`~fe_frog.studies.sweep` -- sweeps over scene keys (spec, schedule, runner, table);
:mod:`~fe_frog.studies.continuation` -- a sweep walked point to point from the previous
state; :mod:`~fe_frog.studies.bifurcation` -- bifurcation diagrams; and
:mod:`~fe_frog.studies.verification` -- convergence studies against the closed forms.

Until 0.1 ``fe_frog.studies`` was the verification module: its names are still found
here (with a DeprecationWarning), resolved from :mod:`~fe_frog.studies.verification` on
first use.
"""

import importlib as _importlib
import warnings as _warnings


def __getattr__(name):
    if name.startswith("__"):
        raise AttributeError(name)
    verification = _importlib.import_module("fe_frog.studies.verification")
    if not hasattr(verification, name):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    _warnings.warn(
        f"fe_frog.studies.{name} moved to fe_frog.studies.verification.{name}",
        DeprecationWarning,
        stacklevel=2,
    )
    return getattr(verification, name)
