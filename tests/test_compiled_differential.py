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

Asserted, per scene: the same status, the same step times and milestones exactly; for
the lumped model (one mode: the same operations in the same order) every output and the
final θ bit for bit; for the modal model, where only the order of the dot products over
the modes differs,

* the state z, ż, p, θ_wall to :data:`STATE_RTOL` relative to each column's size, the
  energy residual absolutely;
* the friction coefficient F and the friction force ε1 F p to what the difference in ż
  (and p) makes of them through the law: near ż = 0 the regularization (44) has the
  slope 2F0/ε0 ~ 2·10³, so F amplifies ż's round-off. Bound: |ΔF| ≤ 2 |F'(ż)| |Δż| +
  STATE_RTOL max|F|, and likewise ε1 (|p| ΔF + |F| |Δp|) for the force.

Measured before this test was written (commit 9bcc048 and this tree give the same
numbers), relative to each column's size: on 504 modal scenes (the first 120 of seeds
1-6) z 1.4e-14, ż 6.3e-14, p 1.9e-14, θ_wall 3.9e-14, energy residual 2.7e-15, but F
and the friction force 5.7e-12; on 425 more (seeds 1002, 1003) F up to 2.4e-11 (20
modes, sdirk2, ε1 = 938, Bi = 1.40, m0 = 0.185, dt = 0.00327), the state again below
6e-14. So a plain bound on every column (test_compiled.py: 4e-12 on chosen scenes) does
not hold over the domain; the state's does, by a margin of 60, and F's differences are
all explained by ż's. The lumped model: bit for bit on every scene.

The extended domain (:func:`draw_features`: events, adaptivity, formula loads): the
scene above with the scheme any of ``be``, ``sdirk2``, ``bdf2``, ``etd1``, ``etd2``;
set-valued friction (50 %);
adaptive SDIRK2 with rtol 10^U(-5, -2), dt_max 0.5 (30 %); formula loads
h_F = a (1 + b sin(w τ)), h_T = 1 + 0.2 H(τ − τ1) (30 %); the velocity drive
ż = c cos τ (15 %). Asserted as above, and the event counters (steps, rejected, events,
stick_to_slip, slip_to_stick; event_trials for the lumped model) and every row's event
and stick flag equal. Measured on 360 scenes (seeds 101-104 and the first 100 of
2001-2003): the lumped model bit for bit, rejections and events included; the modal
model without events 4.0e-14 in the state; with located events 2.5e-12 (τ included):
the event locator stops its Illinois iterations at b − a ≤ 1e-12 max(1, τ), and where
inside that tolerance depends on round-off, which also changes the count of its trials
by ±2 (so event_trials is not compared for the modal model). Asserted:
:data:`EVENT_STATE_RTOL` = 10× that.

The 1-D FE model on its banded operators (:func:`draw_fe`): the extended domain with the
model ``fe``, 4..32 cells, P1 or P2, lumped or consistent mass, the wall reaction or eq.
(9) for p, and the schemes ``be``, ``sdirk2``, ``bdf2``, against the Python (PETSc) FE
coupler. Measured on 160 scenes (the first 8 of seeds 301-320): the same status, step
times and milestones, events, stick flags and counters (event_trials but in 5 scenes, by
±2 as for the modal model); the state (τ included) to 3.6e-12 with located events and to
1.6e-12 without (bdf2, P2, 32 cells: the band LU without pivoting against PETSc's LU);
F and the friction force within :func:`friction_excess`'s bound. Asserted:
:data:`FE_STATE_RTOL` = 10× the worst.

The thermal-contact options (:func:`draw_walls`: a numeric ``heat_partition``,
``Bi_contact`` as a number, table or formula, ``Bi_gap_law``, conducting walls, perfect
contact) on the extended and the FE domains, held to the same bounds, with the wall
ledger (to the state's bound) and the secant iterations of h(p) (to
:data:`EXCHANGE_ITERATIONS_ATOL`) compared too. Measured on 240 reduced scenes (seeds
401-408 × 30) and 64 FE scenes (501-508 × 8), 88 of them with conducting walls (44 in
perfect contact): the same statuses, steps, events and counters everywhere (295
completed, 7 stopped as too large a step, 2 raised: a scene whose event location meets
a body or secant failure raises on both engines alike); the lumped model bit for bit,
ledger and iterations included; the modal model's state 5.8e-14 without and 8.3e-14
with located events, the FE model's 3.4e-12 and 6.5e-13; the ledgers 4.3e-14 (modal)
and 1.5e-12 (FE) relative. (Before the conducting walls were drawn, seeds 401-408 gave
2.9e-12 for the modal model with events.)

Contact that opens, on the FE loop (:func:`draw_fe_contact`): the FE scenes above with
θ0 = a + b x, walls at h_T = h0 + h1 H(τ − τ1) and Bi_gap ∈ U(0, 10), so that the plate
leaves the walls (and comes back) with another exchange while open. The kernel locates
the contact loss and closure and runs the open phase itself: no step is handed to the
Python engine (``handed_over``). Measured on 160 scenes (the first 8 of seeds 401-420:
123 with an open phase, 44 losses, 57 closures; 20 stop, step too large, alike in both
engines): the same status, steps, events, every row's event, stick and contact flag,
the counters (event_trials not compared); the state (τ included) to 1.4e-11 (sdirk2,
P2, consistent mass, Bi = 0.34, Bi_gap = 5.3: the located events' instants differ
inside the locator's tolerance, and the kink from Bi to Bi_gap carries that on).
Asserted: :data:`FE_CONTACT_STATE_RTOL` = 10× the worst.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest

from fe_frog.config.scene import Scene
from fe_frog.engine.coupler import RunStopped
from fe_frog.models import make_coupler
from fe_frog.models.compiled import CompiledCoupler
from fe_frog.physics.body import StepTooLarge

COLUMNS = ("tau", "z", "zdot", "p", "theta_wall", "F", "friction_force", "energy_residual")
STATE = [COLUMNS.index(k) for k in ("z", "zdot", "p", "theta_wall", "energy_residual")]
STATE_RTOL = 4e-12  #: asserted for the modal model's state (measured: 6.3e-14)
#: asserted for the modal model's state with located stick/slip events (τ included):
#: measured 2.5e-12 on 360 scenes (seeds 101-104 and the first 100 of 2001-2003), the
#: event locator's own tolerance (b - a <= 1e-12 max(1, τ)) on where its iterations stop;
#: without events the extended domain measured 4.0e-14 (STATE_RTOL above)
EVENT_STATE_RTOL = 2.5e-11
#: asserted for the FE model's state (τ included) on the compiled loop against the PETSc
#: coupler: measured 3.6e-12 on 160 scenes (the first 8 of seeds 301-320, module docstring)
FE_STATE_RTOL = 3.6e-11
#: asserted for the FE model's state (τ included) with opening contact: measured 1.4e-11
#: on 160 scenes (the first 8 of seeds 401-420, module docstring)
FE_CONTACT_STATE_RTOL = 1.4e-10
#: the counters both engines must agree on exactly
COUNTERS = ("steps", "rejected", "events", "event_trials", "stick_to_slip", "slip_to_stick",
            "contact_loss", "contact_closure")  # fmt: skip
SCENES_PER_SEED = 15  #: ≈ 0.7 s of CPU per seed
#: the h(p) / h(gap) secant iterations of a run on both engines (draw_walls): measured to
#: differ by at most 8 (0.65 %; modal and FE only) on 304 scenes (seeds 401-408 × 30 and
#: 501-508 × 8)
EXCHANGE_ITERATIONS_ATOL = 70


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


def draw_features(rng: np.random.Generator) -> dict:
    """A scene of the extended domain: draw()'s, with the features below."""
    kw = draw(rng)
    kw["scheme"] = str(rng.choice(["be", "sdirk2", "bdf2", "etd1", "etd2"]))
    u = rng.random(4)
    if u[0] < 0.5:
        kw["friction"] = "set-valued"
    if u[1] < 0.3:
        kw.update(adaptive=True, scheme="sdirk2", rtol=float(10 ** rng.uniform(-5, -2)),
                  dt_max=0.5)  # fmt: skip
    if u[2] < 0.3:
        a, b, w = rng.uniform(0.5, 1.5), rng.uniform(0.0, 0.3), rng.uniform(0.5, 3.0)
        kw["h_F"] = f"{a:.3f}*(1 + {b:.3f}*sin({w:.3f}*tau))"
        # (h_T > 0: with θ0 = 0 and h_T = 0 the plate has p = 0 up to round-off, whose
        # sign then decides the body stage in either engine)
        kw["h_T"] = f"1 + 0.2*heaviside(tau - {rng.uniform(0, 4):.3f})"
    if u[3] < 0.15:
        kw.update(drive="velocity", zdot_drive=f"{rng.uniform(0.05, 1):.3f}*cos(tau)")
    # (no contact loss and closure here: on walls h_T = 2 cos(w τ) with Bi_gap < Bi about
    # 1 scene in 70 chatters at a grazing contact, loss and closure alternating at
    # dt ~ 1e-20 without end, in both engines alike: a property of the coupler's contact
    # events, not of the loop. test_compiled_events.py compares chosen contact scenes;
    # draw_fe_contact draws FE scenes that open on monotone wall loads.)
    return kw


def draw_fe(rng: np.random.Generator) -> dict:
    """A scene of the FE model on the extended domain (draw_features' with the FE keys)."""
    kw = draw_features(rng)
    del kw["modes"]
    kw.update(model="fe", cells=int(rng.integers(4, 33)), degree=int(rng.integers(1, 3)),
              mass=str(rng.choice(["lumped", "consistent"])),
              pressure=str(rng.choice(["reaction", "eq9"])))  # fmt: skip
    if kw["scheme"] in ("etd1", "etd2"):  # no exponential heat step for the FE model
        kw["scheme"] = str(rng.choice(["be", "sdirk2", "bdf2"]))
    return kw


def draw_walls(rng: np.random.Generator, fe: bool = False) -> dict:
    """A scene of the extended (or FE) domain with the thermal-contact options.

    ``heat_partition`` U(0.3, 1) (70 %); ``Bi_contact`` none, a number U(0.5, 10), a
    table of 2..4 rows or a formula a + b p^c (a quarter each); ``Bi_gap_law`` k/(g + g_r)
    (30 %; it acts only while the contact is open, see draw_features); at least one
    option. Conducting walls (30 %): λ U(20, 80) W/(m K), a U(5e-6, 3e-5) m²/s, thickness
    U(5, 20) mm, 4..16 cells, half of them in perfect contact (``heat_partition =
    "contact"``, no ``Bi_contact``, fixed steps: see below), plate and walls from 0.5
    (from θ0 = 0 against cold walls p starts at 0 and round-off decides a contact loss),
    a scheme with a layer stage.
    """
    kw = draw_fe(rng) if fe else draw_features(rng)
    u = rng.random(3)
    if u[0] < 0.7:
        kw["heat_partition"] = float(rng.uniform(0.3, 1.0))
    kind = int(rng.integers(0, 4))
    if kind == 1:
        kw["Bi_contact"] = float(rng.uniform(0.5, 10.0))
    elif kind == 2:
        rows = int(rng.integers(2, 5))
        xs = np.cumsum(rng.uniform(0.2, 2.0, rows)) - 0.2
        kw["Bi_contact"] = [[float(x), float(h)] for x, h in
                            zip(xs, rng.uniform(0.5, 10.0, rows), strict=True)]  # fmt: skip
    elif kind == 3:
        a, b, c = rng.uniform(0.5, 3.0), rng.uniform(0.0, 4.0), rng.uniform(0.5, 1.5)
        kw["Bi_contact"] = f"{a:.3f} + {b:.3f}*p**{c:.3f}"
    if u[1] < 0.3:
        kw["Bi_gap_law"] = f"{rng.uniform(0.1, 1.0):.3f}/(g + {rng.uniform(0.05, 0.5):.3f})"
    if kind == 0 and "heat_partition" not in kw and "Bi_gap_law" not in kw:
        kw["heat_partition"] = float(rng.uniform(0.3, 1.0))
    if u[2] < 0.3:
        kw.update(wall="conducting", wall_lambda=float(rng.uniform(20.0, 80.0)),
                  wall_a=float(rng.uniform(5e-6, 3e-5)),
                  wall_thickness=float(rng.uniform(0.005, 0.02)),
                  wall_cells=int(rng.integers(4, 17)), theta0=0.5, wall_theta0=0.5)  # fmt: skip
        if rng.random() < 0.5:
            kw["heat_partition"] = "contact"
            kw.pop("Bi_contact", None)
            # fixed steps: the perfect-contact algebra (Walls.affine) divides by the layer's
            # unit response U ∝ dt, f0 = (t0 − S)/U with t0 ≈ S, so at the 1e-8 steps the
            # controller takes where ż crosses 0 it turns the dot products' ulps into 1e-10
            # of θ(±1) in either engine (not propagated: z, ż, p agree to 2.5e-14)
            for key in ("adaptive", "rtol", "dt_max"):
                kw.pop(key, None)
        if kw["scheme"] in ("etd1", "etd2"):  # the layer has no exponential step
            kw["scheme"] = str(rng.choice(["be", "sdirk2", "bdf2"]))
    return kw


def draw_faces(rng: np.random.Generator, fe: bool = False) -> dict:
    """A scene of :func:`draw_walls` with a right wall of its own (``wall_right``).

    The right wall: the other kind of wall (40 %); ``heat_partition`` U(0.3, 1) (60 %), or
    ``"contact"`` for a conducting one (25 %, not when the left's ``Bi_contact`` would be
    inherited; fixed steps then, as for the left); ``Bi_contact`` a number U(0.5, 10), a
    table of 2 rows or a formula a + b p (70 %, a third each); ``Bi_gap_law`` a table of 2
    rows (30 %); a conducting one λ U(20, 80), a U(5e-6, 3e-5), 5..20 mm, 4..16 cells,
    from θ 0.5 (and the plate from 0.5), with a scheme that has a layer stage.
    """
    kw = draw_walls(rng, fe)
    left = kw.get("wall", "sink")
    u = rng.random(6)
    kind = ("conducting" if left == "sink" else "sink") if u[0] < 0.4 else left
    wr: dict = {"wall": kind}
    if u[1] < 0.6:
        wr["heat_partition"] = float(rng.uniform(0.3, 1.0))
    law = int(rng.integers(0, 3))
    if u[2] < 0.7 and law == 0:
        wr["Bi_contact"] = float(rng.uniform(0.5, 10.0))
    elif u[2] < 0.7 and law == 1:
        wr["Bi_contact"] = [[0.0, float(rng.uniform(0.5, 5.0))],
                            [float(rng.uniform(0.5, 3.0)), float(rng.uniform(0.5, 10.0))]]
    elif u[2] < 0.7:
        wr["Bi_contact"] = f"{rng.uniform(0.5, 3.0):.3f} + {rng.uniform(0.0, 4.0):.3f}*p"
    if u[3] < 0.3:
        wr["Bi_gap_law"] = [[0.0, float(rng.uniform(0.5, 5.0))],
                            [float(rng.uniform(0.1, 1.0)), float(rng.uniform(0.1, 2.0))]]
    if kind == "conducting":
        if kind != left:
            wr.update(wall_lambda=float(rng.uniform(20.0, 80.0)),
                      wall_a=float(rng.uniform(5e-6, 3e-5)),
                      wall_thickness=float(rng.uniform(0.005, 0.02)),
                      wall_cells=int(rng.integers(4, 17)))  # fmt: skip
        wr["wall_theta0"] = 0.5
        kw["theta0"] = 0.5
        inherits = "Bi_contact" in kw  # (not a layer key: inherited by either kind)
        contact = left == "conducting" and kw.get("heat_partition") == "contact"
        if u[4] < 0.25 and not inherits:
            wr["heat_partition"] = "contact"
            wr.pop("Bi_contact", None)
            contact = True
        elif contact and kind == left and "heat_partition" not in wr:
            wr.pop("Bi_contact", None)  # the left's perfect contact, inherited
        if contact:  # fixed steps (draw_walls)
            for key in ("adaptive", "rtol", "dt_max"):
                kw.pop(key, None)
        if kw["scheme"] in ("etd1", "etd2"):  # the layer has no exponential step
            kw["scheme"] = str(rng.choice(["be", "sdirk2", "bdf2"]))
    kw["wall_right"] = wr
    return kw


def draw_fe_contact(rng: np.random.Generator) -> dict:
    """A scene of draw_fe's domain whose contact opens (and may close again).

    θ0 = a + b x (a ∈ U(−1, 1), b ∈ U(−0.3, 0.3): not even in x), walls at
    h_T = h0 + h1 H(τ − τ1) (h0 ∈ U(−1, 0.5), h1 ∈ U(−1.5, 1.5), τ1 ∈ U(1, 6)), and the gap's
    Biot number Bi_gap ∈ U(0, 10), another than Bi.
    """
    kw = draw_fe(rng)
    a, b = rng.uniform(-1.0, 1.0), rng.uniform(-0.3, 0.3)
    h0, h1, t1 = rng.uniform(-1.0, 0.5), rng.uniform(-1.5, 1.5), rng.uniform(1.0, 6.0)
    kw.update(theta0=f"{a:.3f} + {b:.3f}*x", h_T=f"{h0:.3f} + {h1:.3f}*heaviside(tau - {t1:.3f})",
              Bi_gap=float(rng.uniform(0.0, 10.0)))  # fmt: skip
    return kw


def run(engine: str, kw: dict):
    """(rows of every accepted step, milestones, status, the coupler) on one engine."""
    model = make_coupler(MPI.COMM_SELF, Scene.from_dict({**kw, "engine": engine}))
    assert isinstance(model, CompiledCoupler) == (engine == "compiled")
    rows, milestones, status = [], [], "completed"
    try:
        for info in model.evolve():
            rows.append([getattr(info, k) for k in COLUMNS])
            milestones.append((info.milestone, info.event, info.stick, info.contact))
    except RunStopped as exc:
        status = exc.status
    except StepTooLarge:  # a failed trial inside an event location: Python raises (both)
        status = "raised"
    return np.array(rows, dtype=float).reshape(-1, len(COLUMNS)), milestones, status, model


def state_difference(a: np.ndarray, b: np.ndarray, with_tau: bool = False) -> float:
    """Largest difference of the state columns relative to each column's size (the energy
    residual, already relative, absolutely); ``with_tau``: τ too."""
    if a.size == 0:
        return 0.0
    cols = [0, *STATE] if with_tau else STATE
    a, b = a[:, cols], b[:, cols]
    scale = np.maximum(np.abs(a).max(axis=0), 1e-300)
    scale[-1] = 1.0
    return float((np.abs(a - b).max(axis=0) / scale).max())


def friction_excess(a: np.ndarray, b: np.ndarray, model) -> float:
    """How far F and ε1 F p differ beyond what ż's and p's differences make of them (≤ 0)."""
    if a.size == 0:
        return 0.0
    zd, F, p, ff = (COLUMNS.index(k) for k in ("zdot", "F", "p", "friction_force"))
    slope = np.array([model.scene.friction.value_and_slope(w)[1] for w in a[:, zd]])
    bound_F = 2.0 * np.abs(slope) * np.abs(a[:, zd] - b[:, zd]) + STATE_RTOL * np.abs(a[:, F]).max()
    dF = np.abs(a[:, F] - b[:, F])
    dp = np.abs(a[:, p] - b[:, p])
    bound_ff = 2.0 * model.eps1 * (np.abs(a[:, p]) * bound_F + np.abs(a[:, F]) * dp)
    bound_ff += STATE_RTOL * np.abs(a[:, ff]).max()
    dff = np.abs(a[:, ff] - b[:, ff])
    return float(max((dF - bound_F).max(), (dff - bound_ff).max()))


def compare(seed: int, n: int, features: bool = False, fe: bool = False, walls: bool = False,
            contact: bool = False, faces: bool = False) -> list[str]:  # fmt: skip
    """The scenes of one seed on which the engines disagree beyond today's agreement.

    ``fe``: the scenes of :func:`draw_fe` (``features`` then does not matter); ``walls``:
    those of :func:`draw_walls` (of the extended or the FE domain), the wall ledger and
    the h(p) iterations compared too; ``contact``: those of :func:`draw_fe_contact`;
    ``faces`` (with ``walls``): those of :func:`draw_faces`.
    """
    rng = np.random.default_rng(seed)
    bad = []
    for _ in range(n):
        if walls:
            kw = draw_faces(rng, fe) if faces else draw_walls(rng, fe)
        elif contact:
            kw = draw_fe_contact(rng)
        else:
            kw = draw_fe(rng) if fe else draw_features(rng) if features else draw(rng)
        a, ma, sa, pa = run("python", kw)
        b, mb, sb, pb = run("compiled", kw)
        if contact and pb.handed_over:
            bad.append(f"{kw}: {pb.handed_over} steps handed to the Python engine")
        # located events move the step times by round-off (modal, fe): then τ is state
        events = contact or (kw.get("friction") == "set-valued" and kw["model"] != "lumped")
        events = events or (walls and pa.counters.events > 0 and kw["model"] != "lumped")
        rtol = (FE_CONTACT_STATE_RTOL if contact else FE_STATE_RTOL if fe
                else EVENT_STATE_RTOL if events else STATE_RTOL)  # fmt: skip
        same_t = a.shape == b.shape and (
            np.array_equal(a[:, 0], b[:, 0])
            or (events and np.abs(a[:, 0] - b[:, 0]).max() <= rtol * kw["tau_end"])
        )
        # the Illinois iterations of a located event stop on round-off (b - a <= tol, or
        # φ = 0 exactly): their count is the same for the lumped model only
        keys = [k for k in COUNTERS if k != "event_trials" or kw["model"] == "lumped"]
        counts = [[getattr(p.counters, k) for k in keys] for p in (pa, pb)]
        if sa != sb or not same_t or ma != mb or counts[0] != counts[1]:
            bad.append(f"{kw}: {sa} after {a.shape[0]} steps, compiled {sb} after {b.shape[0]}")
            continue
        if walls and (why := ledger_difference(pa, pb, kw["model"] == "lumped", rtol)):
            bad.append(f"{kw}: {why}")
        if kw["model"] == "lumped":
            if not (np.array_equal(a, b) and np.array_equal(pa.now.theta, pb.now.theta)):
                bad.append(f"{kw}: lumped not bit for bit")
            continue
        if (rel := state_difference(a, b, with_tau=events)) > rtol:
            bad.append(f"{kw}: the state differs by {rel:.3g} > {rtol:g}")
        if (excess := friction_excess(a, b, pa)) > 0.0:
            bad.append(f"{kw}: F or the friction force beyond its bound by {excess:.3g}")
    return bad


def ledger_difference(pa, pb, exact: bool, rtol: float) -> str | None:
    """Why the wall ledgers and secant iterations of two runs differ (None: they agree).

    ``exact``: bit for bit; else the ledger to ``rtol`` of each total (at least 1) and the
    iterations to :data:`EXCHANGE_ITERATIONS_ATOL` (round-off decides a last iteration
    now and then, and the number of an event locator's trials).
    """
    wa, wb = pa.walls_balance(), pb.walls_balance()
    xa, xb = (p.counters.extra.get("exchange_iterations") for p in (pa, pb))
    keys = ("friction_heat", "into_walls", "plate_heat_change", "into_right_wall",
            "far_side_inflow_right")  # fmt: skip
    for k in (k for k in keys if k in wa):
        if exact and wa[k] != wb[k]:
            return f"{k} not bit for bit"
        if abs(wa[k] - wb[k]) > rtol * max(1.0, abs(wa[k])):
            return f"{k} differs by {abs(wa[k] - wb[k]):.3g}"
    if (xa is None) != (xb is None) or (exact and xa != xb):
        return f"exchange iterations {xa} against {xb}"
    if xa is not None and abs(xa - xb) > EXCHANGE_ITERATIONS_ATOL:
        return f"exchange iterations {xa} against {xb}"
    return None


@pytest.mark.parametrize("seed", range(1, 7))
def test_the_compiled_loop_agrees_with_the_python_coupler_on_random_scenes(seed):
    assert compare(seed, SCENES_PER_SEED) == []


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(1001, 1007))
def test_the_compiled_loop_agrees_on_many_random_scenes(seed):
    assert compare(seed, 300) == []


@pytest.mark.parametrize("seed", range(101, 105))
def test_events_adaptivity_and_formulas_agree_on_random_scenes(seed):
    assert compare(seed, SCENES_PER_SEED, features=True) == []


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2001, 2005))
def test_events_adaptivity_and_formulas_agree_on_many_random_scenes(seed):
    assert compare(seed, 200, features=True) == []


@pytest.mark.parametrize("seed", range(301, 305))
def test_the_compiled_fe_loop_agrees_with_the_petsc_coupler_on_random_scenes(seed):
    assert compare(seed, 8, fe=True) == []


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3001, 3005))
def test_the_compiled_fe_loop_agrees_on_many_random_scenes(seed):
    assert compare(seed, 50, fe=True) == []


@pytest.mark.parametrize("seed", range(401, 405))
def test_opening_contact_on_the_compiled_fe_loop_agrees_on_random_scenes(seed):
    assert compare(seed, 8, contact=True) == []


@pytest.mark.parametrize("seed", range(401, 405))
def test_the_wall_options_agree_on_random_scenes(seed):
    assert compare(seed, SCENES_PER_SEED, walls=True) == []


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(4001, 4005))
def test_opening_contact_on_the_compiled_fe_loop_agrees_on_many_random_scenes(seed):
    assert compare(seed, 50, contact=True) == []


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(4001, 4005))
def test_the_wall_options_agree_on_many_random_scenes(seed):
    assert compare(seed, 100, walls=True) == []


@pytest.mark.parametrize("seed", range(501, 503))
def test_the_wall_options_on_the_compiled_fe_loop_agree_on_random_scenes(seed):
    assert compare(seed, 8, fe=True, walls=True) == []


def test_the_checks_see_a_difference_beyond_the_bounds():
    # 1e-10 in p, or in F with ż the same on both engines, is caught; nothing is not
    rng = np.random.default_rng(0)
    a = rng.uniform(-1.0, 1.0, (50, len(COLUMNS)))
    model = make_coupler(MPI.COMM_SELF, Scene.from_dict({"model": "lumped", "engine": "python"}))
    assert state_difference(a, a) == 0.0 and friction_excess(a, a, model) <= 0.0
    b = a.copy()
    b[7, COLUMNS.index("p")] += 1e-10
    assert state_difference(a, b) > STATE_RTOL
    c = a.copy()
    c[7, COLUMNS.index("F")] += 1e-10
    assert state_difference(a, c) == 0.0 and friction_excess(a, c, model) > 0.0


@pytest.mark.parametrize("seed", range(451, 455))
def test_walls_that_differ_agree_on_random_scenes(seed):
    assert compare(seed, SCENES_PER_SEED, walls=True, faces=True) == []


@pytest.mark.parametrize("seed", range(551, 553))
def test_walls_that_differ_on_the_fe_loop_agree_on_random_scenes(seed):
    assert compare(seed, 8, walls=True, fe=True, faces=True) == []
