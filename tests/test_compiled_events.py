"""The compiled loop's events, adaptivity, velocity drive and formula loads.

As in test_compiled.py the reference is the Python coupler run in the same test on the
same scene. The compiled loop transcribes Coupler.advance line by line: exact stick, the
located stick/slip events (Illinois on the step length, the same trials), the mode
switches and their counters; the SDIRK2 embedded estimate with DiagonalThermal's error
norm, the rejections and the Controller's ladder; the velocity drive; the formula loads as
programs translated from the validated AST (fe_frog/cloop/loadcode.py).

Measured on this machine (and asserted with these margins): every scene below agrees bit
for bit (0.0) for the lumped model and for the modal model with 8 modes, events,
rejections and counters included; with 16 modes and etd2, 1.3e-13 relative in ż (the
summation order over the modes moves a located event by 2e-15), asserted 1e-11.
"""

from __future__ import annotations

import math

from mpi4py import MPI

import numpy as np
import pytest

from fe_frog.cloop import build as cloop
from fe_frog.cloop.loadcode import compile_formula
from fe_frog.config.scene import Scene
from fe_frog.core.expressions import EVAL_ERRORS, Expression
from fe_frog.core.parameters import ParameterError
from fe_frog.engine.coupler import RunStopped
from fe_frog.models import make_coupler
from fe_frog.models.compiled import CompiledCoupler

SELF = MPI.COMM_SELF
BASE = {"model": "modal", "modes": 8, "scheme": "sdirk2", "dt": 0.125, "tau_end": 40.0,
        "outputs": ["series"], "plots": False, "checkpoint": False}  # fmt: skip
COLUMNS = ("tau", "z", "zdot", "p", "theta_wall", "F", "friction_force", "energy_residual", "dt")
COUNTERS = ("steps", "rejected", "events", "event_trials", "stick_to_slip", "slip_to_stick",
            "contact_loss", "contact_closure")  # fmt: skip


def _run(engine: str, **kw):
    """(rows, (event, stick, milestone) per row, status, the coupler) of one engine."""
    model = make_coupler(SELF, Scene.from_dict({**BASE, **kw, "engine": engine}))
    assert isinstance(model, CompiledCoupler) == (engine == "compiled")
    rows, flags, status = [], [], "completed"
    try:
        for info in model.evolve():
            rows.append([getattr(info, k) for k in COLUMNS])
            flags.append((info.event, info.stick, info.milestone, info.contact))
    except RunStopped as exc:
        status = f"{exc.status}: {exc}"
    return np.array(rows, dtype=float).reshape(-1, len(COLUMNS)), flags, status, model


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    if a.size == 0:
        return 0.0
    e = COLUMNS.index("energy_residual")
    scale = np.maximum(np.abs(a).max(axis=0), 1e-300)
    scale[e] = 1.0
    return float((np.abs(a - b).max(axis=0) / scale).max())


def _same_run(kw: dict, tol: float):
    a, fa, sa, ma = _run("python", **kw)
    b, fb, sb, mb = _run("compiled", **kw)
    assert sa == sb
    assert a.shape == b.shape and fa == fb  # the same events, sticks, milestones
    assert np.array_equal(a[:, 0], b[:, 0]) or tol > 0.0
    assert _rel(a, b) <= tol
    for k in COUNTERS:
        assert getattr(ma.counters, k) == getattr(mb.counters, k), k
    assert ma.counters.extra == mb.counters.extra
    assert (ma.mode, ma.dt_prev, ma.tau) == (mb.mode, mb.dt_prev, mb.tau)
    assert ma.dt_next == mb.dt_next or tol > 0.0
    return ma, mb, fa


SET_VALUED = {"friction": "set-valued"}


@pytest.mark.parametrize(
    "kw, tol",
    [
        (SET_VALUED, 0.0),
        ({**SET_VALUED, "model": "lumped", "h_F": "1.5*heaviside(tau - 1)"}, 0.0),
        ({**SET_VALUED, "scheme": "be"}, 0.0),
        ({**SET_VALUED, "scheme": "bdf2"}, 0.0),  # BDF2 restarts with BE after every event
        ({**SET_VALUED, "scheme": "etd1"}, 0.0),
        ({**SET_VALUED, "scheme": "etd2", "modes": 16}, 1e-11),  # measured 1.3e-13
        ({**SET_VALUED, "law": "coulomb", "fc": 0.1, "eps1": 500.0, "tau_end": 10.0}, 0.0),
        # the backward-Euler redo of an overshooting step, with events
        ({**SET_VALUED, "dt": 1.0, "tau_end": 20.0, "output_dtau": 1.0, "h_T": 1.0,
          "h_F": "0.5*heaviside(tau - 10)"}, 0.0),
    ],
)
def test_set_valued_friction_with_located_events_is_the_python_coupler(kw, tol):
    ma, _, flags = _same_run(kw, tol)
    if "h_T" in kw:
        assert ma.counters.extra["monotone_fallbacks"] > 0
    elif kw.get("law") != "coulomb" and kw.get("model") != "lumped":
        assert ma.counters.stick_to_slip > 0 and ma.counters.slip_to_stick > 0
        assert "slip-to-stop" in [f[0] for f in flags] and any(f[1] for f in flags)


@pytest.mark.parametrize(
    "kw",
    [
        {"adaptive": True, "tau_end": 12.0},
        {"adaptive": True, "model": "lumped"},
        {"adaptive": True, **SET_VALUED, "tau_end": 12.0},
        {"adaptive": True, "rtol": 1e-5, "atol": 1e-8, "tau_end": 4.0},
        # the body stage fails at the first try (step longer than the heating time):
        # rejected, a quarter of the step, as Coupler.advance
        {"adaptive": True, "dt": 4.0, "output_dtau": 4.0, "dt_max": 4.0, "tau_end": 12.0},
    ],
)
def test_adaptive_stepping_is_the_python_coupler_rejections_and_ladder_included(kw):
    ma, mb, flags = _same_run(kw, 0.0)  # measured: bit for bit
    assert ma.counters.rejected > 0
    # milestones hit exactly: every output time k·output_dtau is a row's τ
    out_dt = mb.output_dtau
    taus = [t for t, f in zip(_run("compiled", **kw)[0][:, 0], flags, strict=True) if f[2]]
    assert taus == [k * out_dt for k in range(1, len(taus) + 1)] and taus[-1] == mb.tau


def test_dt_underflow_stops_with_the_same_diagnosis():
    _same_run({"adaptive": True, "dt_min": 0.01}, 0.0)


@pytest.mark.parametrize(
    "kw",
    [
        {"h_F": "1 + 0.1*sin(tau)"},
        {"h_T": "2*cos(2*tau)", "tau_end": 6.0, "Bi_gap": 1.0, "dt": 0.01},  # contact events
        {"h_T": "0.5*(1 - exp(-tau/2))", "h_F": "1 if tau < 5 else max(0.2, min(tau/50, 1.2))"},
        {"h_F": "(tau > 2)*1.2 + 0.1*(tau % 1.5)**1.5", **SET_VALUED},
        {"drive": "velocity", "zdot_drive": "0.5*sin(tau)"},
        {"drive": "velocity", "zdot_drive": 0.3, **SET_VALUED, "model": "lumped"},
        {"drive": "velocity", "zdot_drive": "0.5*sin(tau)", "adaptive": True, "tau_end": 8.0},
    ],
)
def test_formula_loads_and_the_velocity_drive_are_the_python_coupler(kw):
    _same_run(kw, 0.0)  # measured: bit for bit


@pytest.mark.parametrize(
    "kw",
    [
        {"adaptive": True, **SET_VALUED, "model": "lumped"},
        {"dt": 0.01, **SET_VALUED},
        {"dt": 0.01, "scheme": "bdf2", "Bi_gap": 0.0, "model": "lumped"},
        {"dt": 0.01, "drive": "velocity", "zdot_drive": "0.3*sin(tau)", "Bi_gap": 2.5},
    ],
)
def test_contact_loss_and_closure_are_located_in_the_loop_as_in_python(kw, monkeypatch):
    # the open phase (Bi_gap's rank-one exchange, no friction), the located loss and
    # closure, the mode at closure: all in the loop, no step taken by Python
    kw = {"h_T": "2*cos(2*tau)", "tau_end": 6.0, "Bi_gap": 1.0, **kw}
    a, fa, _, ma = _run("python", **kw)
    from fe_frog.engine.coupler import Coupler

    def no_python_step(*args, **kwargs):
        raise AssertionError("a step was handed to the Python coupler")

    monkeypatch.setattr(Coupler, "advance", no_python_step)
    b, fb, _, mb = _run("compiled", **kw)
    assert fa == fb and np.array_equal(a, b)  # measured: bit for bit
    for k in COUNTERS:
        assert getattr(ma.counters, k) == getattr(mb.counters, k), k
    assert ma.counters.contact_loss > 0  # and closes again, but for the insulated gap
    assert (ma.counters.contact_closure > 0) == (kw["Bi_gap"] > 0.0)
    assert not all(f[3] for f in fa)
    assert (ma.contact_open, ma.now.reaction) == (mb.contact_open, mb.now.reaction)


def test_a_formula_that_fails_inside_the_run_fails_as_in_python():
    # 1/(tau - t1) at a stage time t1 = 2.875 + γ dt of SDIRK2 that the scene's samples miss
    t1 = 2.875 + (1.0 - 1.0 / math.sqrt(2.0)) * 0.125
    kw = {"h_T": f"0.5 + 0*1/(tau - {t1!r})", "h_F": 0.5, "tau_end": 5.0}
    errors = []
    for engine in ("python", "compiled"):
        model = make_coupler(SELF, Scene.from_dict({**BASE, **kw, "engine": engine}))
        taus = []
        with pytest.raises(ZeroDivisionError) as exc:
            for info in model.evolve():
                taus.append(info.tau)
        errors.append((str(exc.value), taus, model.tau))
    assert errors[0] == errors[1] and errors[0][2] == 2.875


@pytest.mark.parametrize("kw", [SET_VALUED, {"adaptive": True, **SET_VALUED, "tau_end": 12.0}])
def test_a_consumer_that_stops_early_leaves_the_python_coupler_state(kw):
    states = []
    for engine in ("python", "compiled"):
        model = make_coupler(SELF, Scene.from_dict({**BASE, **kw, "engine": engine}))
        for k, _info in enumerate(model.evolve()):
            if k == 57:  # in the first stick/slip cycle
                break
        st = model.state()
        rest = [i.p for i in model.evolve(tau_end=20.0)]
        states.append((st, rest))
    (a, ra), (b, rb) = states
    assert a.scalars() == b.scalars()
    assert np.array_equal(a.now.theta, b.now.theta) and ra == rb


def test_engine_auto_takes_the_loop_for_events_adaptivity_and_formulas_and_says_why_not():
    for kw in (SET_VALUED, {"adaptive": True}, {"h_F": "1 + 0.1*sin(tau)"},
               {"drive": "velocity", "zdot_drive": "0.5*sin(tau)"}):  # fmt: skip
        assert isinstance(make_coupler(SELF, Scene.from_dict({**BASE, **kw})), CompiledCoupler)
    model = make_coupler(SELF, Scene.from_dict({**BASE, "h_F": "1.2*(0 < tau < 30)"}))
    assert not isinstance(model, CompiledCoupler)
    assert "chained comparison" in " ".join(model.describe()["engine_why"])
    with pytest.raises(ParameterError, match="sign applied to a comparison"):
        Scene.from_dict({**BASE, "engine": "compiled", "h_T": "-(tau > 1)"})


# ------------------------------------------------------------------ formula programs
def _c_eval(prog: list[float], t: float) -> tuple[float, bool]:
    ffi, lib = cloop.library()
    err = ffi.new("int *")
    code = np.array(prog)
    return lib.fe_frog_expr(ffi.from_buffer("double[]", code), t, err), bool(err[0])


def _py_eval(expr: Expression, t: float) -> tuple[float, bool]:
    try:
        return expr(t), False
    except (*EVAL_ERRORS, TypeError):  # TypeError: a complex intermediate compared
        return math.nan, True


def _same_value(a: tuple[float, bool], b: tuple[float, bool]) -> bool:
    """Python's (a) and the program's (b) (value, failed): where Python fails the program
    fails; where the program gives a value it is Python's. The program may fail where
    Python goes on: a complex intermediate (negative base, fractional power) that abs()
    or a conditional's test turns back into a float; the loop hands that step to Python."""
    if b[1]:
        return True
    if a[1]:
        return False
    x, y = a[0], b[0]
    same = x == y and math.copysign(1, x) == math.copysign(1, y)
    return same or (math.isnan(x) and math.isnan(y))


def _random_formula(rng: np.random.Generator, depth: int) -> str:
    if depth == 0 or rng.random() < 0.25:
        return str(rng.choice(["tau", "tau", "pi", "e", "0.0", "-1.5", "2", "0.5", "1e-3", "700"]))
    k = rng.integers(0, 5)
    a, b = _random_formula(rng, depth - 1), _random_formula(rng, depth - 1)
    if k == 0:
        return f"({a} {rng.choice(['+', '-', '*', '/', '**', '%'])} {b})"
    if k == 1:
        fn = str(rng.choice(["exp", "log", "sqrt", "sin", "cos", "tan", "tanh", "sinh", "cosh",
                             "abs", "heaviside"]))  # fmt: skip
        return f"{fn}({a})"
    if k == 2:
        return f"{rng.choice(['min', 'max'])}({a}, {b}, {_random_formula(rng, depth - 1)})"
    if k == 3:
        return f"({a} if {b} {rng.choice(['<', '<=', '>', '>='])} tau else -{a})"
    return f"(({a}) {rng.choice(['<', '>='])} {b}) * {b}"


def test_formula_programs_evaluate_as_python_does_values_signs_and_failures():
    # 400 random formulas (every op, function, conditional and comparison) at special and
    # random points: the same value (bit for bit, the sign of zero too) or both fail
    rng = np.random.default_rng(15)
    ts = [0.0, -0.0, 1.0, -1.0, 0.5, 2.0, 1e-300, 710.0, math.inf, -math.inf, math.nan]
    checked = refused = handed = 0
    for _ in range(400):
        text = _random_formula(rng, 4)
        prog, _ = compile_formula(text, "tau", "h_F")
        if prog is None:
            refused += 1
            continue
        expr = Expression(text, "tau", "h_F")
        for t in ts + list(rng.uniform(-5.0, 5.0, 6)):
            a, b = _py_eval(expr, float(t)), _c_eval(prog, float(t))
            assert _same_value(a, b), (text, t, a, b)
            checked += 1
            handed += b[1] and not a[1]
    assert checked > 5000 and refused < 100 and handed < 0.01 * checked


@pytest.mark.parametrize(
    "text, reason",
    [
        ("0 < tau < 1", "chained comparison"),
        ("-(tau > 1)", "sign applied to a comparison"),
        ("(tau > 1) + (tau > 2)", "two comparison results"),
        ("-max(tau > 1, 0.0)", "sign applied to a comparison"),
    ],
)
def test_what_could_differ_from_python_is_not_translated(text, reason):
    prog, why = compile_formula(text, "tau", "h_F")
    assert prog is None and reason in why
