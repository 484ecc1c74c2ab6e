"""The default scene end to end through `fe-frog run`, outputs checked for content.

The default scene asks for an accuracy (model = "auto"); the planner's choice is read
from the summary, so these checks hold for whatever discretization it picks.
"""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from conftest import run_cli

from fe_frog.analysis.diagnostics import diagnose
from fe_frog.core.parameters import Parameters
from fe_frog.output.series import SERIES_COLUMNS, load_run, xdmf_times

pytestmark = pytest.mark.serial


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("default")
    res = run_cli("run", "--out", str(out), "--no-progress")
    assert res.returncode == 0, res.stderr
    return out, res


def test_cli_prints_regime_and_period(default_run):
    _, res = default_run
    assert "completed: regime stick-slip, period" in res.stdout


def test_timeseries_csv(default_run):
    out, _ = default_run
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header == [name for name, _ in SERIES_COLUMNS]
    run = load_run(out)
    s = run.series
    tau = s["tau"]
    assert tau[0] == 0.0 and tau[-1] == pytest.approx(40.0, abs=1e-12)
    assert np.all(np.diff(tau) > 0)
    assert np.all(np.isfinite(np.column_stack(list(s.values()))))
    assert s["p"].min() >= 0.0 and s["theta_wall"].min() >= 0.0
    # SI columns are the non-dimensional ones times the scales (10)
    p = Parameters.resolve()
    assert np.allclose(s["t [s]"], tau * p.t_star)
    assert np.allclose(s["P [Pa]"], s["p"] * p.P_star)
    assert np.allclose(s["V [m/s]"], s["zdot"] * p.v_star)
    assert np.allclose(s["T_wall [K]"], s["theta_wall"] * p.T0)
    # eq. (14) bookkeeping: friction term = eps1 F p, drive = eps1 m0 h_F
    assert np.allclose(s["friction_force"], 800.0 * s["F"] * s["p"])
    assert np.allclose(s["applied_force"][1:], 800.0 * 0.14)
    # m zddot = F* h_F - 2 f P in SI, from the columns themselves
    assert np.allclose(s["applied_stress [Pa]"][1:], 2 * p.P_star * 0.14)
    # the discrete energy balance closes (scheme-consistent quadrature)
    assert np.abs(s["energy_residual"]).max() < 1e-10


def test_summary(default_run):
    out, _ = default_run
    sm = json.loads((out / "summary.json").read_text())
    assert sm["schema_version"] == 1 and sm["status"] == "completed"
    prov = sm["provenance"]
    for k in ("fe_frog", "dolfinx", "petsc", "git_commit", "mpi_size"):
        assert k in prov
    assert prov["dolfinx"].startswith("0.11")
    assert sm["groups"]["eps1"] == 800.0 and sm["groups"]["Bi"] == 5.0
    assert sm["scales"]["t_star"] == pytest.approx(16.949, rel=1e-4)
    assert sm["scale_units"]["P_star"] == "Pa" and sm["si_units"]["m"] == "kg/m^2"
    assert sm["model"]["pressure"] == "reaction"
    # the regime and period agree with an independent diagnosis of the CSV
    run = load_run(out)
    s = run.series
    d = diagnose(s["tau"], s["zdot"], s["p"], s["theta_wall"])
    assert sm["diagnostics"]["regime"] == d["regime"] == "stick-slip"
    assert sm["diagnostics"]["period"] == pytest.approx(d["period"], rel=2e-3)
    assert sm["diagnostics"]["period_s"] == pytest.approx(d["period"] * 16.949, rel=2e-3)
    n = len(sm["diagnostics"]["stick_durations"])
    assert n >= 2 and all(x > 0 for x in sm["diagnostics"]["stick_durations"])
    assert sm["final_state"]["tau"] == pytest.approx(40.0)
    assert sm["timing"]["wall_s"] > sm["timing"]["solve_s"] > 0
    sc = sm["scene"]
    assert sm["planner"]["choice"]["model"] == sc["model"]["model"] == "fe"  # for the fields
    assert sm["stepping"]["steps"] == round(40.0 / sc["time"]["dt"])
    assert sm["error_estimate"]["period"]["relative"] < 1e-3  # the accuracy asked for


def test_fields_xdmf(default_run):
    out, _ = default_run
    times = xdmf_times(out / "fields.xdmf")
    assert times == pytest.approx(np.arange(0.0, 40.0 + 1e-9, 0.5).tolist())
    with h5py.File(out / "fields.h5") as f:
        assert set(f["Function"]) >= {"theta", "T_K", "u", "U_m", "sigma_xx", "sigma_xx_Pa"}
        x = f["Mesh/mesh/geometry"][:, 0]
        assert x.min() == -1.0 and x.max() == 1.0
    run = load_run(out)
    t, x, th = run.fields("theta")
    # fields agree with the time series: theta(±1) at output times
    s = run.series
    for i in (10, 40, 80):
        k = int(np.argmin(np.abs(s["tau"] - t[i])))
        assert 0.5 * (th[i, 0] + th[i, -1]) == pytest.approx(s["theta_wall"][k], rel=1e-10)


def test_sigma_is_uniform_on_the_paper_scene(tmp_path):
    """σ_xx = u_x − θ is uniform and equal to −p on P1 cells (reaction theory, eq. (9)).

    The built-in scene ``paper`` (64 P1 cells); on P2 cells the per-cell value is taken at
    the midpoint, where u_x − θ is not uniform, so the default scene's P2 fields are not
    checked this way.
    """
    res = run_cli("run", "paper", "--set", "tau_end=5", "--set", "plots=false",
                  "--out", str(tmp_path), "--no-progress")  # fmt: skip
    assert res.returncode == 0, res.stderr
    run = load_run(tmp_path)
    t, _, sig = run.fields("sigma_xx")
    s = run.series
    k = int(np.argmin(np.abs(s["tau"] - t[8])))
    assert np.allclose(sig[8], -s["p"][k], rtol=1e-9)


def test_pngs(default_run):
    out, _ = default_run
    for name in ("timeseries.png", "phase.png", "fields.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_checkpoint_written(default_run):
    out, _ = default_run
    from fe_frog.engine.checkpoint import read_checkpoint

    meta = read_checkpoint(out / "checkpoint.npz")
    disc = json.loads((out / "summary.json").read_text())["scene"]["discretization"]
    assert meta["tau"] == pytest.approx(40.0)
    assert meta["_theta"].size == disc["cells"] * disc["degree"] + 1
