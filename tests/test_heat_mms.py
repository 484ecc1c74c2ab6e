"""Heat solver rates by a manufactured solution, through the production coupler.

θ(x, τ) = exp(−μ²τ) cos(μx) solves eq. (13) with the Robin data of eq. (15)
q(τ) = θ_x(1) + Bi θ(1) = exp(−μ²τ)(Bi cos μ − μ sin μ). Velocity drive with ż = 0
switches the frictional flux off (g = γ F(0)·0·p = 0), and h_T = q/Bi carries the
data, so the runs exercise exactly the stage solves of a real run.
"""

from __future__ import annotations

import numpy as np
import pytest

from fe_frog._dolfinx import fem, ufl
from fe_frog.problem import FrogSlider1D
from fe_frog.scene import Scene

MU, BI, TAU_END = 2.0, 5.0, 0.4


def _scene(cells, degree, dt, scheme, mass="consistent"):
    q = f"exp(-{MU**2}*tau)*({BI}*cos({MU}) - {MU}*sin({MU}))/{BI}"
    return Scene.default(
        [
            ("Bi", BI),
            ("drive", "velocity"),
            ("zdot_drive", 0.0),
            ("h_T", q),
            ("theta0", f"cos({MU}*x)"),
            ("cells", cells),
            ("degree", degree),
            ("mass", mass),
            ("dt", dt),
            ("scheme", scheme),
            ("tau_end", TAU_END),
            ("output_dtau", TAU_END),
            ("outputs", ["series"]),
        ]
    )


def _l2_error(comm, cells, degree, dt, scheme, mass="consistent"):
    pb = FrogSlider1D(comm, _scene(cells, degree, dt, scheme, mass))
    for _ in pb.evolve():
        pass
    assert pb.tau == pytest.approx(TAU_END, abs=1e-12)
    th = pb.update_fields()["theta"]
    x = ufl.SpatialCoordinate(pb.msh)
    exact = ufl.exp(-(MU**2) * TAU_END) * ufl.cos(MU * x[0])
    err2 = fem.assemble_scalar(fem.form((th - exact) ** 2 * ufl.dx(degree=2 * degree + 4)))
    p_err = abs(pb.now.p - np.exp(-(MU**2) * TAU_END) * np.sin(MU) / MU)
    pb.destroy()
    return np.sqrt(comm.allreduce(err2)), p_err


def _slope(h, e):
    return np.polyfit(np.log(h), np.log(e), 1)[0]


@pytest.mark.parametrize(
    ("degree", "mass", "rate"),
    [(1, "consistent", 2.0), (2, "consistent", 3.0), (1, "lumped", 2.0), (2, "lumped", 3.0)],
)
def test_space_rate(comm, degree, mass, rate):
    """L2 error in h: k+1 for P_k (dt small enough that time error is negligible)."""
    cells = [4, 8, 16, 32]
    errs = [_l2_error(comm, n, degree, 2e-5 if degree == 2 else 1e-4, "sdirk2", mass)[0]
            for n in cells]  # fmt: skip
    assert _slope(1.0 / np.array(cells), errs) == pytest.approx(rate, abs=0.25)


@pytest.mark.parametrize(("scheme", "rate"), [("be", 1.0), ("bdf2", 2.0), ("sdirk2", 2.0)])
def test_time_rate(comm, scheme, rate):
    """Error in dt at a fixed fine P2 mesh: the scheme's order."""
    dts = [0.04, 0.02, 0.01, 0.005]
    errs = [_l2_error(comm, 64, 2, dt, scheme)[0] for dt in dts]
    assert _slope(np.array(dts), errs) == pytest.approx(rate, abs=0.15)
