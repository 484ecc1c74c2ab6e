"""The one table of what the compiled loop and Python share. Standard library only.

``loop.c`` and :mod:`fe_frog.models.compiled` exchange flat arrays of doubles and a few
codes. Their layouts (which entry of ``prm`` is Bi, which status means "milestone"), the
order of the snapshot scalars and the tolerances of the algorithm are defined here once:
Python reads the tuples below, and C reads ``loop_layout.h``, which :func:`header`
generates from them when the loop is built (at install time by ``setup.py``, or on first
use, see :mod:`fe_frog.cloop.build`). ``python -m fe_frog.cloop.layout`` prints it.

Every layout is a tuple of names; an entry's index is its position. A code is the index
of its name too (``STATUS.index("DONE") == 3``).

This module imports nothing (the build runs it by path, before the package is
installed), so it can be imported from anywhere in :mod:`fe_frog` without a cycle.
"""

from __future__ import annotations

__all__ = [
    "BAND_HEAD",
    "BAND_SLOT",
    "BODY_CODES",
    "CNT",
    "CTL",
    "END_RTOL",
    "EVENTS",
    "EVENT_ATOL",
    "EVENT_MAX_ITER",
    "EVENT_PHI_FLOOR",
    "EVENT_RTOL",
    "EXCHANGES",
    "EXPR_OPS",
    "EXPR_STACK",
    "FRICTION_MODES",
    "LAWS",
    "LEVEL_SLACK",
    "LOADS",
    "LP",
    "MODE_NONE",
    "MODE_SLIP_BWD",
    "MODE_SLIP_FWD",
    "MODE_STICK",
    "MP_RTOL",
    "NEWTON_MAX_ITER",
    "NEWTON_RTOL",
    "NEWTON_SCALE_FLOOR",
    "NEWTON_SCALE_FRACTION",
    "OUT",
    "PRM",
    "REJECT_FAC_MAX",
    "REJECT_SHRINK",
    "RES",
    "ROWS",
    "RUNAWAY_ZDOT",
    "SBUF",
    "SCHEMES",
    "SNAPSHOT_SCALARS",
    "STATUS",
    "STEP_RTOL",
    "WALL_LEDGER",
    "header",
    "index",
]  # fmt: skip

#: The scalars of a :class:`~fe_frog.engine.coupler.Snapshot`, in the order of the C arrays
#: ``Sn``/``Sp`` (and of the coupler's state dictionaries).
SNAPSHOT_SCALARS = (
    "z", "zd", "W", "Q", "p", "g", "F", "wall", "hF", "dG", "Wc", "Qc", "dW", "dQ", "hT",
)  # fmt: skip
#: What ``fe_frog_run`` returns.
STATUS = (
    "OK", "MILESTONE", "FULL", "DONE", "STEP_TOO_LARGE", "RUNAWAY", "NON_FINITE", "DT_UNDERFLOW",
    "HANDOVER",
)  # fmt: skip
#: ``HANDOVER``: the loop stopped before a step the Python coupler must take itself (a
#: contact loss, a formula load that fails to evaluate, a body stage that fails inside an
#: event location); the state is that after the last row, exactly as before that step.
#: How the body stage failed (``res[code]`` after STEP_TOO_LARGE), as
#: :class:`~fe_frog.physics.body.StepTooLarge` names the three diagnoses.
BODY_CODES = ("OK", "NOT_CONVERGED", "INADMISSIBLE", "HEATING_TOO_FAST", "SINGULAR",
              "LOAD_ERROR")
#: ``SINGULAR``: the velocity drive's coupled pressure has 1 − γ F ż P_unit ≤ 0
#: (:meth:`~fe_frog.physics.body.RigidBody.coupled_pressure`); ``LOAD_ERROR``: a formula load
#: failed to evaluate where Python raises (division by zero, domain, overflow, complex).
#: The time schemes of the loop (``ctl[scheme]``).
SCHEMES = ("be", "sdirk2", "bdf2", "etd1", "etd2")
#: The friction laws of the loop (``lp[kind]``).
LAWS = ("stribeck", "coulomb")
#: The loads h_T, h_F of the loop (``prm[hT_kind]``, ``prm[hF_kind]``).
LOADS = ("constant", "step", "formula")
#: ``formula``: ``prm[*_value]`` is the offset of its program in the code array, a list of
#: (op, argument) pairs of :data:`EXPR_OPS` (:mod:`fe_frog.cloop.loadcode`).
EXPR_OPS = (
    "end", "const", "var", "add", "sub", "mul", "div", "pow", "mod", "neg", "pos", "lt",
    "le", "gt", "ge", "jump", "jump_if_false", "exp", "log", "sqrt", "sin", "cos", "tan",
    "tanh", "sinh", "cosh", "abs", "min", "max", "heaviside",
)  # fmt: skip
#: The evaluation stack of a formula program (deeper formulas stay with Python).
EXPR_STACK = 64
#: ``prm[friction_mode]``: :class:`~fe_frog.physics.friction.Friction`'s modes.
FRICTION_MODES = ("regularized", "set-valued")
#: The row's event (``out[event]``), as :meth:`~fe_frog.engine.coupler.Coupler.advance` names it.
EVENTS = ("none", "stick-to-slip", "slip-to-stop", "contact-loss", "contact-closure")
#: The body's modes (``ctl[mode]``), :data:`fe_frog.engine.coupler.STICK` etc.; NONE is None.
MODE_STICK = 0
MODE_SLIP_FWD = 1
MODE_SLIP_BWD = -1
MODE_NONE = 2

#: Parameters: the groups, the regularization, the loads and two constants of the engine.
PRM = (
    "Bi", "gamma", "eps1", "m0", "vstar", "eps0", "runaway_p", "mp_rtol", "hT_kind",
    "hT_value", "hF_kind", "hF_value", "sdirk2_gamma", "d_min",
    "friction_mode", "set_valued", "drive_kind", "drive_value", "unilateral", "adaptive",
    "rtol", "atol", "dt_max", "per_octave", "safety", "fac_min", "fac_max", "exponent",
    "Bi_gap", "contact_events",
    "walls", "eta", "hc_kind", "hc_value", "hc_rows", "hg_kind", "hg_value", "hg_rows",
    "layer", "perfect", "layer_cells", "layer_k", "layer_cap", "layer_hx", "far_kind",
    "far_value",
    "faces", "slots", "faces_at",
    "eta_R", "hc_kind_R", "hc_value_R", "hc_rows_R", "hg_kind_R", "hg_value_R", "hg_rows_R",
    "layer_R", "perfect_R", "layer_cells_R", "layer_k_R", "layer_cap_R", "layer_hx_R",
    "far_kind_R", "far_value_R",
)  # fmt: skip
#: ``faces``: 1 with walls that differ (scene key ``wall_right``, ``loop_faces.c``): the
#: entries ``eta_R`` ... ``far_value_R`` are the right wall's, in the order of ``eta`` ...
#: ``far_value`` (the left wall's), so that one offset (``PRM_ETA_R - PRM_ETA``) selects
#: a face. ``slots``: the flux slots at the head of a diagonal model's vector (1: [q,
#: a...], 2 with the odd flux: [q, d, a...]); ``faces_at``: the offset in ``code`` of
#: the right face's arrays of a diagonal model (h_K (2), β_R (M), β_d (M), the weights
#: of θ(+1) (n)), or of the FE model's right-face load vector (n).
#: ``contact_events``: 1 the loop locates contact loss and closure itself, 0 it hands
#: the step over to the Python coupler (status HANDOVER).
#: ``walls``: 1 with the wall model of :mod:`fe_frog.physics.walls` (sink walls: a
#: numeric heat partition ``eta``, the exchange laws h(p) ``hc_*`` and h(gap) ``hg_*``),
#: 0 for the paper's walls. A law is (kind of :data:`EXCHANGES`, value, rows): a constant
#: is its value; a table's ``rows`` abscissae then Biot numbers and a formula's program
#: start at ``code[value]``. ``layer``: 1 with conducting walls (:class:`WallLayer
#: <fe_frog.physics.walls.WallLayer>`: ``layer_cells`` P1 cells of width ``layer_hx``,
#: conductivity ``layer_k``, heat capacity ``layer_cap``; the far side at the load
#: ``far_kind``, ``far_value``), ``perfect``: 1 for ``heat_partition = "contact"``.
#: ``drive_kind`` < 0: the force drive; else the velocity drive ż(τ) as a load of LOADS.
#: ``dt_max`` ... ``exponent``: the :class:`~fe_frog.engine.timestepping.Controller`.
#: The friction law: Stribeck (43) coefficients, or the Coulomb coefficient in ``F0``.
LP = ("kind", "F0", "fmin", "b1", "b2", "b3", "vmin", "f_vmin")
#: Control of one call (``tau``, ``k_next`` and ``dt_prev`` are updated by the call;
#: ``dt_prev`` < 0 stands for None: no previous step).
#: ``dt_prev`` is the coupler's (BDF2's and etd2's history), < 0 for None; it is updated too.
#: The wall ledger of a snapshot (:data:`fe_frog.physics.walls.LEDGER`: heat put in by
#: friction, into the walls, through their far sides; totals, then the increments since
#: the step's start).
WALL_LEDGER = ("Fric", "Win", "Far", "WinR", "FarR", "dFric", "dWin", "dFar", "dWinR", "dFarR")
#: (``WinR``, ``FarR``: the right wall's part, with ``wall_right``; 0 otherwise)
#: The kinds of an exchange law h(p), h(gap) (``prm[hc_kind]``, ``prm[hg_kind]``).
EXCHANGES = ("constant", "table", "formula")
CTL = ("tau", "k_next", "out_dt", "tau_end", "dt", "dt_min", "E0", "scheme", "dt_prev",
       "mode", "contact_open", "milestone_stop", "reaction",
       *(f"now_{k}" for k in WALL_LEDGER), *(f"prev_{k}" for k in WALL_LEDGER))  # fmt: skip
#: ``dt`` is ``Coupler.dt_next`` (updated by adaptive runs), ``mode`` ``Coupler.mode``
#: (MODE_NONE for None; updated at events). ``milestone_stop`` 0: the call goes on past
#: an output milestone (the row still says it; a consumer of the series only).
#: ``reaction`` is ``now.reaction``, and the wall ledgers of ``now`` and ``prev`` (their
#: ``ext``; updated by a run with ``prm[walls]``) follow.
#: With ``prm[layer]`` the layer temperatures of ``now`` and of ``prev`` (``layer_cells``
#: + 1 each) follow the CTL entries (from ``CTL_LEN`` on), and each row of the state
#: buffer carries the layer of ``now`` after its SBUF entries; with ``prm[faces]`` and
#: ``prm[layer_R]`` the right wall's layer (now, prev; now in a row) follows the left's.
#: Counters of one call (int64).
CNT = ("steps", "redos", "rows", "rejected", "events", "event_trials", "stick_to_slip",
       "slip_to_stick", "contact_loss", "contact_closure", "exchange_iterations")  # fmt: skip
#: Results of the last body stage (``c`` and ``D`` after HEATING_TOO_FAST are in the
#: slots of ``P`` and ``g``, the step after DT_UNDERFLOW in that of ``w``), the body code
#: of a STEP_TOO_LARGE and the Newton iterations summed over the call.
RES = ("w", "P", "g", "F", "dG", "iterations", "code", "newton_iterations")
#: One row per accepted step: the :class:`~fe_frog.engine.coupler.StepInfo` fields and the
#: backward-Euler redos so far.
OUT = (
    "tau", "z", "zdot", "p", "theta_wall", "F", "friction_force", "applied_force", "dt",
    "energy_residual", "milestone", "redos", "stick", "event", "open", "gap",
)  # fmt: skip
#: The state after each row, after its n entries of θ.
SBUF = (*SNAPSHOT_SCALARS, "mp_lo", "mp_hi", "mode", "dt_prev", "dt_next", "rejected", "events",
        "event_trials", "stick_to_slip", "slip_to_stick", "contact_loss", "contact_closure",
        "contact_open", "reaction", *WALL_LEDGER, "exchange_iterations")  # fmt: skip
#: (after mp_hi: the coupler's mode, dt_prev (< 0: None), dt_next and the event counters
#: of the call so far; a kernel that does not write them leaves them NaN; the wall ledger
#: of now and the h(p) / h(gap) iterations of the call so far with ``prm[walls]``)
#: Rows handed back per call at most.
ROWS = 4096
#: The banded FE model (``loop_banded.c``, :mod:`fe_frog.models.fe.banded`): a factorization cache
#: starts with these scalars, then holds its slots; a slot starts with these, then the
#: band factors of (M + c Kt) and Θ_unit.
BAND_HEAD = ("builds", "tick")
BAND_SLOT = ("c", "used", "P_unit", "wall_unit")

#: Relative tolerance of the body's Newton on w
#: (:meth:`~fe_frog.physics.body.RigidBody.solve_stage`).
NEWTON_RTOL = 1e-14
#: Newton iterations are ``range(1, NEWTON_MAX_ITER)``.
NEWTON_MAX_ITER = 300
#: Floor of the scale of w in the Newton stopping test.
NEWTON_SCALE_FLOOR = 1e-12
#: The stopping test is relative to max(|w|, NEWTON_SCALE_FRACTION · scale).
NEWTON_SCALE_FRACTION = 1e-3
#: Relative slack of the maximum-principle monitor (round-off only).
MP_RTOL = 1e-14
#: The run ends at τ ≥ τ_end (1 − END_RTOL) (``Coupler.evolve``).
END_RTOL = 1e-14
#: Relative tolerance of a step landing on a milestone (``Coupler.evolve``).
STEP_RTOL = 1e-9
#: |ż| above this is a runaway (``Coupler.evolve``).
RUNAWAY_ZDOT = 1e12
#: ``Coupler._locate_event``: the step-length tolerance EVENT_RTOL max(1, τ) + EVENT_ATOL,
#: at most EVENT_MAX_ITER Illinois iterations, φ(0) ≤ −EVENT_PHI_FLOOR.
EVENT_RTOL = 1e-12
EVENT_ATOL = 1e-14
EVENT_MAX_ITER = 100
EVENT_PHI_FLOOR = 1e-300
#: ``Controller.level``'s slack on the ladder index; ``Controller.propose`` caps a
#: rejected step's factor at REJECT_FAC_MAX; ``Coupler.advance`` takes REJECT_SHRINK of
#: a step whose body stage failed.
LEVEL_SLACK = 1e-9
REJECT_FAC_MAX = 0.9
REJECT_SHRINK = 0.25

#: (C prefix, layout) of every index table in the header.
_TABLES = (
    ("S", SNAPSHOT_SCALARS), ("PRM", PRM), ("LP", LP), ("CTL", CTL), ("CNT", CNT),
    ("RES", RES), ("OUT", OUT), ("SB", SBUF), ("SCHEME", SCHEMES), ("LAW", LAWS),
    ("LOAD", LOADS), ("BODY", BODY_CODES), ("BH", BAND_HEAD), ("BS", BAND_SLOT),
    ("OP", EXPR_OPS), ("FRICTION", FRICTION_MODES), ("EVENT", EVENTS), ("WL", WALL_LEDGER),
    ("EXCH", EXCHANGES),
)  # fmt: skip
_CONSTANTS = (
    "NEWTON_RTOL", "NEWTON_MAX_ITER", "NEWTON_SCALE_FLOOR", "NEWTON_SCALE_FRACTION",
    "END_RTOL", "STEP_RTOL", "RUNAWAY_ZDOT", "EVENT_RTOL", "EVENT_ATOL", "EVENT_MAX_ITER",
    "EVENT_PHI_FLOOR", "LEVEL_SLACK", "REJECT_FAC_MAX", "REJECT_SHRINK", "EXPR_STACK",
    "MODE_STICK", "MODE_SLIP_FWD", "MODE_SLIP_BWD", "MODE_NONE",
)  # fmt: skip


def index(layout: tuple[str, ...]) -> dict[str, int]:
    """{name: index} of a layout (for readable indexing from Python)."""
    return {name: i for i, name in enumerate(layout)}


def _c_name(prefix: str, name: str) -> str:
    return f"{prefix}_{name.upper().replace('-', '_')}"


def _literal(value: float | int) -> str:
    """A C literal of exactly this value (repr round-trips, C parses correctly rounded)."""
    if isinstance(value, int):
        return str(value) if value >= 0 else f"({value})"
    text = repr(float(value))
    return text if any(c in text for c in ".en") else text + ".0"


def header() -> str:
    """The text of ``loop_layout.h``: every table above as C macros and an enum."""
    lines = [
        "/* Generated from fe_frog/cloop/layout.py at build time: do not edit. */",
        "#ifndef FE_FROG_LOOP_LAYOUT_H",
        "#define FE_FROG_LOOP_LAYOUT_H",
        "#include <stdint.h>",
        "",
        f"#define NS {len(SNAPSHOT_SCALARS)}",
        f"#define OUT_COLS {len(OUT)}",
        f"#define SBUF_COLS {len(SBUF)} /* a row of sbuf is n + SBUF_COLS */",
        f"#define BH_LEN {len(BAND_HEAD)}",
        f"#define BS_LEN {len(BAND_SLOT)}",
        f"#define WL_LEN {len(WALL_LEDGER)}",
        f"#define WL_KEYS {len(WALL_LEDGER) // 2} /* totals, then increments */",
        f"#define CTL_LEN {len(CTL)}",
        "",
        "enum { " + ", ".join(f"{name} = {i}" for i, name in enumerate(STATUS)) + " };",
    ]
    for prefix, layout in _TABLES:
        lines.append("")
        lines += [f"#define {_c_name(prefix, name)} {i}" for i, name in enumerate(layout)]
    lines += ["", "/* after BODY_HEATING_TOO_FAST: the stage coefficient c and D */",
              "#define RES_C RES_P", "#define RES_D RES_G",
              "/* after DT_UNDERFLOW: the step */", "#define RES_DT RES_W", ""]  # fmt: skip
    lines += [f"#define {name} {_literal(globals()[name])}" for name in _CONSTANTS]
    lines += ["", "#endif", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    print(header(), end="")
