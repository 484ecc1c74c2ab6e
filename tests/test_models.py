"""The model hierarchy: lumped, modal and FE behind one Thermal interface.

Reference values come from the paper (eqs. (27), (28), (30), (31)), from exact
identities of the discretizations (stated per test), or from converged runs made in
the test itself. Convergence tests assert rates.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

from mpi4py import MPI

import numpy as np
import pytest
from conftest import ROOT

from fe_frog.config.scene import Scene
from fe_frog.engine.coupler import Coupler
from fe_frog.models import make_coupler
from fe_frog.models.base import phi1, phi2
from fe_frog.models.lumped import LumpedThermal
from fe_frog.models.modal import ModalThermal, robin_roots

SELF = MPI.COMM_SELF
SERIES = [("outputs", ["series"]), ("plots", False), ("checkpoint", False)]


def _history(model) -> np.ndarray:
    """(tau, p, theta_wall, zdot) at every accepted step."""
    out = [(model.tau, model.now.p, 0.5 * model.now.wall, model.now.zd)]
    for info in model.evolve():
        out.append((info.tau, info.p, info.theta_wall, info.zdot))
    return np.array(out)


def _scene(**kw) -> Scene:
    base = dict(SERIES)
    base.update(kw)
    return Scene.from_dict(base)


# ---------------------------------------------------------------- eigenvalues, eq. (28)
@pytest.mark.parametrize("Bi", [0.0, 0.1, 5.0, 20.0])
def test_robin_roots_solve_eq28(Bi):
    mu = robin_roots(Bi, 200)
    k = np.arange(200) * math.pi
    assert np.all((mu >= k) & (mu <= k + 0.5 * math.pi))  # one root per branch of tan
    # μ sin μ − Bi cos μ = 0 (eq. 28 without the poles of tan)
    assert np.max(np.abs(mu * np.sin(mu) - Bi * np.cos(mu)) / (1.0 + mu)) < 1e-12
    if Bi > 0:
        # μ_m − (m−1)π = arctan(Bi/μ_m) → Bi/((m−1)π) for large m (the remark after eq. 28)
        tail = (mu[100:] - k[100:]) * k[100:] / Bi
        assert np.allclose(tail, 1.0, rtol=1e-2)


def test_modal_coefficients_are_the_greens_function_27():
    """The modal step response is eq. (27): p-coefficients 2Bi/(μ²[Bi(Bi+1)+μ²]) etc."""
    Bi = 5.0
    th = ModalThermal(SELF, _scene(model="modal", Bi=Bi), modes=64, static_correction=False)
    mu = th.mu
    c_p = 2 * Bi / (mu**2 * (Bi * (Bi + 1) + mu**2))  # eq. (27), G_p
    c_w = 2 * mu**2 / (mu**2 * (Bi * (Bi + 1) + mu**2))  # eq. (27), G_θ(1, τ)
    # sin μ_m ≈ Bi/μ_m is small and carries the absolute error ulp(μ_m) of the root:
    # relative precision ~ 1e-16 μ_m² / Bi ≈ 1e-12 at m = 64
    rtol = 1e-15 * mu[-1] ** 2 / Bi
    np.testing.assert_allclose(th.beta * th.s / th.lam, c_p, rtol=rtol)
    np.testing.assert_allclose(th.beta * (0.5 * th.w) / th.lam, c_w, rtol=rtol)
    # eq. (30): G_p(∞) = 1/Bi; the static correction is exactly the missing tail
    full = ModalThermal(SELF, _scene(model="modal", Bi=Bi), modes=64)
    assert math.isclose(np.sum(c_p) + full.R_p, 1.0 / Bi, rel_tol=1e-12)


def test_greens_function_short_time_31():
    """eq. (31): G_θ(1, τ) ≈ 2√(τ/π) for τ → 0 (next term −Bi τ, semi-infinite solid)."""
    Bi, tau = 5.0, 1e-6
    th = ModalThermal(SELF, _scene(model="modal", Bi=Bi), modes=4096, static_correction=False)
    G = 1 / Bi - np.sum(th.beta * 0.5 * th.w / th.lam * np.exp(-th.lam * tau))
    lead = 2 * math.sqrt(tau / math.pi)
    # the remainder is the next term of the expansion, −Bi τ, to within 10 %
    assert (G - lead) / (-Bi * tau) == pytest.approx(1.0, rel=0.1)


def test_phi_functions_small_and_large_arguments():
    z = np.array([0.0, -1e-12, -1e-5, -1e-3, -0.5, -30.0])

    # φ1 = Σ z^k/(k+1)!, φ2 = Σ z^k/(k+2)!: compare with the series summed in exact
    # arithmetic's stead by many terms at small |z|, with the closed form at large |z|
    def series(x, shift):
        return sum(x**k / math.factorial(k + shift) for k in range(30))

    for x, f1, f2 in zip(z, phi1(z), phi2(z), strict=True):
        if abs(x) < 1.0:
            assert f1 == pytest.approx(series(x, 1), rel=1e-14)
            assert f2 == pytest.approx(series(x, 2), rel=1e-13)
        else:
            assert f1 == pytest.approx((math.exp(x) - 1) / x, rel=1e-14)
            assert f2 == pytest.approx((math.exp(x) - 1 - x) / x**2, rel=1e-14)


# ---------------------------------------------------------------- convergence in M
def test_modal_converges_to_fe_at_the_predicted_rates():
    """Modal → FE (P2, fine): p like M^-5 and θ(±1) like M^-3 with the static correction,
    M^-3 and M^-1 without (the flux is a Dirac at the walls; see fe_frog.models.modal)."""
    base = dict(tau_end=2.0, output_dtau=2.0, scheme="sdirk2", dt=2e-3)
    ref = _history(make_coupler(SELF, _scene(model="fe", degree=2, cells=128, **base)))
    late = ref[:, 0] >= 0.5  # after the initial Robin jump
    Ms = np.array([4, 6, 8, 12, 16])
    rates = {}
    for corr in (True, False):
        ep, ew = [], []
        for M in Ms:
            sc = _scene(model="modal", modes=int(M), **base)
            h = _history(Coupler(SELF, sc, ModalThermal(SELF, sc, static_correction=corr)))
            assert np.allclose(h[:, 0], ref[:, 0])
            ep.append(np.max(np.abs(h[late, 1] - ref[late, 1])))
            ew.append(np.max(np.abs(h[late, 2] - ref[late, 2])))
        rates[corr] = (np.polyfit(np.log(Ms), np.log(ep), 1)[0],
                       np.polyfit(np.log(Ms), np.log(ew), 1)[0])  # fmt: skip
    assert rates[True][0] < -4.5  # p, corrected: ~ -5
    assert -3.5 < rates[True][1] < -2.5  # wall, corrected: ~ -3
    assert -3.5 < rates[False][0] < -2.5  # p, plain truncation: ~ -3
    assert -1.4 < rates[False][1] < -0.7  # wall, plain truncation: ~ -1


def test_modal_theta0_projection_converges():
    """p(0) = ½ ∫ θ0 for a formula θ0; the odd part of θ0 does not enter p."""
    errs = []
    Ms = [4, 8, 16, 32]
    for M in Ms:
        th = ModalThermal(SELF, _scene(model="modal", theta0="1 + x**2 + 3*x", modes=M))
        v = th.vector()
        th.set_initial(v)
        errs.append(abs(th.pressure(v) - 4.0 / 3.0))  # ½ ∫ (1 + x² + 3x) dx = 4/3
    slope = np.polyfit(np.log(Ms), np.log(errs), 1)[0]
    assert slope < -2.5  # coefficients of a smooth even θ0 decay like μ^-2: p error ~ M^-3


# ---------------------------------------------------------------- lumped
def test_lumped_is_exact_in_p_at_zero_biot():
    """At Bi = 0, d/dτ ∫θ = 2q exactly, and the lumped-mass FE keeps it exactly too:
    the lumped model and the FE model give the same p history to round-off."""
    kw = dict(Bi=0.0, theta0=1.0, tau_end=0.3, output_dtau=0.3, dt=1e-3, scheme="bdf2")
    lu = _history(make_coupler(SELF, _scene(model="lumped", **kw)))
    fe = _history(make_coupler(SELF, _scene(model="fe", cells=16, **kw)))
    assert lu.shape == fe.shape
    assert np.max(np.abs(lu[:, 1] - fe[:, 1])) < 1e-10 * np.max(np.abs(fe[:, 1]))
    assert fe[-1, 1] > 1.05 * fe[0, 1]  # friction heated the plate: the test is not vacuous


def test_lumped_is_the_one_mode_limit_of_small_biot():
    """The lumped model's decay rate Bi is μ_1² to first order in Bi (eq. 28: μ² ≈ Bi)."""
    for Bi in (1e-3, 1e-2):
        lu = LumpedThermal(SELF, _scene(model="lumped", Bi=Bi))
        mu1 = robin_roots(Bi, 1)[0]
        assert lu.lam[0] == pytest.approx(mu1**2, rel=Bi)  # μ1² = Bi (1 − Bi/3 + ...)


# ---------------------------------------------------------------- exponential schemes
def test_etd1_is_exact_for_a_constant_flux():
    """zdot_drive = 0 makes q = Bi h_T = Bi for τ > 0: etd1 reproduces the exact M-mode
    solution at any step size; bdf2 at the same step does not."""
    M, Bi, dt = 8, 5.0, 0.25
    kw = dict(model="modal", modes=M, Bi=Bi, drive="velocity", zdot_drive=0.0,
              tau_end=2.0, output_dtau=2.0, dt=dt)  # fmt: skip
    h = _history(make_coupler(SELF, _scene(scheme="etd1", **kw)))
    th = ModalThermal(SELF, _scene(**kw))
    tau = h[:, 0]
    exact = Bi * (th.R_p + np.sum(th.beta * th.s / th.lam * (1 - np.exp(-np.outer(tau, th.lam))),
                                  axis=1))  # fmt: skip
    exact[0] = 0.0
    assert np.max(np.abs(h[:, 1] - exact)) < 1e-13
    b = _history(make_coupler(SELF, _scene(scheme="bdf2", **kw)))
    assert np.max(np.abs(b[:, 1] - exact)) > 1e-3


@pytest.mark.parametrize("scheme,order", [("etd1", 1), ("etd2", 2), ("sdirk2", 2)])
def test_time_order_velocity_drive(scheme, order):
    """With a prescribed velocity the flux g = γ F ż p is smooth; the measured orders."""
    kw = dict(model="modal", modes=8, drive="velocity", zdot_drive="20*(1 + sin(tau))",
              tau_end=2.0, output_dtau=2.0)  # fmt: skip
    ref = _history(make_coupler(SELF, _scene(scheme="sdirk2", dt=2e-4, **kw)))
    dts = np.array([0.1, 0.05, 0.025, 0.0125])
    errs = []
    for dt in dts:
        h = _history(make_coupler(SELF, _scene(scheme=scheme, dt=float(dt), **kw)))
        errs.append(abs(h[-1, 1] - ref[-1, 1]))
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert slope == pytest.approx(order, abs=0.3)


@pytest.mark.parametrize("scheme,order", [("etd1", 1), ("etd2", 2)])
def test_etd_force_driven_through_slip_and_stick(scheme, order):
    """Force drive from rest through the first slip and stick (stiff regularized friction,
    L-stable body): the order in the max norm of p over the history."""
    kw = dict(model="modal", modes=8, tau_end=3.0, output_dtau=3.0)
    ref = _history(make_coupler(SELF, _scene(scheme="sdirk2", dt=2.5e-4, **kw)))
    t = np.linspace(0.0, 3.0, 301)
    p_ref = np.interp(t, ref[:, 0], ref[:, 1])
    dts = np.array([0.04, 0.02, 0.01, 0.005])
    errs = []
    for dt in dts:
        h = _history(make_coupler(SELF, _scene(scheme=scheme, dt=float(dt), **kw)))
        errs.append(np.max(np.abs(np.interp(t, h[:, 0], h[:, 1]) - p_ref)))
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert slope == pytest.approx(order, abs=0.25)


# ---------------------------------------------------------------- both friction modes, drives
@pytest.mark.parametrize(
    "extra",
    [
        {},
        {"friction": "set-valued"},
        {"drive": "velocity", "zdot_drive": "30*(1 - cos(tau))"},
        {"scheme": "sdirk2", "adaptive": True, "rtol": 1e-5, "dt_max": 0.05},
    ],
    ids=["regularized", "set-valued", "velocity-drive", "adaptive"],
)
def test_modal_agrees_with_fe_in_every_mode(extra):
    """Every mode of the coupler works on the modal backend: modal (M = 16) is closer to
    fine FE (P2, 64 cells) than coarse FE (P1, 8 cells) is, in p and θ(±1)."""
    kw = dict(tau_end=6.0, output_dtau=0.5, dt=2e-3, scheme="bdf2")
    kw.update(extra)
    if extra.get("adaptive"):
        kw["dt"] = 1e-3

    def run(**m):
        model = make_coupler(SELF, _scene(**kw, **m))
        h = _history(model)
        return h, model

    fine, m_fine = run(model="fe", degree=2, cells=64)
    coarse, _ = run(model="fe", cells=8)
    modal, m_modal = run(model="modal", modes=16)
    if extra.get("friction") == "set-valued":
        assert m_modal.counters.events > 0 and m_fine.counters.events > 0

    def err(h):  # p and wall on a common time grid
        t = np.linspace(0.5, kw["tau_end"], 400)
        return max(np.max(np.abs(np.interp(t, h[:, 0], h[:, c]) - np.interp(t, fine[:, 0],
                   fine[:, c]))) for c in (1, 2))  # fmt: skip

    assert err(modal) < 0.5 * err(coarse)


def test_reduced_models_skip_fields_and_fe_refuses_etd():
    d = make_coupler(SELF, _scene(model="modal", outputs=["series", "fields"])).describe()
    assert any("fields" in s for s in d["skipped"])
    with pytest.raises(Exception, match="needs model"):
        _scene(model="fe", scheme="etd2")


# ---------------------------------------------------------------- FE: model only what is needed
def test_eq9_equals_reaction_pressure():
    """The wall reaction equals ½∫θ_h (eq. 9) to solver precision on any mesh, so the FE
    model may skip the elasticity solve when only series are written."""
    kw = dict(tau_end=3.0, output_dtau=0.5, dt=5e-3, cells=12, degree=2, model="fe")
    a = make_coupler(SELF, _scene(pressure="reaction", **kw))
    b = make_coupler(SELF, _scene(pressure="eq9", **kw))
    assert a.pressure_mode == "reaction" and b.pressure_mode == "eq9"
    ha, hb = _history(a), _history(b)
    assert np.max(np.abs(ha[:, 1] - hb[:, 1])) < 1e-11 * np.max(ha[:, 1])
    assert b.elasticity is None  # never built
    d = b.describe()
    assert any("elasticity" in s for s in d["skipped"])
    assert any("fields" in s for s in d["skipped"])


def test_auto_pressure_follows_outputs():
    series = make_coupler(SELF, _scene(model="fe", cells=8))
    fields = make_coupler(SELF, Scene.default([("model", "fe"), ("cells", 8)]))
    assert series.pressure_mode == "eq9"
    assert fields.pressure_mode == "reaction"


# ---------------------------------------------------------------- MPI and processes
@pytest.mark.mpi
def test_reduced_model_is_redundant_on_every_rank(comm):
    """On several ranks every rank computes the same history (COMM_SELF semantics)."""
    m = make_coupler(comm, _scene(model="modal", modes=8, tau_end=2.0, dt=1e-2))
    h = _history(m)
    allh = comm.allgather(h)
    for other in allh:
        assert np.array_equal(other, h)


@pytest.mark.mpi
def test_reduced_checkpoint_restart_is_bit_identical(comm, shared_tmp):
    from fe_frog.run import run_scene

    kw = dict(model="modal", modes=6, dt=0.01, output_dtau=0.5, plots=False, checkpoint=True,
              outputs=["series"], series_dtau=0.0, scheme="bdf2")  # fmt: skip
    full = run_scene(comm, Scene.from_dict({**kw, "tau_end": 2.0}), shared_tmp / "full",
                     progress=False)  # fmt: skip
    run_scene(comm, Scene.from_dict({**kw, "tau_end": 1.0}), shared_tmp / "a", progress=False)
    rest = run_scene(comm, Scene.from_dict({**kw, "tau_end": 2.0}), shared_tmp / "b",
                     restart=shared_tmp / "a" / "checkpoint.npz", progress=False)  # fmt: skip
    assert rest["status"] == full["status"] == "completed"
    assert rest["final_state"] == full["final_state"]
    assert full["model"]["name"] == "modal"


@pytest.mark.serial
@pytest.mark.parametrize("model", ["modal", "lumped"])
def test_reduced_run_imports_no_dolfinx(tmp_path, model):
    code = (
        "import sys\n"
        "from fe_frog.cli import main\n"
        f"rc = main(['run', '--out', {str(tmp_path)!r}, '--no-progress', '--set', "
        f"'model=\"{model}\"', '--set', 'tau_end=2.0', '--set', 'plots=false'])\n"
        "bad = [m for m in ('dolfinx', 'petsc4py', 'ufl', 'basix', 'ffcx') if m in sys.modules]\n"
        "print('LOADED', bad)\n"
        "sys.exit(rc or (1 if bad else 0))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["model"]["name"] == model
    assert s["provenance"]["dolfinx"] is None
    assert s["files"]["fields"] is None


@pytest.mark.slow
@pytest.mark.serial
def test_benchmark_quick_mode(tmp_path):
    """Smoke test of benchmarks/accuracy_vs_cost.py --quick (`make test-all`: 40-65 s).

    The slowest test of the fast tier by five times; the FE/modal agreement it checks is
    held in the fast tier by test_modal_converges_to_fe_at_the_predicted_rates and
    test_modal_agrees_with_fe_in_every_mode.
    """
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "accuracy_vs_cost.py"), "--quick",
         "--out", str(tmp_path)],
        capture_output=True, text=True, cwd=ROOT, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    for name in ("accuracy_vs_cost.md", "accuracy_vs_cost.csv", "pareto.png"):
        assert (tmp_path / name).stat().st_size > 0
    rep = json.loads((tmp_path / "accuracy_vs_cost.json").read_text())
    ref = rep["references"]["case4"]
    # the FE reference and the modal cross-check are two independent discretizations
    assert all(c["err"]["max"] < 1e-4 for c in ref["checks"])
    assert rep["whole_process"] and rep["tau_scaling"]
