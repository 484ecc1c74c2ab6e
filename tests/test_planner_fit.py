"""The planner's fits recover known laws from synthetic rows, and the shipped file fits them.

The rows are made here from chosen constants (err = C h^k, t = a + b n), so every
expected number comes from the law the rows were made with, not from a run.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fe_frog.analysis import planner_fit as pf
from fe_frog.analysis.planner import load_error_models


def test_fit_power_recovers_an_exact_power_law_and_its_envelope():
    x = np.array([0.125, 0.0625, 0.03125, 0.015625])
    k, C = pf.fit_power(x, 3.0 * x**2)
    assert k == pytest.approx(2.0, rel=1e-12) and C == pytest.approx(3.0, rel=1e-12)
    # scattered points: k is the least-squares slope, C puts the law above every point
    y = 3.0 * x**2 * np.array([1.0, 1.3, 0.9, 1.1])
    k, C = pf.fit_power(x, y)
    assert np.all(y <= C * x**k * (1 + 1e-12)) and np.any(np.isclose(y, C * x**k))
    assert k == pytest.approx(float(np.polyfit(np.log(x), np.log(y), 1)[0]))


def test_fit_power_leaves_out_round_off_and_needs_two_points():
    x = np.array([0.1, 0.05, 0.025])
    k, C = pf.fit_power(x, [1e-2, 2.5e-3, 1e-12])  # the last is round-off, not fitted
    assert k == pytest.approx(2.0) and C == pytest.approx(1.0)
    assert all(math.isnan(v) for v in pf.fit_power(x, [1e-2, math.nan, 0.0]))


def _row(study, model, scheme, dt, err, **kw):
    e = {q: err * (1 + i) for i, q in enumerate(pf.QUANTITIES)}
    return {"study": study, "model": model, "scheme": scheme, "dt": dt, "err": e,
            "err_time": e, "status": "completed", **kw}  # fmt: skip


def test_error_models_fit_the_time_and_space_laws_per_family():
    rows = [_row("time", "modal", "sdirk2", dt, 0.7 * dt**2, modes=16) for dt in
            (0.5, 0.25, 0.125, 0.0625, 0.03125)]  # fmt: skip
    rows += [_row("time", "fe", "be", dt, 0.2 * dt, cells=8, degree=2) for dt in
             (0.125, 0.0625, 0.03125)]  # fmt: skip
    rows += [_row("space", "fe", "sdirk2", 1e-3, 0.5 * (1 / n) ** 4, cells=n, degree=2)
             for n in (2, 4, 8, 16, 64)]  # fmt: skip
    rows += [_row("space", "lumped", "be", 1e-3, 0.04)]
    m = pf.error_models({"scene": rows})
    t = m["time"]["modal|sdirk2"]["period"]
    # dt = 0.5 and 0.25 are outside the asymptotic range: not fitted, not counted
    assert t["points"] == 3 and t["k"] == pytest.approx(2.0) and t["C"] == pytest.approx(0.7)
    assert m["time"]["fe P2|be"]["p_max"]["C"] == pytest.approx(0.2 * 3)
    s = m["space"]["fe P2"]["zdot_max"]
    # h = 1/2 is outside the range, h = 1/64 is below the floor: points 1/4, 1/8, 1/16
    assert s["h"] == "1/cells" and s["points"] == 3
    assert s["k"] == pytest.approx(4.0) and s["C"] == pytest.approx(0.5 * 2)
    assert m["space"]["lumped"]["period"] == {"k": 0.0, "C": 0.04, "h": "none"}


def test_dt_ok_is_the_largest_step_below_every_failure():
    rows = [_row("time", "modal", "be", dt, 1e-3) for dt in (0.5, 0.25, 0.125)]
    rows[0]["status"] = "step-too-large"
    rows.append({**_row("time", "modal", "be", 0.3, 1e-3), "status": "step-too-large"})
    rows.append(_row("time", "modal", "bdf2", 0.5, 1e-3))
    assert pf.dt_ok({"a": rows}) == {"modal|be": 0.25, "modal|bdf2": 0.5}


def test_cost_models_recover_a_linear_cost_and_skip_what_is_not_a_plain_step():
    a, b = 2e-6, 3e-8
    rows = [{"model": "fe", "scheme": "be", "unknowns": n, "steps": 100,
             "solve_s": 100 * (a + b * n), "status": "completed"}
            for n in (9, 17, 33, 65)]  # fmt: skip
    rows += [{**rows[0], "engine": "compiled", "solve_s": 1e-4}]
    rows += [{**rows[1], "adaptive": True, "solve_s": 1.0}, {**rows[2], "friction": "set-valued"}]
    m = pf.cost_models({"s": rows})
    assert m["fe|be"]["points"] == 4
    assert m["fe|be"]["a_s"] == pytest.approx(a, rel=1e-9)
    assert m["fe|be"]["b_s"] == pytest.approx(b, rel=1e-9)
    assert m["fe|be|compiled"] == {"a_s": pytest.approx(1e-6), "b_s": 0.0, "points": 1}


def test_the_data_file_is_what_the_fits_make_and_the_planner_reads(tmp_path):
    import json

    rows = [_row("time", "modal", "sdirk2", dt, 0.7 * dt**2, modes=16) for dt in
            (0.125, 0.0625)]  # fmt: skip
    em = pf.error_models({"s": rows})
    data = pf.error_models_data({"s": {"eps1": 1.0}}, em, {}, {"commit": "x"})
    path = tmp_path / "models.json"
    path.write_text(json.dumps(data))
    assert load_error_models(path)["time"]["modal|sdirk2"]["period"]["k"] == pytest.approx(2.0)
    shipped = load_error_models()
    assert shipped["schema"] == data["schema"] and shipped["quantities"] == data["quantities"]
    assert set(data) <= set(shipped)
    for fits in (*shipped["time"].values(), *shipped["space"].values()):
        assert set(fits) == set(pf.QUANTITIES)
        for f in fits.values():
            assert f["h"] in ("dt", "1/cells", "1/modes", "none") and f["C"] >= 0.0
