"""The wall model of :mod:`fe_frog.physics.walls` on the compiled loop (``loop_walls.c``).

Every option runs compiled: a numeric ``heat_partition``, ``Bi_contact`` h(p) and
``Bi_gap_law`` h(gap) as numbers, tables or formulas that :mod:`~fe_frog.cloop.loadcode`
translates, and the conducting wall layer (``wall = "conducting"``, with
``heat_partition = "contact"`` too). ``loop_walls.c`` transcribes
``Stages._walls_stage`` and ``_exchange_solve``; this module packs what it reads and
carries what it keeps between kernel calls, the functions :class:`CompiledCoupler
<fe_frog.models.compiled.CompiledCoupler>` calls at five places:

* :func:`walls_prm`: the ``prm`` entries (the partition, the two laws; tables and formula
  programs appended to the kernel's ``code``);
* :func:`walls_control`: the ``ctl`` entries (``now.reaction`` and the wall ledgers of
  ``now`` and ``prev``, the ``ext`` the Python coupler keeps), and :func:`walls_layers`
  the layers of ``now`` and ``prev`` that follow them (:func:`walls_columns`: the state
  buffer's extra columns, the layer of each row);
* :func:`walls_sync` after a call, and :func:`walls_rewind` to a row of its state buffer;
* :func:`walls_start`: what a rewind to the call's start needs.

The maximum-principle bounds do not apply with the wall model (``Coupler._mp_bounds``
returns (−∞, ∞)), so the kernel gets those (:func:`walls_bounds`).
"""

from __future__ import annotations

import math

import numpy as np

from fe_frog.cloop import layout as loop_layout
from fe_frog.cloop.loadcode import compile_formula, load_program

__all__ = ["walls_bounds", "walls_columns", "walls_control", "walls_layers", "walls_prm",
           "walls_restore", "walls_rewind", "walls_start", "walls_sync"]  # fmt: skip

_CTL = loop_layout.index(loop_layout.CTL)
_CNT = loop_layout.index(loop_layout.CNT)
_SB = loop_layout.index(loop_layout.SBUF)
_LEDGER = loop_layout.WALL_LEDGER
_EXCH = loop_layout.index(loop_layout.EXCHANGES)
_KEY = "exchange_iterations"


def _law(law, default: float, code: list) -> tuple[float, float, float]:
    """(kind, value, rows) of an ExchangeLaw (None: the constant ``default``) for the kernel."""
    if law is None or law.const is not None:
        return float(_EXCH["constant"]), float(default if law is None else law.const), 0.0
    offset = float(len(code))
    if law._table is not None:
        xs, hs = law._table
        code.extend(float(x) for x in xs)
        code.extend(float(h) for h in hs)
        return float(_EXCH["table"]), offset, float(len(xs))
    prog, why = compile_formula(law.text, law.var, law.key)
    if prog is None:  # capabilities.unsupported keeps such a scene on the Python loop
        raise ValueError(why)
    code.extend(prog)
    return float(_EXCH["formula"]), offset, 0.0


def walls_prm(walls, values: dict, code: list) -> dict:
    """The ``prm`` entries of the wall model (``walls``: the coupler's, or None)."""
    out = dict.fromkeys(("walls", "eta", "hc_kind", "hc_value", "hc_rows", "hg_kind",
                         "hg_value", "hg_rows", "layer", "perfect", "layer_cells", "layer_k",
                         "layer_cap", "layer_hx", "far_kind", "far_value"), 0.0)  # fmt: skip
    if walls is None:
        return out
    out.update(walls=1.0, eta=walls.eta, perfect=float(walls.perfect))
    if (lay := walls.layer) is not None:
        far = values["wall_theta_far"]
        far = values["h_T"] if far is None else far
        (kind, value, prog), why = load_program("wall_theta_far", far)
        if why:  # capabilities.unsupported keeps such a scene on the Python loop
            raise ValueError(why)
        if prog:
            value = float(len(code))
            code.extend(prog)
        out.update(layer=1.0, layer_cells=float(lay.n), layer_k=lay.k, layer_cap=lay.cap,
                   layer_hx=lay.hx, far_kind=kind, far_value=value)  # fmt: skip
    out.update(zip(("hc_kind", "hc_value", "hc_rows"), _law(walls.h_contact, walls.Bi, code),
                   strict=True))  # fmt: skip
    out.update(zip(("hg_kind", "hg_value", "hg_rows"), _law(walls.h_gap, walls.Bi_gap, code),
                   strict=True))  # fmt: skip
    return out


def walls_control(coupler) -> dict:
    """The ``ctl`` entries: ``now.reaction`` and the ledgers of ``now`` and ``prev``."""
    out = {"reaction": coupler.now.reaction}
    for pre, snap in (("now_", coupler.now), ("prev_", coupler.prev)):
        for k in _LEDGER:
            out[pre + k] = snap.ext[k] if snap.ext is not None else 0.0
    return out


def walls_layers(coupler) -> list[float]:
    """The layers of ``now`` and ``prev`` after the ``ctl`` entries (conducting walls)."""
    if coupler.walls is None or coupler.walls.layer is None:
        return []
    return [*coupler.now.ext["layer"].tolist(), *coupler.prev.ext["layer"].tolist()]


def walls_columns(coupler) -> int:
    """The state buffer's columns after the SBUF entries: the layer of each row's ``now``."""
    if coupler.walls is None or coupler.walls.layer is None:
        return 0
    return coupler.walls.layer.n + 1


def walls_bounds(coupler) -> np.ndarray:
    """The maximum-principle bounds the kernel gets: (−∞, ∞) with the wall model."""
    if coupler.walls is not None:
        return np.array([-math.inf, math.inf])
    return np.array([coupler._mp_lo, coupler._mp_hi])


def walls_start(coupler) -> tuple:
    """What :func:`walls_rewind` needs of the call's start (ledgers, iterations, reaction)."""
    ext = [{k: (np.array(x) if k == "layer" and x is not None else x) for k, x in s.ext.items()}
           if s.ext is not None else None for s in (coupler.now, coupler.prev)]  # fmt: skip
    return ext, coupler.counters.extra.get(_KEY), coupler.now.reaction


def walls_restore(coupler, start: tuple) -> None:
    """The ledgers, iteration count and reaction of a call's start (:func:`walls_start`)."""
    ext, iters, reaction = start
    for snap, e in zip((coupler.now, coupler.prev), ext, strict=True):
        snap.ext = None if e is None else {
            k: (np.array(x) if k == "layer" and x is not None else x) for k, x in e.items()}
    _count(coupler, iters, 0)
    coupler.now.reaction = reaction


def _count(coupler, base: int | None, calls: int) -> None:
    """``counters.extra["exchange_iterations"]`` as the Python coupler keeps it.

    ``base`` (None: no key yet) plus the call's; the first iteration makes the key.
    """
    total = (base or 0) + calls
    if total or base is not None:
        coupler.counters.extra[_KEY] = total
    else:
        coupler.counters.extra.pop(_KEY, None)


def walls_sync(coupler, ctl: np.ndarray, cnt: np.ndarray, start: tuple) -> None:
    """The coupler's ``now.reaction``, ledgers and iteration count after a kernel call."""
    coupler.now.reaction = float(ctl[_CTL["reaction"]])
    if coupler.walls is None:
        return
    for pre, snap in (("now_", coupler.now), ("prev_", coupler.prev)):
        for k in _LEDGER:
            snap.ext[k] = float(ctl[_CTL[pre + k]])
    if (m := walls_columns(coupler)) > 0:
        at = len(loop_layout.CTL)
        coupler.now.ext["layer"][:] = ctl[at : at + m]
        coupler.prev.ext["layer"][:] = ctl[at + m : at + 2 * m]
    _count(coupler, start[1], int(cnt[_CNT[_KEY]]))


def walls_rewind(coupler, sbuf: np.ndarray, j: int, n: int, start: tuple) -> None:
    """Back to row ``j`` of the call's state buffer (``prev``: row j − 1 or the start)."""
    b = sbuf[j, n:]
    if not math.isnan(b[_SB["reaction"]]):
        coupler.now.reaction = float(b[_SB["reaction"]])
    if coupler.walls is None:
        return
    for k in _LEDGER:
        coupler.now.ext[k] = float(b[_SB[k]])
        coupler.prev.ext[k] = float(sbuf[j - 1, n + _SB[k]]) if j > 0 else start[0][0][k]
    if (m := walls_columns(coupler)) > 0:
        at = n + len(loop_layout.SBUF)
        coupler.now.ext["layer"][:] = sbuf[j, at : at + m]
        coupler.prev.ext["layer"][:] = sbuf[j - 1, at : at + m] if j > 0 else start[0][0]["layer"]
    _count(coupler, start[1], int(b[_SB[_KEY]]))
