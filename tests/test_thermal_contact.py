"""Thermal contact beyond the paper (fe_frog/physics/walls.py, docs/thermal-contact.md).

* A constant exchange equal to Bi (``Bi_contact = Bi``) is today's run bit for bit, and a
  constant ``Bi_gap_law`` is the constant ``Bi_gap`` (the FE model's own gap operator
  against the coupler's exact flux correction: round-off).
* Blok / Jaeger: two semi-infinite bodies in perfect thermal contact share any flux
  history in the ratio of their effusivities, e1/(e1 + e2), e = √(λ ρ c); the plate with
  ``heat_partition = "contact"`` and a conducting wall, at times short against both
  thicknesses, converges to it at rate 2 under refinement.
* Rates under refinement of a conducting-wall run (self-convergence, BDF2, h and dt
  halved together): 2.
* Energy balance with the walls included: plate + walls = friction + far-side inflow, and
  the plate's own balance, to round-off, through h(p), h(gap), partitions, events.
* Restart from a checkpoint is bit for bit; MPI = serial; bad input exits 2 naming the
  key (and the model).
"""

from __future__ import annotations

import math

from mpi4py import MPI

import numpy as np
import pytest

from fe_frog.cli import main
from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.engine.checkpoint import load_checkpoint, save_checkpoint
from fe_frog.models import make_coupler

SELF = MPI.COMM_SELF

#: a conducting wall of another steel (λ = 50 W/(m K), a = 1.2e-5 m²/s, as thick as L)
WALL = {"wall": "conducting", "wall_lambda": 50.0, "wall_a": 1.2e-5, "wall_thickness": 0.01}
#: Blok's set-up: plate, wall and far side at 1, the plate driven at constant speed
BLOK = {"contact": "bilateral", "drive": "velocity", "zdot_drive": 20.0, "theta0": 1.0,
        "h_T": 1.0, "wall_theta0": 1.0, "wall_theta_far": 1.0, "heat_partition": "contact",
        "tau_end": 0.01, "output_dtau": 0.01, "scheme": "bdf2", **WALL}  # fmt: skip


def _model(comm=SELF, **kw):
    base = {"outputs": ["series"], "engine": "python", "dt": 2e-3, "scheme": "bdf2"}
    return make_coupler(comm, Scene.from_dict({**base, **kw}))


def _rows(model) -> np.ndarray:
    return np.array([[i.tau, i.z, i.zdot, i.p, i.theta_wall, i.gap, i.energy_residual]
                     for i in model.evolve()])  # fmt: skip


@pytest.mark.parametrize("model", ["lumped", "modal", "fe"])
def test_a_constant_exchange_equal_to_Bi_is_todays_run_bit_for_bit(model):
    kw = {"model": model, "tau_end": 2.0, "cells": 16}
    a = _rows(_model(**kw))
    b = _rows(_model(**kw, Bi_contact=5.0))
    assert np.array_equal(a, b)


LOSS_AND_CLOSURE = {"h_T": "2*cos(2*tau)", "tau_end": 6.0}


@pytest.mark.parametrize(("model", "tol"), [("lumped", 1e-10), ("modal", 1e-10),
                                            ("fe", 1e-10)])  # fmt: skip
def test_a_constant_gap_law_is_the_constant_Bi_gap(model, tol):
    kw = {"model": model, "cells": 16, **LOSS_AND_CLOSURE}
    a = _rows(_model(**kw, Bi_gap=1.0))
    b = _rows(_model(**kw, Bi_gap_law=1.0))
    assert a.shape == b.shape
    scale = np.maximum(np.abs(a[:, :6]).max(axis=0), 1e-300)
    err = np.max(np.abs(a[:, :6] - b[:, :6]) / scale)
    # measured: lumped 3.7e-11, modal 6e-15, fe 1.5e-11 (the Bi_gap operator (fe) or
    # correction (reduced) against the law's, through located events, tolerance 1e-12 in τ)
    assert err <= tol


def _blok(cells: int, dt: float, comm=SELF) -> tuple[float, float, dict]:
    m = _model(comm, model="fe", cells=cells, wall_cells=cells // 2, dt=dt, **BLOK)
    rows = _rows(m)
    b = m.walls_balance()
    return b["plate_share"], b["blok_partition"], {"rows": rows, **b}


def test_the_partition_converges_to_blok_at_rate_2():
    errs = []
    for cells, dt in ((64, 2e-4), (128, 1e-4), (256, 5e-5)):
        share, exact, b = _blok(cells, dt)
        errs.append(abs(share - exact))
        assert abs(b["total_residual"]) < 1e-12
    rates = [math.log2(errs[k] / errs[k + 1]) for k in range(len(errs) - 1)]
    # measured: errors 1.46e-3, 3.65e-4, 9.13e-5 (partition 0.374602); rates 2.000, 2.000
    assert min(rates) > 1.9, (errs, rates)
    assert errs[-1] < 1.5e-4
    assert exact == pytest.approx(1.0 / (1.0 + (50.0 / 21.0) / math.sqrt(1.2e-5 / 5.9e-6)))


#: a stick-slip run with a conducting wall behind a pressure-dependent contact conductance
CONDUCTING = {**WALL, "Bi_contact": "2 + 3*p", "heat_partition": 0.6, "tau_end": 1.0,
              "output_dtau": 0.25}  # fmt: skip


def test_conducting_walls_converge_at_rate_2():
    vals = []
    for k in range(4):
        m = _model(model="fe", cells=8 * 2**k, wall_cells=4 * 2**k, dt=8e-3 / 2**k,
                   **CONDUCTING)  # fmt: skip
        rows = _rows(m)
        vals.append(np.array([rows[-1, 3], rows[-1, 4], m.now.ext["layer"][0]]))
    d = [np.max(np.abs(vals[k + 1] - vals[k])) for k in range(3)]
    rates = [math.log2(d[k] / d[k + 1]) for k in range(2)]
    # measured: differences 3.1e-2, 8.0e-3, 2.0e-3, rates 1.96, 1.99 (max over p, θ(±1)
    # and the wall's surface temperature at τ = 1)
    assert min(rates) > 1.8, (d, rates)


@pytest.mark.parametrize("model", ["lumped", "modal", "fe"])
@pytest.mark.parametrize("case", ["sink", "conducting", "gap", "gap-conducting"])
def test_the_energy_balance_holds_with_the_walls_included(model, case):
    kw = {"model": model, "cells": 16}
    if case == "sink":
        kw.update(Bi_contact=[[0.0, 2.0], [1.0, 6.0], [3.0, 8.0]], heat_partition=0.7,
                  tau_end=3.0)  # fmt: skip
    elif case == "conducting":
        kw.update(CONDUCTING, tau_end=3.0)
    else:  # loss and closure with a gas gap k/(g + g_r)
        kw.update(LOSS_AND_CLOSURE, Bi_gap_law="0.3/(g + 0.1)", heat_partition=0.8,
                  Bi_contact=4.0)  # fmt: skip
        if case == "gap-conducting":
            kw.update(WALL, wall_theta_far="4*cos(2*tau)")
    m = _model(**kw)
    rows = _rows(m)
    b = m.walls_balance()
    if case.startswith("gap"):
        assert m.counters.contact_loss >= 1 and m.counters.contact_closure >= 1
    # measured: plate ≤ 3e-14, total ≤ 1e-13 (round-off of the increments)
    assert np.max(np.abs(rows[:, 6])) < 1e-12
    assert abs(b["total_residual"]) < 1e-12
    assert abs(b["walls_residual"]) < 1e-12
    assert m.counters.extra.get("exchange_iterations", 0) > 0 or case == "conducting"


@pytest.mark.parametrize("model", ["lumped", "fe"])
def test_a_restart_from_a_checkpoint_is_bit_for_bit(tmp_path, model):
    kw = {"model": model, "cells": 16, **CONDUCTING, "tau_end": 1.0}
    whole = _model(**kw)
    a = _rows(whole)
    first = _model(**kw)
    rows = []
    for info in first.evolve(tau_end=0.5):
        rows.append(info)
    save_checkpoint(first, tmp_path / "ck.npz", series_rows=0)
    second = _model(**kw)
    load_checkpoint(second, tmp_path / "ck.npz")
    b = _rows(second)
    assert np.array_equal(a[-len(b):], b)
    assert np.array_equal(whole.now.ext["layer"], second.now.ext["layer"])
    assert whole.walls_balance() == second.walls_balance()


@pytest.mark.mpi
def test_mpi_gives_the_serial_result(comm):
    par = _rows(_model(comm, model="fe", cells=32, **CONDUCTING))
    ser = _rows(_model(SELF, model="fe", cells=32, **CONDUCTING))
    assert par.shape == ser.shape
    scale = np.maximum(np.abs(ser[:, :5]).max(axis=0), 1e-300)
    # measured on 2 ranks: 2e-14 relative (the parallel LU's round-off)
    assert np.max(np.abs(par[:, :5] - ser[:, :5]) / scale) <= 1e-12


BAD = [
    ({"Bi_contact": "5 - p"}, "Bi_contact = '5 - p' is -0.05 at p = 5.05"),
    ({"Bi_contact": "1/p"}, "Bi_contact = '1/p' fails at p = 0"),
    ({"Bi_gap_law": [[0.0, 1.0], [0.0, 2.0]]}, "Bi_gap_law: the table's g column"),
    ({"Bi_gap_law": 1.0, "Bi_gap": 1.0}, "either Bi_gap"),
    ({"heat_partition": 1.5}, "heat_partition = 1.5 is outside its allowed range [0, 1]"),
    ({"heat_partition": "contact"}, "needs wall = 'conducting'"),
    ({"wall": "conducting"}, "needs wall_lambda, wall_a, wall_thickness"),
    ({"wall_lambda": 50.0}, "wall_lambda applies to wall = 'conducting' only"),
    ({**WALL, "scheme": "etd1", "model": "modal"}, "scheme = 'etd1'"),
    ({"coupling": "staggered", "heat_partition": 0.5}, "coupling = 'staggered'"),
    ({"engine": "compiled", "model": "lumped", "Bi_contact": "1 + ((p > 1) + (p > 2))"},
     "Bi_contact = '1 + ((p > 1) + (p > 2))': arithmetic on two comparison results"),
]


@pytest.mark.parametrize(("kw", "expect"), BAD, ids=[str(k) for k, _ in BAD])
def test_bad_input_names_the_key(kw, expect):
    with pytest.raises(ParameterError) as exc:
        Scene.from_dict(kw)
    assert expect in str(exc.value)


@pytest.mark.mpi
def test_bad_input_exits_2(capsys, comm, shared_tmp):
    out = shared_tmp / "never"
    # (a law with perfect contact: the plates take laws with layers, docs/thermal-contact.md §9)
    code = main(["run", "--set", 'model="plate2d"', "--set", 'wall="conducting"',
                 "--set", 'heat_partition="contact"',
                 "--set", 'Bi_contact="2 + 3*p"', "--set", "wall_lambda=50",
                 "--set", "wall_a=1.2e-5",
                 "--set", "wall_thickness=0.01", "--out", str(out), "--no-progress"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2
    comm.barrier()
    assert not out.exists()
    if comm.rank == 0:
        assert "Bi_contact" in err and "heat_partition = 'contact'" in err, err


# ------------------------------------------------------------- friction shear (plate2d)
@pytest.mark.parametrize("point", ["bottom", "top", "distributed"])
def test_the_friction_shear_obeys_the_plates_identity(point):
    """Testing the residual with z e_z: ∫ s_zz = b A² + [top] 2 A² m0 h_F − F Σ R_i z_i, and
    with (x + 1)/2 e_x: p̄ = κ θ̄ − ν' ∫ s_zz / (2A) (bilateral), exactly on the mesh."""
    from fe_frog.models.plate2d.mesh import structured_plate
    from fe_frog.models.plate2d.static import StaticPlate

    A, nu, F = 2.0, 0.3, 0.12
    nup = nu / (1.0 - nu)
    kappa = 1.0 - nup
    msh, ft = structured_plate(SELF, A, 16, 16, cell="quadrilateral")
    sp = StaticPlate(msh, ft, A, nu=nu, ends="free", contact="bilateral")
    el = sp.el
    el.enable_shear(point, ft)
    D = 0.1  # any drive: the body force takes up the imbalance (the body accelerates)
    el.shear_F, el.shear_drive = F, D
    prof = sp.solve(lambda x: 1.0 + 0.5 * np.cos(3.0 * x[0]) * np.sin(x[1]))
    _, st = el.solve(sp.theta.x.petsc_vec)
    sum_rz = float(np.sum(st.P * el.m * el.z))
    body = -(D - F * st.pbar) + (D if point == "distributed" else 0.0)
    szz = body * A * A + (2.0 * A * A * D if point == "top" else 0.0) - F * sum_rz
    # measured: 3e-15
    assert st.pbar == pytest.approx(kappa * prof.theta_bar - nup * szz / (2.0 * A), abs=1e-12)
    sp.destroy()


def test_the_friction_shear_moves_pbar_as_the_estimate_says():
    """Uniform θ in steady sliding: p̄/(κ θ̄) against 1/(1 ∓ ν' F A/2) (docs/plate2d.md)."""
    from fe_frog.models.plate2d.mesh import structured_plate
    from fe_frog.models.plate2d.static import StaticPlate

    nu, F = 0.3, 0.052
    nup = nu / (1.0 - nu)
    out = {}
    for A in (1.0, 4.0):
        msh, ft = structured_plate(SELF, A, 16, round(8 * A), cell="quadrilateral")
        for point in ("bottom", "top", "distributed"):
            sp = StaticPlate(msh, ft, A, nu=nu, ends="free", contact="bilateral")
            sp.el.enable_shear(point, ft)
            pb = 1.0 - nup
            for _ in range(50):
                sp.el.shear_F, sp.el.shear_drive = F, F * pb
                prof = sp.solve(lambda x: np.ones(x.shape[1]))
                if abs(prof.pbar - pb) <= 1e-14:
                    break
                pb = prof.pbar
            out[A, point] = prof.pbar / ((1.0 - nup) * prof.theta_bar)
            sp.destroy()
        # measured (32 cells): H/L = 1: 1.0116 / 0.9893 / 1.0004; H/L = 4: 1.0464 / 0.9571
        assert out[A, "bottom"] == pytest.approx(1.0 / (1.0 - nup * F * A / 2.0), rel=2e-3)
        assert out[A, "top"] == pytest.approx(1.0 / (1.0 + nup * F * A / 2.0), rel=2e-3)
        assert out[A, "distributed"] == pytest.approx(1.0, abs=1e-3)
    assert out[4.0, "bottom"] - 1.0 > 3.5 * (out[1.0, "bottom"] - 1.0)  # grows with H/L


def test_the_plate_with_friction_shear_keeps_its_energy_balance():
    from fe_frog.models.plate2d.model import FrogSlider2D

    kw = {"model": "plate2d", "plate_mesh": "structured", "cells": 8, "aspect": 2.0,
          "tau_end": 0.2, "outputs": ["series"], "fields": False}  # fmt: skip
    off = FrogSlider2D(SELF, Scene.from_dict(kw))
    on = FrogSlider2D(SELF, Scene.from_dict({**kw, "friction_shear": True}))
    a, b = _rows(off), _rows(on)
    d = on.describe()["friction_shear"]
    assert d["drive_point"] == "bottom" and d["shear_iterations"] > 0
    # measured: 1e-14 (the shear changes P, not the heat's bookkeeping)
    assert np.max(np.abs(b[:, 6])) < 1e-12
    assert not np.array_equal(a[:, 3], b[:, 3])  # the shear acts on p̄


SHEAR_BAD = [
    ({"friction_shear": True}, "model = 'fe'"),
    ({"drive_point": "top", "model": "plate2d"}, "needs friction_shear = true"),
]


@pytest.mark.parametrize(("kw", "expect"), SHEAR_BAD, ids=[str(k) for k, _ in SHEAR_BAD])
def test_bad_shear_input_names_the_key_and_model(kw, expect):
    with pytest.raises(ParameterError) as exc:
        Scene.from_dict(kw)
    assert expect in str(exc.value) and ("friction_shear" in str(exc.value)
                                         or "drive_point" in str(exc.value))


@pytest.mark.mpi
@pytest.mark.parametrize("command", ["stability", "shoot"])
def test_section_5_tools_reject_the_wall_options(capsys, comm, shared_tmp, command):
    code = main([command, "--set", "heat_partition=0.5", "--out", str(shared_tmp / "x")])
    assert code == 2
    err = capsys.readouterr().err
    if comm.rank == 0:
        assert "heat_partition" in err, err


@pytest.mark.mpi
def test_the_plate_with_friction_shear_on_several_ranks_is_the_serial_run(comm):
    from fe_frog.models.plate2d.model import FrogSlider2D

    kw = {"model": "plate2d", "plate_mesh": "structured", "cells": 8, "aspect": 2.0,
          "tau_end": 0.1, "outputs": ["series"], "fields": False, "friction_shear": True,
          "drive_point": "top", "contact": "bilateral"}  # fmt: skip
    # (bilateral: pulled from the cold start, p̄ ≈ 0, the plate's Poisson contraction lifts
    # it off both walls, the unilateral plate's limitation, docs/plate2d.md §8)
    par = _rows(FrogSlider2D(comm, Scene.from_dict(kw)))
    ser = _rows(FrogSlider2D(SELF, Scene.from_dict(kw)))
    scale = np.maximum(np.abs(ser[:, :5]).max(axis=0), 1e-300)
    # measured on 2 ranks: 4e-14 relative (MUMPS's parallel round-off, the shear iteration's
    # stopping point)
    assert np.max(np.abs(par[:, :5] - ser[:, :5]) / scale) <= 1e-10


def test_the_plates_heat_partition_equals_the_1d_models():
    """A fixed partition scales the plate's local flux κ P(z): the constrained bilateral
    plate on a tensor mesh is the 1-D model (docs/plate2d.md §3), with η as without."""
    from fe_frog.models.fe.problem import FrogSlider1D
    from fe_frog.models.plate2d.model import FrogSlider2D

    base = {"cells": 16, "outputs": ["series"], "fields": False, "contact": "bilateral",
            "heat_partition": 0.7, "tau_end": 1.0}  # fmt: skip
    a = _rows(FrogSlider1D(SELF, Scene.from_dict(base)))
    m = FrogSlider2D(SELF, Scene.from_dict({"model": "plate2d", **base, "ends": "constrained",
                                            "plate_mesh": "structured", "aspect": 2.0,
                                            "mesh_nz": 6}))  # fmt: skip
    b = _rows(m)
    assert a.shape == b.shape
    # measured: 3.3e-14 relative in z, ż, p, θ(±1)
    assert np.max(np.abs(a[:, 1:5] - b[:, 1:5]) / np.abs(a[:, 1:5]).max(axis=0)) < 1e-11
    assert abs(m.walls_balance()["total_residual"]) < 1e-12


@pytest.mark.parametrize(("model", "theta0"), [("lumped", 0.0), ("lumped", "0.3*cos(2*x)"),
                                               ("fe", 0.0), ("fe", "0.3*cos(2*x)"),
                                               ("fe", "x")])  # fmt: skip
def test_a_constant_contact_exchange_is_the_paper_with_that_Bi(model, theta0):
    """Bi_contact = 2 on a scene of Bi = 5 is the scene of Bi = 2: the stage algebra of
    fe_frog.physics.walls is exact for p and θ(−1) + θ(1), also from an odd θ0 (its odd part never
    reaches them)."""
    kw = {"model": model, "cells": 16, "tau_end": 3.0, "theta0": theta0}
    a = _rows(_model(**kw, Bi=2.0))
    b = _rows(_model(**kw, Bi=5.0, Bi_contact=2.0, Bi_gap=2.0))
    assert a.shape == b.shape
    scale = np.maximum(np.abs(a[:, :5]).max(axis=0), 1e-300)
    # measured: 5e-15 .. 5e-14 (round-off of the two stage algebras)
    assert np.max(np.abs(a[:, :5] - b[:, :5]) / scale) < 1e-12


def test_the_modal_model_converges_to_the_exchange_at_rate_3_in_the_modes():
    """The modal basis stays the eigenbasis of Bi: an exchange h ≠ Bi converges in M."""
    errs = []
    for M in (8, 16, 32):
        kw = {"model": "modal", "tau_end": 3.0, "modes": M}
        a = _rows(_model(**kw, Bi=2.0))
        b = _rows(_model(**kw, Bi=5.0, Bi_contact=2.0, Bi_gap=2.0))
        scale = np.maximum(np.abs(a[:, :5]).max(axis=0), 1e-300)
        errs.append(np.max(np.abs(a[:, :5] - b[:, :5]) / scale))
    rates = [math.log2(errs[k] / errs[k + 1]) for k in range(2)]
    # measured: 2.7e-3, 3.2e-4, 3.9e-5 (4.8e-6 at M = 64): rates 3.06, 3.05
    assert min(rates) > 2.8, (errs, rates)


@pytest.mark.mpi
def test_a_restart_on_several_ranks_is_bit_for_bit(comm, shared_tmp):
    kw = {"model": "fe", "cells": 16, **CONDUCTING, "tau_end": 1.0,
          "friction": "set-valued"}  # fmt: skip
    a = _rows(_model(comm, **kw))
    first = _model(comm, **kw)
    for _ in first.evolve(tau_end=0.5):
        pass
    ck = shared_tmp / "walls_ck.npz"
    save_checkpoint(first, ck, series_rows=0)
    comm.barrier()
    second = _model(comm, **kw)
    load_checkpoint(second, ck)
    b = _rows(second)
    assert np.array_equal(a[-len(b):], b)


def test_the_run_summary_carries_the_wall_ledger(tmp_path):
    from fe_frog.output.series import load_run
    from fe_frog.run import run_scene

    scene = Scene.from_dict({"model": "lumped", "tau_end": 2.0, "Bi_contact": "1 + 4*p",
                             **WALL, "plots": False, "error_estimate": False})  # fmt: skip
    run_scene(SELF, scene, tmp_path / "run", progress=False)
    s = load_run(tmp_path / "run").summary
    w = s["energy_balance"]["walls"]
    assert w["wall"] == "conducting" and abs(w["total_residual"]) < 1e-12
    assert s["stepping"]["exchange_iterations"] > 0
    assert s["stationary"] is None  # section 5 is the paper's walls'
    assert s["model"]["engine"].startswith("compiled")  # the wall stage is compiled too
    # and where it is not (a formula loadcode refuses), the summary says why
    refused = Scene.from_dict({"model": "lumped", "tau_end": 0.1, "Bi_contact": "1 + 4*p",
                               **WALL, "wall_theta_far": "1 + ((tau > 1) + (tau > 2))",
                               "plots": False, "error_estimate": False})  # fmt: skip
    run_scene(SELF, refused, tmp_path / "refused", progress=False)
    why = load_run(tmp_path / "refused").summary["model"]["engine_why"]
    assert "wall_theta_far" in " ".join(why)
