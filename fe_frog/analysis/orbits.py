"""Periodic orbits in one place: shooting and continuation.

Shooting is :mod:`~fe_frog.analysis.shooting`, the continuation of orbits in a parameter
:mod:`~fe_frog.analysis.arclength`.

This is the API the flat module ``fe_frog.shooting`` had before the package was laid out by
concern; the old name imports this module (``fe_frog/_moved.py``).
"""

from fe_frog.analysis.arclength import (
    Branch,
    BranchPoint,
    continue_orbits,
    locate_fold,
    stop_at_grazing,
    stop_at_stability_change,
)
from fe_frog.analysis.shooting import Orbit, ShootingError, ShootingProblem

__all__ = [
    "Branch",
    "BranchPoint",
    "Orbit",
    "ShootingError",
    "ShootingProblem",
    "continue_orbits",
    "locate_fold",
    "stop_at_grazing",
    "stop_at_stability_change",
]
