"""What each time engine can run: the one source of the scene check, the factory and the planner.

Two engines step the reduced models and the 1-D FE model (``engine`` in a scene):

* ``python``: the :class:`~fe_frog.engine.coupler.Coupler`, every feature (for ``fe`` on PETSc);
* ``compiled``: the C loop (:mod:`fe_frog.models.compiled`), the Python coupler's
  algorithm for the diagonal models and for the FE model on its banded operators
  (:mod:`fe_frog.models.fe.banded`), and only that: the schemes of
  :data:`~fe_frog.cloop.layout.SCHEMES` (for ``fe``: :data:`BANDED_SCHEMES`), the
  laws of :data:`~fe_frog.cloop.layout.LAWS`, implicit coupling, regularized or
  set-valued friction (located stick/slip events), fixed or adaptive steps, the force or
  velocity drive, and loads that are constants, ``"step"`` or formulas
  :mod:`~fe_frog.cloop.loadcode` translates (not a chained comparison, not arithmetic on
  comparison results alone). Unilateral contact runs on both loops: the located contact
  loss and closure and the open phase (for ``fe`` with its own K + Bi_gap B operator).
  The thermal-contact options (:mod:`fe_frog.physics.walls`) are compiled
  (``loop_walls.c``): a numeric ``heat_partition``, ``Bi_contact`` h(p) and
  ``Bi_gap_law`` h(gap) as numbers, tables or formulas loadcode translates, and
  conducting walls (``wall_theta_far`` a load it translates).

``auto`` takes the compiled loop where the scene allows it and the loop can be built.
:func:`unsupported` says why a scene cannot take it; :class:`~fe_frog.config.scene.Scene`
rejects ``engine = "compiled"`` with it (:func:`check_supported`),
:func:`fe_frog.models.make_coupler` chooses with :func:`choose_engine`, and the planner
costs the schemes of :func:`compiled_schemes`.

The choice is collective (:func:`choose_engine`): every rank of a run gets the same
engine, or the run fails on every rank with one message.

This module imports nothing of the scene or the coupler: they import it.
"""

from __future__ import annotations

from fe_frog.cloop import layout as loop_layout
from fe_frog.cloop.loadcode import compile_formula, load_program
from fe_frog.core.parameters import ParameterError

__all__ = [
    "BANDED_MODELS", "BANDED_SCHEMES", "COMPILED_MODELS", "ENGINES", "check_supported",
    "choose_engine", "compiled_schemes", "load_code", "unsupported",
]  # fmt: skip

#: The values of the scene key ``engine``.
ENGINES = ("auto", "python", "compiled")
#: The models whose loop is compiled (``auto``: the planner picks one of them or ``fe``).
COMPILED_MODELS = ("modal", "lumped")
#: The FE models whose loop is compiled too, on their banded operators
#: (:mod:`fe_frog.models.fe.banded`), and the schemes it has for them (no exponential heat step).
BANDED_MODELS = ("fe",)
BANDED_SCHEMES = ("be", "sdirk2", "bdf2")


def load_code(value) -> tuple[float, float] | None:
    """(kind, value) of a load the compiled loop evaluates, kind as ``loop_layout.LOADS``.

    A number is a constant, ``"step"`` the unit step; anything else (a formula) is None.
    """
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float):
        return float(loop_layout.LOADS.index("constant")), float(value)
    if isinstance(value, str) and value.strip() == "step":
        return float(loop_layout.LOADS.index("step")), 1.0
    return None


def unsupported(values: dict) -> list[str]:
    """Why a scene (its resolved values) cannot run on the compiled loop ([] if it can)."""
    v = values
    why = []
    if v["model"] not in (*COMPILED_MODELS, *BANDED_MODELS, "auto"):
        models = " and ".join(repr(m) for m in (*COMPILED_MODELS, *BANDED_MODELS))
        why.append(f"model = {v['model']!r} (the compiled loop runs {models})")
    schemes = BANDED_SCHEMES if v["model"] in BANDED_MODELS else loop_layout.SCHEMES
    if v["scheme"] not in schemes:
        why.append(f"scheme = {v['scheme']!r} (allowed: {sorted(schemes)})")
    # the loop (loop.c, for fe on loop_banded.c's heat) has events, adaptivity, the
    # velocity drive and formula loads (where loadcode translates them)
    if v["drive"] != "force":
        _, reason = load_program("zdot_drive", v.get("zdot_drive"))
        if reason:
            why.append(f"drive = {v['drive']!r} with {reason}")
    if v["coupling"] != "implicit":
        why.append(f"coupling = {v['coupling']!r} (implicit only)")
    if v["law"] not in loop_layout.LAWS:
        why.append(f"law = {v['law']!r} ({' or '.join(loop_layout.LAWS)})")
    for key in ("h_T", "h_F"):
        if reason := load_program(key, v[key])[1]:
            why.append(f"{reason} (formulas are compiled where Python's result is certain)")
    # thermal contact beyond the paper (fe_frog/physics/walls.py): compiled (loop_walls.c)
    walls = [("", v)]
    if isinstance(wr := v.get("wall_right"), dict):  # the right wall's own keys
        walls.append(("wall_right.", {**wr, "wall": wr.get("wall", v.get("wall", "sink"))}))
    for pre, w in walls:
        if w.get("wall", "sink") == "conducting" and w.get("wall_theta_far") is not None:
            if reason := load_program("wall_theta_far", w["wall_theta_far"])[1]:
                why.append(f"{pre}{reason} (formulas are compiled where Python's result is "
                           "certain)")  # fmt: skip
        for key, var in (("Bi_contact", "p"), ("Bi_gap_law", "g")):
            law = w.get(key)
            if isinstance(law, str) and (reason := compile_formula(law, var, key)[1]):
                why.append(f"{pre}{reason} (formulas are compiled where Python's result is "
                           "certain)")  # fmt: skip
    return why


def check_supported(values: dict) -> None:
    """Raise a :class:`ParameterError` naming every key the compiled loop cannot run."""
    why = unsupported(values)
    if why:
        raise ParameterError("engine = 'compiled' cannot run this scene: " + "; ".join(why))


def compiled_schemes(values: dict, model: str = COMPILED_MODELS[0]) -> list[str]:
    """The schemes whose fixed-step runs of ``model`` (a reduced model, or ``fe``) are compiled.

    What the scene allows only, not whether the loop can be built (:func:`choose_engine`).
    """
    if values["engine"] == "python":
        return []
    out = []
    for scheme in BANDED_SCHEMES if model in BANDED_MODELS else loop_layout.SCHEMES:
        trial = {**values, "model": model, "scheme": scheme, "adaptive": False}
        if not unsupported(trial):
            out.append(scheme)
    return out


def choose_engine(comm, values: dict) -> tuple[str, list[str]]:
    """("compiled" or "python", why not compiled) for a model: the same on every rank.

    Collective on ``comm`` when the scene could take the compiled loop (the loop is
    loaded with :func:`fe_frog.cloop.build.load`); otherwise the answer follows from the
    scene alone, which every rank holds.

    Args:
        comm: the run's communicator (None: this process alone).
        values: the scene's resolved values.

    Raises:
        ParameterError: ``engine = "compiled"`` and the scene cannot take it or the loop
            cannot be built on some rank (on every rank, with the same message).
    """
    engine = values["engine"]
    if engine == "python":
        return "python", []
    if engine == "compiled":
        check_supported(values)
    why = unsupported(values)
    if why:
        return "python", why
    from fe_frog.cloop.build import load

    lib, reason = load(comm)
    if lib is not None:
        return "compiled", []
    if engine == "compiled":
        raise ParameterError(f"engine = 'compiled': {reason}")
    return "python", [reason]
