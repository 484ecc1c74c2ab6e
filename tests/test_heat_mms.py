"""Heat solver rates by a manufactured solution, through the production coupler.

θ(x, τ) = exp(−μ²τ) cos(μx) with the Robin data of eq. (15); see
:func:`fe_frog.studies.verification.heat_mms_error`.
"""

from __future__ import annotations

import numpy as np
import pytest

from fe_frog.studies.verification import heat_mms_error, slope


@pytest.mark.parametrize(
    ("degree", "mass", "rate"),
    [
        (1, "consistent", 2.0),
        (2, "consistent", 3.0),
        # the default discretization also on a distributed mesh: the norms are allreduced
        pytest.param(1, "lumped", 2.0, marks=pytest.mark.mpi),
        (2, "lumped", 3.0),
    ],
)
def test_space_rate(comm, degree, mass, rate):
    """L2 error in h: k+1 for P_k (dt small enough that time error is negligible)."""
    cells = [4, 8, 16, 32]
    dt = 2e-5 if degree == 2 else 1e-4
    errs = [heat_mms_error(comm, n, degree, dt, "sdirk2", mass)[0] for n in cells]
    # measured: P1 1.98 (consistent) / 2.07 (lumped), P2 3.03 / 3.02
    assert slope(1.0 / np.array(cells), errs) == pytest.approx(rate, abs=0.25)


@pytest.mark.parametrize(("scheme", "rate"), [("be", 1.0), ("bdf2", 2.0), ("sdirk2", 2.0)])
def test_time_rate(comm, scheme, rate):
    """Error in dt at a fixed fine P2 mesh: the scheme's order (measured 0.98, 2.00, 2.00)."""
    dts = [0.04, 0.02, 0.01, 0.005]
    errs = [heat_mms_error(comm, 64, 2, dt, scheme)[0] for dt in dts]
    assert slope(dts, errs) == pytest.approx(rate, abs=0.15)
