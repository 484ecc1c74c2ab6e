"""The wall model of :mod:`fe_frog.physics.walls` on the compiled loop (``loop_walls.c``).

Every option runs compiled: a numeric ``heat_partition``, ``Bi_contact`` h(p) and
``Bi_gap_law`` h(gap) as numbers, tables or formulas that :mod:`~fe_frog.cloop.loadcode`
translates, and the conducting wall layer (``wall = "conducting"``, with
``heat_partition = "contact"`` too), and walls that differ (``wall_right``: the right
wall's entries ``*_R``, its layer ``layer_R`` and ledger part ``WinR``, ``FarR``; the
backend's right face in ``code``, ``loop_faces.c``). ``loop_walls.c`` transcribes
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
from fe_frog.physics.walls import right_values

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


_WALL_KEYS = ("eta", "hc_kind", "hc_value", "hc_rows", "hg_kind", "hg_value", "hg_rows",
              "layer", "perfect", "layer_cells", "layer_k", "layer_cap", "layer_hx",
              "far_kind", "far_value")  # fmt: skip


def walls_prm(walls, values: dict, code: list, faces=None) -> dict:
    """The ``prm`` entries of the wall model (``walls``: the coupler's, or None).

    With walls that differ (``walls.right``) the right wall's entries (``*_R``) follow,
    and ``faces`` (the thermal backend's right-face arrays, :func:`faces_arrays`) go into
    ``code`` at ``faces_at``.
    """
    out = dict.fromkeys(("walls", "faces", "faces_at", *_WALL_KEYS,
                         *(k + "_R" for k in _WALL_KEYS)), 0.0)  # fmt: skip
    if walls is None:
        return out
    out.update(_wall_prm(walls, values, code))
    out["walls"] = 1.0
    if walls.right is not None:
        if faces is None:
            raise ValueError("wall_right on the compiled loop needs the backend's right face")
        rv = _wall_prm(walls.right, right_values(values), code)
        out.update({k + "_R": x for k, x in rv.items()})
        out["faces"] = 1.0
        out["faces_at"] = float(len(code))
        code.extend(float(x) for x in faces)
    return out


def faces_arrays(th) -> np.ndarray:
    """A diagonal backend's right face for the kernel: h_K (2), β_R, β_d, the θ(+1) weights.

    (:meth:`DiagonalThermal._setup_faces`; the lumped model has no odd modes: β_d = 0.)
    """
    hK = np.zeros(2)
    hK[: th.K] = th._hK
    beta_d = getattr(th, "beta_d", None)
    beta_d = np.zeros(th.M) if beta_d is None or th.K == 1 else beta_d
    return np.concatenate([hK, th.beta_R, beta_d, th.wrx])


def _wall_prm(walls, values: dict, code: list) -> dict:
    """One wall's entries (the names of :data:`_WALL_KEYS`)."""
    out = dict.fromkeys(_WALL_KEYS, 0.0)
    out.update(eta=walls.eta, perfect=float(walls.perfect))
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
        for k in _LEDGER:  # WinR, FarR: only with walls that differ
            out[pre + k] = snap.ext.get(k, 0.0) if snap.ext is not None else 0.0
    return out


def _layer_keys(coupler) -> list[tuple[str, int]]:
    """(ext key, nodes) of the conducting layers, in the kernel's order (left, right)."""
    wl = coupler.walls
    if wl is None:
        return []
    out = [("layer", wl.layer.n + 1)] if wl.layer is not None else []
    if wl.right is not None and wl.right.layer is not None:
        out.append(("layer_R", wl.right.layer.n + 1))
    return out


def walls_layers(coupler) -> list[float]:
    """The layers of ``now`` and ``prev`` after the ``ctl`` entries (conducting walls)."""
    out: list[float] = []
    for key, _m in _layer_keys(coupler):
        out += [*coupler.now.ext[key].tolist(), *coupler.prev.ext[key].tolist()]
    return out


def walls_columns(coupler) -> int:
    """The state buffer's columns after the SBUF entries: the layers of each row's ``now``."""
    return sum(m for _k, m in _layer_keys(coupler))


def walls_bounds(coupler) -> np.ndarray:
    """The maximum-principle bounds the kernel gets: (−∞, ∞) with the wall model."""
    if coupler.walls is not None:
        return np.array([-math.inf, math.inf])
    return np.array([coupler._mp_lo, coupler._mp_hi])


def walls_start(coupler) -> tuple:
    """What :func:`walls_rewind` needs of the call's start (ledgers, iterations, reaction)."""
    ext = [{k: (np.array(x) if k.startswith("layer") and x is not None else x)
            for k, x in s.ext.items()}
           if s.ext is not None else None for s in (coupler.now, coupler.prev)]  # fmt: skip
    return ext, coupler.counters.extra.get(_KEY), coupler.now.reaction


def walls_restore(coupler, start: tuple) -> None:
    """The ledgers, iteration count and reaction of a call's start (:func:`walls_start`)."""
    ext, iters, reaction = start
    for snap, e in zip((coupler.now, coupler.prev), ext, strict=True):
        snap.ext = None if e is None else {
            k: (np.array(x) if k.startswith("layer") and x is not None else x)
            for k, x in e.items()}
    _count(coupler, iters, 0)
    coupler.now.reaction = reaction


def _ledger_keys(coupler) -> list[str]:
    """The ledger entries the coupler keeps (with their increments; WinR, FarR: wall_right)."""
    keys = coupler.walls.ledger
    return [*keys, *("d" + k for k in keys)]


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
    keys = _ledger_keys(coupler)
    for pre, snap in (("now_", coupler.now), ("prev_", coupler.prev)):
        for k in keys:
            snap.ext[k] = float(ctl[_CTL[pre + k]])
    at = len(loop_layout.CTL)
    for key, m in _layer_keys(coupler):
        coupler.now.ext[key][:] = ctl[at : at + m]
        coupler.prev.ext[key][:] = ctl[at + m : at + 2 * m]
        at += 2 * m
    _count(coupler, start[1], int(cnt[_CNT[_KEY]]))


def walls_rewind(coupler, sbuf: np.ndarray, j: int, n: int, start: tuple) -> None:
    """Back to row ``j`` of the call's state buffer (``prev``: row j − 1 or the start)."""
    b = sbuf[j, n:]
    if not math.isnan(b[_SB["reaction"]]):
        coupler.now.reaction = float(b[_SB["reaction"]])
    if coupler.walls is None:
        return
    for k in _ledger_keys(coupler):
        coupler.now.ext[k] = float(b[_SB[k]])
        coupler.prev.ext[k] = float(sbuf[j - 1, n + _SB[k]]) if j > 0 else start[0][0][k]
    at = n + len(loop_layout.SBUF)
    for key, m in _layer_keys(coupler):
        coupler.now.ext[key][:] = sbuf[j, at : at + m]
        coupler.prev.ext[key][:] = sbuf[j - 1, at : at + m] if j > 0 else start[0][0][key]
        at += m
    _count(coupler, start[1], int(b[_SB[_KEY]]))
