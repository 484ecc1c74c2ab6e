"""The compiled loop against the Python coupler on random scenes of a bounded domain.

test_compiled.py checks chosen scenes; this draws them, seeded, from the domain a
parameter study of the reduced models covers, and runs each on both engines:

=============  ==============================================
model          ``modal`` (70 %) with 1..32 modes, or ``lumped``
scheme         ``be`` or ``sdirk2``, fixed steps
ε1             10^U(2, 3.5)  (100 .. 3162)
Bi             U(0, 10)
m0             U(0.06, 0.2)
dt             10^U(-2.5, -0.5)  (0.0032 .. 0.32)
run            τ = 0 .. 8, milestones every 0.5; the rest as the default scene
=============  ==============================================

Asserted, per scene: the same status, the same step times and milestones exactly, and
the outputs (z, ż, p, θ_wall, F, friction force; the energy residual absolutely) to
:data:`MODAL_RTOL` relative to each column's size (modal), bit for bit (lumped, one mode:
the same operations in the same order, and the final θ too).

Measured before this test was written, on 2060 scenes of this domain drawn as below
(seed 1: 60 scenes, seeds 2-6: 400 each; commit 9bcc048): the modal model agrees to at
most 5.7e-12, the lumped model bit for bit. Only the order of the dot products over the
modes differs; the largest differences are in F and the friction force (seed 5: 18 modes,
sdirk2, ε1 = 543, Bi = 6.54, m0 = 0.097, dt = 0.0128), where the regularized law's slope
2F0/ε0 ~ 10³ amplifies the round-off in ż. 99 % of the scenes agree to better than
1e-12 (test_compiled.py's chosen scenes: ≤ 4e-12). MODAL_RTOL = 1e-11 is that worst case
with a margin of 1.75.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest

from fe_frog.coupler import RunStopped
from fe_frog.models import make_coupler
from fe_frog.models.compiled import CompiledCoupler
from fe_frog.scene import Scene

COLUMNS = ("tau", "z", "zdot", "p", "theta_wall", "F", "friction_force", "energy_residual")
MODAL_RTOL = 1e-11  #: the agreement asserted for the modal model (measured: 5.7e-12)
SCENES_PER_SEED = 20  #: ≈ 1 s per seed


def draw(rng: np.random.Generator) -> dict:
    """One scene of the domain of the module docstring."""
    lumped = rng.random() < 0.3
    return {
        "model": "lumped" if lumped else "modal",
        "modes": int(rng.integers(1, 33)),
        "scheme": str(rng.choice(["be", "sdirk2"])),
        "eps1": float(10 ** rng.uniform(2.0, 3.5)),
        "Bi": float(rng.uniform(0.0, 10.0)),
        "m0": float(rng.uniform(0.06, 0.2)),
        "dt": float(10 ** rng.uniform(-2.5, -0.5)),
        "tau_end": 8.0, "output_dtau": 0.5,
        "outputs": ["series"], "plots": False, "checkpoint": False,
    }  # fmt: skip


def run(engine: str, kw: dict):
    """(rows of every accepted step, milestones, status, the coupler) on one engine."""
    model = make_coupler(MPI.COMM_SELF, Scene.from_dict({**kw, "engine": engine}))
    assert isinstance(model, CompiledCoupler) == (engine == "compiled")
    rows, milestones, status = [], [], "completed"
    try:
        for info in model.evolve():
            rows.append([getattr(info, k) for k in COLUMNS])
            milestones.append(info.milestone)
    except RunStopped as exc:
        status = exc.status
    return np.array(rows, dtype=float).reshape(-1, len(COLUMNS)), milestones, status, model


def relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference relative to each column's size; the energy residual absolutely."""
    if a.size == 0:
        return 0.0
    scale = np.maximum(np.abs(a).max(axis=0), 1e-300)
    scale[COLUMNS.index("energy_residual")] = 1.0
    return float((np.abs(a - b).max(axis=0) / scale).max())


def compare(seed: int, n: int) -> list[str]:
    """The scenes of one seed on which the engines disagree beyond today's agreement."""
    rng = np.random.default_rng(seed)
    bad = []
    for _ in range(n):
        kw = draw(rng)
        a, ma, sa, pa = run("python", kw)
        b, mb, sb, pb = run("compiled", kw)
        if sa != sb or a.shape != b.shape or ma != mb or not np.array_equal(a[:, 0], b[:, 0]):
            bad.append(f"{kw}: {sa} after {a.shape[0]} steps, compiled {sb} after {b.shape[0]}")
            continue
        if kw["model"] == "lumped":
            same = np.array_equal(a, b) and np.array_equal(pa.now.theta, pb.now.theta)
            if not same:
                bad.append(f"{kw}: lumped not bit for bit ({relative_difference(a, b):.3g})")
        elif (rel := relative_difference(a, b)) > MODAL_RTOL:
            bad.append(f"{kw}: differs by {rel:.3g} > {MODAL_RTOL:g}")
    return bad


@pytest.mark.parametrize("seed", range(1, 7))
def test_the_compiled_loop_agrees_with_the_python_coupler_on_random_scenes(seed):
    assert compare(seed, SCENES_PER_SEED) == []


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(1, 7))
def test_the_compiled_loop_agrees_on_many_random_scenes(seed):
    assert compare(1000 + seed, 300) == []


def test_the_comparison_sees_a_difference_of_one_ulp():
    # the check itself: one rounding step in one output is caught, for either model
    rng = np.random.default_rng(0)
    a = rng.uniform(-1.0, 1.0, (50, len(COLUMNS)))
    b = a.copy()
    b[7, 3] = np.nextafter(b[7, 3], np.inf)
    assert relative_difference(a, b) > 0.0 and not np.array_equal(a, b)
    assert relative_difference(a, a) == 0.0
