"""The time loop of the reduced models, compiled from C (``engine = "compiled"``).

The Python :class:`~fe_frog.engine.coupler.Coupler` costs about 20 µs per implicit stage
whatever the heat model: the stage bookkeeping, the body's Newton and the friction law
run in the interpreter (``benchmarks/profile_reduced.py``). For the diagonal heat models
(modal, lumped) every stage is a few dozen floating-point operations, so the same
algorithm in C (``loop.c``, next to this module) runs at a few hundred nanoseconds per
stage.

This module is that algorithm, not an approximation of it: the same stages (backward
Euler, SDIRK2, variable-step BDF2 with its backward-Euler start, and the exponential
schemes etd1/etd2; the resolvent and exponential heat stages of
:mod:`fe_frog.models.base`), the same
safeguarded Newton of :meth:`fe_frog.physics.body.RigidBody.solve_stage` on the coupled body
stage, the same maximum-principle monitor with the backward-Euler redo, the same
compensated energy sums, milestones, runaway and step-too-large diagnoses. It gives the
Python coupler's results to round-off (``tests/test_compiled.py``).

What it covers is what a fast parameter study needs, and a scene asking for more is
rejected with the reason (:func:`unsupported`): every scheme (``be``, ``bdf2``,
``sdirk2``, ``etd1``, ``etd2``), fixed steps or the adaptive controller (SDIRK2's embedded
estimate, rejections, the level ladder), regularized or set-valued friction (exact stick,
located stick/slip events, the mode switches and the event counters) with the Stribeck
(43) or Coulomb law, the force or the velocity drive, implicit coupling, and loads that
are constants, ``"step"`` or formulas (as programs, :mod:`fe_frog.cloop.loadcode`), and
the thermal-contact options (``loop_walls.c``, :mod:`.compiled_walls`). The
multistep history (the previous θ and scalars and ``Coupler.dt_prev``), the mode and
``Coupler.dt_next`` go into every kernel call and come back out of it.

Between output milestones the loop runs compiled; at each milestone it hands the
accepted steps back as :class:`~fe_frog.engine.coupler.StepInfo`, and the coupler's state
(``state()``, checkpoints, restart) is the Python coupler's own.

The 1-D FE model runs on the same loop (:class:`fe_frog.models.fe.banded.CompiledFrogSlider1D`, a
subclass that only swaps the kernel: ``loop_banded.c``'s ``fe_frog_run_banded``). In 1-D
the assembled DOLFINx heat operators are banded once the dofs are sorted along x (P1:
tridiagonal, P2: pentadiagonal); their entries are taken once from the PETSc matrices,
with the wall vector b, the heat integral and the pressure as a weight vector s (the wall
reaction, p = s·Θ), and the stage keeps the affine split Θ = Θ_hom + g Θ_unit over band
LU factorizations of (M + c Kt), made once per distinct c and cached in the kernel. The
schemes are ``be``, ``sdirk2`` and ``bdf2`` (events, adaptivity, formula loads as here:
``loop.c``'s one ``run_loop``); the limits of the scene are the same (the
capabilities of :mod:`fe_frog.config.capabilities`), so ``engine = "auto"`` takes it for
``model = "fe"`` wherever they allow, and ``engine = "python"`` keeps the PETSc loop. The
whole system is on every rank (the redundant small-system path: no collective per step);
at each milestone Θ is copied into the DOLFINx Function and the fields are written
through DOLFINx. ``tests/test_compiled_fe.py`` holds it to the PETSc loop to round-off.
A subclass sets :meth:`CompiledCoupler._model_arrays`, :meth:`CompiledCoupler._row_count`
and :meth:`CompiledCoupler._kernel`; everything else is shared.

Unilateral contact (the default) runs here too, for both kernels: the located contact
loss and closure and the open phase are in ``loop.c`` (the FE model's open stage on its
own operator K + Bi_gap B, ``loop_banded.c``). A step the loop cannot take it hands to
the Python engine (status HANDOVER; counted in :attr:`CompiledCoupler.handed_over` and
the summary's ``stepping.handed_over``).

The loop is built with cffi and the system C compiler, the same tools DOLFINx's form
JIT uses, when the package is installed, and on first use where it was not (kept in
:func:`cache_dir`, ``$FE_FROG_CACHE``, default ``$XDG_CACHE_HOME/fe_frog``); see
:mod:`fe_frog.cloop.build`. The layouts of the arrays it shares with this module come
from :mod:`fe_frog.cloop.layout`. Where it cannot be built, ``engine = "auto"``
falls back to the Python loop and says why in the summary; ``engine = "compiled"`` is an
error. Both are decided on every rank alike (:mod:`fe_frog.config.capabilities`).
"""

from __future__ import annotations

import math

import numpy as np

from fe_frog.cloop import build as cloop
from fe_frog.cloop import layout as loop_layout
from fe_frog.cloop.build import CFLAGS, SOURCE, cache_dir
from fe_frog.cloop.layout import SNAPSHOT_SCALARS as _SNAPSHOT_SCALARS
from fe_frog.cloop.loadcode import load_program
from fe_frog.config.capabilities import check_supported, unsupported
from fe_frog.config.scene import Scene
from fe_frog.core.parameters import ParameterError
from fe_frog.engine.coupler import MP_RTOL, Coupler, RunStopped, StepInfo
from fe_frog.engine.timestepping import SDIRK2
from fe_frog.models.compiled_walls import (
    faces_arrays,
    walls_bounds,
    walls_columns,
    walls_control,
    walls_layers,
    walls_prm,
    walls_restore,
    walls_rewind,
    walls_start,
    walls_sync,
)
from fe_frog.physics.body import D_MIN, StepTooLarge

__all__ = [
    "CFLAGS", "SOURCE", "CompiledCoupler", "available", "cache_dir", "check_supported",
    "out_row", "unavailable_reason", "unsupported",
]  # fmt: skip

#: scheme codes of the kernel
_SCHEMES = loop_layout.index(loop_layout.SCHEMES)
#: status codes of the kernel
OK, MILESTONE, FULL, DONE, STEP_TOO_LARGE, RUNAWAY, NON_FINITE, DT_UNDERFLOW, HANDOVER = (
    loop_layout.STATUS.index(name)
    for name in ("OK", "MILESTONE", "FULL", "DONE", "STEP_TOO_LARGE", "RUNAWAY", "NON_FINITE",
                 "DT_UNDERFLOW", "HANDOVER")
)  # fmt: skip
_ROWS = loop_layout.ROWS  #: steps handed back per kernel call at most
#: ... by the diagonal models' loop: its row buffers are allocated per coupler, and fresh
#: memory costs a page fault per 4 KiB on first touch (1.9 MB of 4096 rows at 32 modes:
#: 5-6 ms on the test machine, as much as the 20 000 steps of the error estimate's
#: companions take in C); a further call per 1024 steps costs some 20 µs
ROWS_DIAGONAL = 1024
#: {name: index} of the kernel's arrays and codes (one table: loop_layout)
_PRM, _LP, _CTL, _CNT, _RES, _OUT, _SB, _BODY = (
    loop_layout.index(t)
    for t in (loop_layout.PRM, loop_layout.LP, loop_layout.CTL, loop_layout.CNT, loop_layout.RES,
              loop_layout.OUT, loop_layout.SBUF, loop_layout.BODY_CODES)
)  # fmt: skip
_NS = len(_SNAPSHOT_SCALARS)
#: the Counters the kernel counts besides steps and redos
_EVENT_COUNTERS = ("rejected", "events", "event_trials", "stick_to_slip", "slip_to_stick",
                   "contact_loss", "contact_closure")  # fmt: skip
_STICK, _EVENT, _OPEN, _GAP = _OUT["stick"], _OUT["event"], _OUT["open"], _OUT["gap"]
#: loop.c locates contact loss and closure itself (False: it hands those steps to Python)
CONTACT_EVENTS = True
#: StepInfo.event of a row's event code
_EVENT_NAMES = [None, *loop_layout.EVENTS[1:]]


def available(comm=None) -> bool:
    """True when the compiled loop is installed or can be built (on every rank of ``comm``).

    Collective on ``comm`` (see :func:`fe_frog.cloop.build.load`).
    """
    return cloop.load(comm)[0] is not None


def unavailable_reason(comm=None) -> str:
    """Why :func:`available` is False (collective on ``comm``, as :func:`available`)."""
    return cloop.load(comm)[1] or "the compiled loop is available"


def out_row(info: StepInfo) -> np.ndarray:
    """A :class:`~fe_frog.engine.coupler.StepInfo` as one row of the kernel's OUT columns."""
    row = dict.fromkeys(loop_layout.OUT, 0.0)
    row.update((k, float(getattr(info, k))) for k in loop_layout.OUT[:10])
    row.update(milestone=float(info.milestone), stick=float(info.stick),
               event=float(loop_layout.EVENTS.index(info.event or "none")),
               open=0.0 if info.contact else 1.0, gap=info.gap)  # fmt: skip
    return np.array([[row[k] for k in loop_layout.OUT]])


class CompiledCoupler(Coupler):
    """A :class:`~fe_frog.engine.coupler.Coupler` whose :meth:`evolve` runs compiled.

    Everything else (the initial state, ``info``, ``state``/``set_state``, checkpoints,
    ``describe``) is the Python coupler's, on the same diagonal backend.
    """

    def __init__(self, comm, scene: Scene, thermal) -> None:
        check_supported(scene.values)
        lib, reason = cloop.load(comm)  # collective: the same outcome on every rank
        if lib is None:
            raise ParameterError("engine = 'compiled': " + reason)
        super().__init__(comm, scene, thermal)
        self._ffi, self._lib = lib
        v = scene.values
        fr = scene.friction
        law = fr.law
        lp = dict.fromkeys(loop_layout.LP, 0.0)
        lp["kind"] = float(loop_layout.LAWS.index(law.name))
        if law.name == "coulomb":
            lp["F0"] = law.fc
        else:
            lp.update(F0=law.F0, fmin=law.fmin, b1=law.b1, b2=law.b2, b3=law.b3, vmin=law.vmin,
                      f_vmin=law._f_at_vmin)  # fmt: skip
        # the loads (and a velocity drive): kind, value, and a formula's program in code
        loads, code = {}, []
        keys = ["h_T", "h_F"] + (["zdot_drive"] if self.velocity_drive is not None else [])
        for key in keys:
            (kind, value, prog), _ = load_program(key, v[key])
            if prog:
                value = float(len(code))
                code.extend(prog)
            loads[key] = (kind, value)
        drive = loads.get("zdot_drive", (-1.0, 0.0))  # kind < 0: the force drive
        ctrl = self.controller
        prm = {
            "Bi": self.Bi, "gamma": self.gamma, "eps1": self.eps1, "m0": self.m0,
            "vstar": fr.v_star, "eps0": fr.eps0, "runaway_p": self.runaway_p, "mp_rtol": MP_RTOL,
            "hT_kind": loads["h_T"][0], "hT_value": loads["h_T"][1],
            "hF_kind": loads["h_F"][0], "hF_value": loads["h_F"][1],
            "sdirk2_gamma": SDIRK2.gamma, "d_min": D_MIN,
            "friction_mode": float(loop_layout.FRICTION_MODES.index(fr.mode)),
            "set_valued": float(self.set_valued), "drive_kind": drive[0],
            "drive_value": drive[1], "unilateral": float(self.unilateral),
            "adaptive": float(self.adaptive), "rtol": self.rtol, "atol": self.atol,
            "Bi_gap": self.Bi_gap, "contact_events": float(self._kernel_contact),
            "dt_max": ctrl.dt_max, "per_octave": ctrl.per_octave, "safety": ctrl.safety,
            "fac_min": ctrl.fac_min, "fac_max": ctrl.fac_max, "exponent": ctrl.exponent,
        }  # fmt: skip
        faces = self._faces_arrays() if self.walls is not None and self.walls.right else None
        # the wall model (loop_walls.c; a wall model per face: loop_faces.c)
        prm.update(walls_prm(self.walls, v, code, faces))
        prm["slots"] = float(getattr(thermal, "K", 1))  # flux slots of a diagonal vector
        self._code = np.array([*code, 0.0, 0.0])  # never empty
        self._lp = np.array([lp[k] for k in loop_layout.LP])
        self._prm = np.array([prm[k] for k in loop_layout.PRM])
        self._arrays = self._model_arrays()
        self._scheme = _SCHEMES[v["scheme"]]
        n = thermal.vector().size
        self._rows = self._row_count(n)
        # zeros and NaN: what a kernel does not write (loop_banded.c: stick, event, the
        # state after mp_hi) reads as no stick, no event, not carried (see _rewind)
        self._out = np.zeros((self._rows, len(loop_layout.OUT)))
        self._sbuf = np.full((self._rows, n + len(loop_layout.SBUF) + walls_columns(self)),
                             np.nan)  # fmt: skip
        self._res = np.zeros(len(loop_layout.RES))
        self._cnt = np.zeros(len(loop_layout.CNT), dtype=np.int64)
        #: steps the Python engine took for the loop (a hand-over, see :meth:`evolve`)
        self.handed_over = 0

    def _model_arrays(self) -> tuple:
        """The heat model's arrays the kernel reads (diagonal: λ, β, the p and wall weights)."""
        th = self.th
        return tuple(np.ascontiguousarray(a, dtype=float) for a in (th.lam, th.beta, th.sx, th.wx))

    def _faces_arrays(self) -> np.ndarray:
        """The right face's arrays the kernel reads (walls that differ, ``wall_right``)."""
        return faces_arrays(self.th)

    def _row_count(self, n: int) -> int:
        """Steps handed back per kernel call at most, for a state of n entries."""
        return min(_ROWS, ROWS_DIAGONAL)

    def _kernel(self, x_now, x_prev, Sn, Sp, ctl, mp, cnt, out, sbuf, res):
        """The kernel call of one stretch of steps on these arrays, as a function of nothing."""
        phi = np.ascontiguousarray(self.th._Phi, dtype=float)  # the error norm's points
        self._phi = phi  # outlives the call
        args = self._pointers(x_now, x_prev, Sn, Sp, ctl, mp, cnt, *self._arrays, self._prm,
                              self._lp, phi, self._code, out, sbuf, res)  # fmt: skip
        run, n, rows, nphi = self._lib.fe_frog_run, x_now.size, self._rows, phi.shape[0]
        return lambda: run(args[0], args[1], n, *args[2:14], nphi, args[14], args[15], rows,
                           args[16], args[17])  # fmt: skip

    def _pointers(self, *arrays) -> list:
        """C pointers to the (contiguous) arrays; the arrays must outlive the call."""
        fb = self._ffi.from_buffer
        return [fb("int64_t[]" if a.dtype == np.int64 else "double[]", a) for a in arrays]

    def describe(self) -> dict:  # noqa: D102
        d = super().describe()
        d["engine"] = "compiled (C, cffi): the Python coupler's algorithm"
        d.pop("engine_why", None)
        return d

    def evolve_blocks(self, tau_end: float | None = None, output_dtau: float | None = None,
                      columns: list[int] | None = None):  # fmt: skip
        """As :meth:`evolve`, but the accepted steps come back per kernel call, as arrays.

        Each item is a ``(rows, len(columns))`` array of the kernel's
        :data:`~fe_frog.cloop.layout.OUT` columns ``columns`` (default: all; stick
        1.0 for a stuck step, open 1.0 while off the walls); a step the Python engine takes
        comes as one row (:func:`out_row`). The same steps and the same end state as
        :meth:`evolve`, for a consumer that needs the series only (the error estimate's
        companions, sweep points): no :class:`~fe_frog.engine.coupler.StepInfo` per step,
        and a kernel call goes on past the output milestones (the rows still mark them), so
        a block ends at a full row buffer, a hand-over or the end. A consumer that stops
        early leaves the coupler at the end of the last block it received.
        """
        cols = list(range(len(loop_layout.OUT))) if columns is None else list(columns)
        yield from self._evolve(tau_end, output_dtau, blocks=cols)

    def evolve(self, tau_end: float | None = None, output_dtau: float | None = None):
        """As :meth:`Coupler.evolve`; the steps between milestones run compiled.

        The coupler's state is the Python coupler's at every milestone and at the end. A
        consumer that stops early (``break``) leaves it at the last step it received.

        Unilateral contact: the loop locates contact loss and closure and runs the open
        phase itself (:attr:`_kernel_contact`). A kernel that does not (the old hand-over,
        kept as a reference) runs while the plate is in contact: the first step whose
        pressure comes out negative is not taken from it (the rows from there on are
        dropped and the state rewound); the Python engine takes that step instead, locates
        the contact loss inside it, and runs the open phase (Bi_gap, no friction) up to and
        including the located closure; then the loop takes over again. A step the loop
        hands over (status HANDOVER: a formula that fails, a failed event trial) is taken
        by the Python engine the same way, that step alone where the loop locates the
        contact events. Each step the Python engine takes is counted in
        :attr:`handed_over`.
        """
        yield from self._evolve(tau_end, output_dtau, blocks=None)

    def _evolve(self, tau_end: float | None, output_dtau: float | None, *, blocks):
        """:meth:`evolve` (``blocks``, the columns: :meth:`evolve_blocks`)."""
        python = self.contact_open and not self._kernel_contact
        if self.trial_observer is not None:  # the tangent-linear model sees every trial
            for info in Coupler.evolve(self, tau_end, output_dtau):
                yield out_row(info)[:, blocks] if blocks else info
            return
        while True:
            if python:
                for info in Coupler.evolve(self, tau_end, output_dtau):
                    self.handed_over += 1
                    yield out_row(info)[:, blocks] if blocks else info
                    if not self.contact_open or self._kernel_contact:
                        break
                else:
                    return
            if (yield from self._evolve_compiled(tau_end, output_dtau, blocks)) != "contact":
                return
            python = True

    def _contact_rows(self, rows: int, status: int, start, pre, n: int) -> tuple[int, bool]:
        """(rows to hand out, hand over to Python) after a kernel call (see :meth:`evolve`).

        A call that stopped (step too large, runaway) stops as the Python engine would
        have, at the same step: the Python engine's trial of that step fails the same way
        before any event is looked for.
        """
        if not self.unilateral or self._kernel_contact:
            return rows, False
        neg = np.flatnonzero(self._out[:rows, _OUT["p"]] < 0.0)
        if neg.size == 0:
            return rows, False
        keep = int(neg[0])
        if keep > 0:
            self._rewind(keep - 1, start, n)
        else:  # the state before the call
            x_prev, Sp, mp, tau, extra = pre
            self.now.theta[:] = start[0]
            self.prev.theta[:] = x_prev
            self._sync(start[1], Sp, mp, tau, start[2], start[3], start[4])
            mode = loop_layout.MODE_NONE if start[6] is None else start[6]
            self._sync_events(start[5], dict.fromkeys(_EVENT_COUNTERS, 0), mode, start[7])
            self.counters.extra = extra
            walls_restore(self, start[8])
        return keep, True

    def _evolve_compiled(self, tau_end: float | None = None, output_dtau: float | None = None,
                         blocks: list[int] | None = None):  # fmt: skip
        """The compiled loop from the current state; returns "contact" on a hand-over.

        ``blocks``: yield each call's rows, these columns, as one array (:meth:`evolve_blocks`).
        """
        v = self.scene.values
        tau_end = v["tau_end"] if tau_end is None else tau_end
        out_dt = self.output_dtau if output_dtau is None else output_dtau
        k_next = math.floor(self.tau / out_dt + 1e-9) + 1
        n = self.now.theta.size
        Sn = np.array([getattr(self.now, k) for k in _SNAPSHOT_SCALARS])
        Sp = np.array([getattr(self.prev, k) for k in _SNAPSHOT_SCALARS])
        mp = walls_bounds(self)
        cnt = self._cnt
        dt_prev = -1.0 if self.dt_prev is None else self.dt_prev  # < 0: None
        control = {"tau": self.tau, "k_next": k_next, "out_dt": out_dt, "tau_end": tau_end,
                   "dt": self.dt_next, "dt_min": self.controller.dt_min, "E0": self.E0,
                   "scheme": self._scheme, "dt_prev": dt_prev,
                   "mode": loop_layout.MODE_NONE if self.mode is None else self.mode,
                   "contact_open": float(self.contact_open),
                   "milestone_stop": 0.0 if blocks else 1.0, **walls_control(self)}  # fmt: skip
        ctl = np.array([float(control[k]) for k in loop_layout.CTL] + walls_layers(self))
        out, res, sbuf = self._out, self._res, self._sbuf
        x_now, x_prev = self.now.theta, self.prev.theta
        run = self._kernel(x_now, x_prev, Sn, Sp, ctl, mp, cnt, out, sbuf, res)
        while True:
            start = (x_now.copy(), Sn.copy(), self.counters.steps,
                     self.counters.extra.get("monotone_fallbacks", 0), self.dt_prev,
                     {k: getattr(self.counters, k) for k in _EVENT_COUNTERS}, self.mode,
                     self.dt_next, walls_start(self))  # fmt: skip
            cnt[:] = 0
            res[_RES["newton_iterations"]] = 0.0
            # what the call changes beyond start: a hand-over at its first row rewinds to it
            pre = ((x_prev.copy(), Sp.copy(), mp.copy(), self.tau, dict(self.counters.extra))
                   if self.unilateral and not self._kernel_contact else None)  # fmt: skip
            status = run()
            rows = int(cnt[_CNT["rows"]])
            steps = start[2] + int(cnt[_CNT["steps"]])
            fallbacks = start[3] + int(cnt[_CNT["redos"]])
            self._sync(Sn, Sp, mp, float(ctl[_CTL["tau"]]), steps, fallbacks,
                       float(ctl[_CTL["dt_prev"]]))  # fmt: skip
            self._sync_events(start[5], {k: int(cnt[_CNT[k]]) for k in _EVENT_COUNTERS},
                              ctl[_CTL["mode"]], float(ctl[_CTL["dt"]]))  # fmt: skip
            walls_sync(self, ctl, cnt, start[8])
            if self._kernel_contact:
                self.contact_open = bool(ctl[_CTL["contact_open"]])
                if rows:
                    self._sync_contact(rows - 1, n)
            self.body.newton_iterations += int(res[_RES["newton_iterations"]])
            rows, handover = self._contact_rows(rows, status, start, pre, n)
            handover = handover or status == HANDOVER
            j = -1
            if blocks:
                rows_out = out[:rows]
                yield rows_out[:, blocks]  # a copy
                self._check_chatter_rows(rows_out)
            defects = [] if blocks else self._energy_defects(rows, n)
            try:
                for j, o in enumerate([] if blocks else out[:rows].tolist()):  # OUT columns
                    yield StepInfo(
                        tau=o[0], z=o[1], zdot=o[2], p=o[3], theta_wall=o[4], F=o[5],
                        friction_force=o[6], applied_force=o[7], stick=o[_STICK] == 1.0,
                        dt=o[8], energy_residual=o[9], milestone=o[10] == 1.0,
                        energy_defect=defects[j], event=_EVENT_NAMES[int(o[_EVENT])],
                        contact=o[_OPEN] != 1.0, gap=o[_GAP],
                    )  # fmt: skip
                    self._check_chatter(o[8], _EVENT_NAMES[int(o[_EVENT])])
            except GeneratorExit:  # the consumer stopped at row j: the state of that step
                if j < rows - 1:
                    self._rewind(j, start, n)
                raise
            if handover:
                return "contact"
            if status in (MILESTONE, FULL):
                continue
            if status == DONE:
                return
            self._stop(status)

    def _check_chatter_rows(self, rows: np.ndarray) -> None:
        """:meth:`Coupler._check_chatter` on each of a block's rows, in order."""
        dt, event = rows[:, _OUT["dt"]], rows[:, _EVENT]
        if not event.any() or not ((event != 0.0) & (dt < self.controller.dt_min)).any():
            if rows.shape[0]:
                self._chatter = 0  # every row resets the count
            return
        for d, e in zip(dt.tolist(), event.tolist(), strict=True):
            self._check_chatter(d, _EVENT_NAMES[int(e)])

    def _energy_defects(self, rows: int, n: int) -> list[float]:
        """Coupler.info's energy_defect of each row, from the states in the row buffer."""
        th = self.th
        if not th.static_energy:
            return [0.0] * rows
        b = self._sbuf[:rows]
        E = 2.0 * (b[:, getattr(th, "K", 1) : n] @ th.s)
        W, Q = b[:, n + _SB["W"]], b[:, n + _SB["Q"]]
        scale = np.maximum(np.maximum(1.0, np.abs(W) + np.abs(Q)), np.abs(E))
        return ((2.0 * th.R_p * b[:, 0] - self.S0) / scale).tolist()

    def _sync(self, Sn, Sp, mp, tau: float, steps: int, fallbacks: int, dt_prev) -> None:
        """The Python coupler's state from the kernel's (θ vectors are shared).

        dt_prev: the kernel's (< 0 for None), or a step size or None from Python.
        """
        for name, a, b in zip(_SNAPSHOT_SCALARS, Sn.tolist(), Sp.tolist(), strict=True):
            setattr(self.now, name, a)
            setattr(self.prev, name, b)
        self.tau = tau
        self._mp_lo, self._mp_hi = float(mp[0]), float(mp[1])
        self.counters.steps = steps
        if fallbacks:
            self.counters.extra["monotone_fallbacks"] = fallbacks
        self.dt_prev = None if dt_prev is None or dt_prev < 0.0 else dt_prev

    @property
    def _kernel_contact(self) -> bool:
        """Whether the kernel locates contact events itself (both kernels: loop.c's run_loop).

        A subclass that sets it False gets the old hand-over of the contact events to the
        Python engine (``benchmarks/compiled_fe.py`` measures against it).
        """
        return CONTACT_EVENTS

    def _sync_contact(self, row: int, n: int) -> None:
        """contact_open and now.reaction after row ``row`` (a kernel that carries them)."""
        b = self._sbuf[row]
        if not math.isnan(b[n + _SB["contact_open"]]):
            self.contact_open = bool(b[n + _SB["contact_open"]])
            self.now.reaction = float(b[n + _SB["reaction"]])

    def _sync_events(self, counts0: dict, counts: dict, mode: float, dt_next: float) -> None:
        """The coupler's event counters, mode and next step from the kernel's."""
        for k in _EVENT_COUNTERS:
            setattr(self.counters, k, counts0[k] + counts[k])
        self.mode = None if mode == loop_layout.MODE_NONE else int(mode)
        self.dt_next = dt_next

    def _rewind(self, j: int, start, n: int) -> None:
        """Back to the state after row j of the last kernel call (prev: the row before)."""
        theta0, S0, steps0, fb0, dt_prev0, counts0 = start[:6]
        b = self._sbuf[j]
        if j == 0:
            self.prev.theta[:] = theta0
            Sp = S0
        else:
            self.prev.theta[:] = self._sbuf[j - 1, :n]
            Sp = self._sbuf[j - 1, n + _SB["z"] : n + _SB["z"] + _NS]
        self.now.theta[:] = b[:n]
        # Coupler._accept: dt_prev is the step just taken when the scheme has history
        row = self._out[j]
        dt_prev = float(row[_OUT["dt"]]) if self.scheme.uses_history else dt_prev0
        S, mp = b[n + _SB["z"] : n + _SB["z"] + _NS], b[n + _SB["mp_lo"] : n + _SB["mp_hi"] + 1]
        self._sync(S, Sp, mp, float(row[_OUT["tau"]]), steps0 + j + 1,
                   fb0 + int(row[_OUT["redos"]]), dt_prev)  # fmt: skip
        if not math.isnan(b[n + _SB["mode"]]):  # the kernel carries mode, dt_prev, counters
            # (a counter the kernel does not write is NaN: nothing counted)
            counts = {k: int(np.nan_to_num(b[n + _SB[k]])) for k in _EVENT_COUNTERS}
            self._sync_events(counts0, counts, b[n + _SB["mode"]], float(b[n + _SB["dt_next"]]))
            self._sync_contact(j, n)
            dtp = float(b[n + _SB["dt_prev"]])
            self.dt_prev = None if dtp < 0.0 else dtp
        walls_rewind(self, self._sbuf, j, n, start[8])

    def _stop(self, status: int) -> None:
        now = self.now
        if status == STEP_TOO_LARGE:
            res = self._res
            code, w = int(res[_RES["code"]]), float(res[_RES["w"]])
            if code == _BODY["NOT_CONVERGED"]:  # RigidBody.solve_stage's own diagnoses
                exc = StepTooLarge.not_converged(int(res[_RES["iterations"]]), w)
            elif code == _BODY["INADMISSIBLE"]:
                exc = StepTooLarge.inadmissible(w)
            elif code == _BODY["SINGULAR"]:  # the velocity drive: D in the slot of g
                exc = StepTooLarge.singular(w, res[_RES["g"]])
            else:  # HEATING_TOO_FAST: D and c in the slots of g and P
                exc = StepTooLarge.heating_too_fast(res[_RES["g"]], w, res[_RES["P"]])
            raise RunStopped("step-too-large", f"at tau = {self.tau:.6g}: {exc}")
        if status == NON_FINITE:
            self._check_finite(now)
        if status == DT_UNDERFLOW:
            raise self._dt_underflow(float(self._res[_RES["w"]]))  # the step, in w's slot
        if status == RUNAWAY:
            raise self._runaway(now.p, now.zd, now.F)
        raise RunStopped("non-finite", f"compiled loop stopped with status {status}")
