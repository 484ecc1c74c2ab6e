"""The plates' wall exchange node by node: h(P) in contact, h(gap) open (thermal-contact.md §9).

``Bi_contact`` (an :class:`~fe_frog.physics.walls.ExchangeLaw` of the contact pressure) and
``Bi_gap_law`` (of the gap width, by U*) are evaluated at every wall node of the plates with
the node's own state: h_i = Bi_contact(P_i) at the nodes in the active set, Bi_gap_law(gap_i)
(or the constant ``Bi_gap``) at the open ones, gap_i = max(−pen_i, 0) (off both walls the
plate is centred in the slot, the gauge of :mod:`fe_frog.models.plate2d.elasticity2d`). The
heat operator's Robin term is then ∫ h θ v ds with h the P1 wall function of those values
(:meth:`~fe_frog.models.plate2d.heat2d.Heat2D.set_exchange`).

**The stage.** h depends on the stage's own P(z) (or gap), so the Robin term is nonlinear.
The stage is solved with h frozen at h(x), x the nodal P or gap (the body's Newton as
always); the stage's own x' = P_hom + g P_unit (no extra solve) gives h(x'), and the stage is
solved again (the plate's ``restage`` hook, like the flux shape) until max |x' − x| ≤
1e-14 max(1, max |x'|) over the nodes whose law is not a constant: round-off, as the 1-D
model's secant. Each iteration costs a new operator (an assembly of B_dh on the wall facets
and a factorization per c), a heat solve and the unit response: an h that changes node by
node changes the operator in as many directions as there are wall nodes, so the 1-D model's
rank-2 correction has no cheap counterpart. The last converged h starts the next stage.
A constant law costs one operator per contact set, as ``Bi_gap`` does.

**With a wall model per node** (:mod:`fe_frog.models.plate2d.layers`: conducting walls,
perfect contact, ``wall_right``) the laws are per face (the right face's from
``wall_right``), and h_i goes into the node's wall model (κ_i = h_i/(1 + U h_i), ...;
:meth:`NodeLayers.sync`) instead of into ∫ dh θ v ds: the same iteration, another operator.
No DOLFINx here.
"""

from __future__ import annotations

import math

import numpy as np

from fe_frog.cloop import layout as loop_layout
from fe_frog.physics.walls import ExchangeLaw

__all__ = ["NodeExchange"]

#: the stage is converged when the nodal x repeats to this (relative to max(1, max |x|))
XTOL = loop_layout.NEWTON_RTOL
#: ... or, after this many iterations, when it stalls within 100 XTOL (round-off noise)
STALL_AFTER = 4


class NodeExchange:
    """h per wall node from the laws of a scene (``Bi_contact``, ``Bi_gap_law``).

    Args:
        values: the scene's resolved values.
        Bi: the heat operator's Biot number (the scene's Bi).
        Bi_gap: the constant exchange of the open nodes without ``Bi_gap_law``.
    """

    def __init__(self, values: dict, Bi: float, Bi_gap: float, faces=None) -> None:
        self.Bi, self.Bi_gap = float(Bi), float(Bi_gap)
        if faces is None:  # sink walls alike: one face of every wall node, the scene's laws
            hc, hg = values["Bi_contact"], values["Bi_gap_law"]
            faces = [_Face(None, ExchangeLaw("Bi_contact", hc, "p") if hc is not None else None,
                           ExchangeLaw("Bi_gap_law", hg, "g") if hg is not None else None,
                           self.Bi, self.Bi_gap)]  # fmt: skip
        self.faces: list[_Face] = faces
        self.h_contact, self.h_gap = faces[0].h_contact, faces[0].h_gap
        self.x: np.ndarray | None = None  #: the nodal P (in contact) or gap (open) of h
        self.dh: np.ndarray | None = None  #: h − Bi of the operator in use
        self.version = 0  #: operators formed (the key of the heat operator)
        self.iterations = 0  #: stage re-solves for h

    @staticmethod
    def for_sides(sides, Bi: float) -> NodeExchange | None:
        """The laws of the plate's wall models, or None if every face's are constants.

        ``sides``: ``(name, wall node indices, Walls)`` per face
        (fe_frog.models.plate2d.layers, which take constants as they are).
        """
        if not any(m.varies(True) or m.varies(False) for _, _, m in sides):
            return None
        faces = [_Face(idx, m.h_contact, m.h_gap, m.Bi, m.Bi_gap, name)
                 for name, idx, m in sides]  # fmt: skip
        return NodeExchange({}, Bi, faces[0].Bi_gap, faces)

    @staticmethod
    def wanted(values: dict, Bi: float) -> bool:
        """Whether a scene's exchange differs from the plate's Bi (and Bi_gap) node by node."""
        hc = values["Bi_contact"]
        same = hc is None or (isinstance(hc, int | float) and not isinstance(hc, bool)
                              and float(hc) == Bi)  # fmt: skip
        return values["Bi_gap_law"] is not None or not same

    def varying(self, active: np.ndarray) -> np.ndarray:
        """The nodes whose h depends on their x (a law that is not a constant)."""
        out = np.zeros(active.size, dtype=bool)
        for f in self.faces:
            sel = f.select(active.size)
            for flag in (True, False):
                law = f.law(flag)
                if law is not None and law.const is None:
                    out[sel] |= active[sel] == flag
        return out

    @staticmethod
    def state_x(P: np.ndarray, pen: np.ndarray, active: np.ndarray) -> np.ndarray:
        """x per node: P where in contact, the gap max(−pen, 0) where open."""
        return np.where(active, P, np.maximum(-pen, 0.0))

    def h(self, active: np.ndarray, x: np.ndarray) -> np.ndarray:
        """h per node: its face's law of its x (the constants Bi, Bi_gap without a law)."""
        out = np.empty(x.size)
        for f in self.faces:
            idx = np.arange(x.size) if f.idx is None else f.idx
            for flag in (True, False):
                law = f.law(flag)
                const = (f.Bi if flag else f.Bi_gap) if law is None else law.const
                nodes = idx[active[idx] == flag]
                if const is not None:
                    out[nodes] = const
                    continue
                for i in nodes:  # (a law of a formula or a table is a scalar function)
                    out[i] = law(float(x[i]))
        return out

    def values(self, active: np.ndarray, x: np.ndarray) -> np.ndarray:
        """h − Bi per node (0 at a node in contact without ``Bi_contact``)."""
        return self.h(active, x) - self.Bi

    def moved(self, comm, active: np.ndarray, x_new: np.ndarray, last: float | None) -> tuple:
        """(max |x_new − x| over the varying nodes, its tolerance) (collective)."""
        from mpi4py import MPI

        var = self.varying(active)
        old = self.x if self.x is not None and self.x.size == x_new.size else np.zeros_like(x_new)
        d = float(np.max(np.abs(x_new[var] - old[var]), initial=0.0))
        big = float(np.max(np.abs(x_new[var]), initial=0.0))
        d, big = comm.allreduce(d, op=MPI.MAX), comm.allreduce(big, op=MPI.MAX)
        return d, XTOL * max(1.0, big)

    def converged(self, d: float, tol: float, k: int, d_prev: float | None) -> bool:
        """Converged to round-off: d ≤ tol, or stalled at the noise of the solves."""
        if d <= tol:
            return True
        return (k >= STALL_AFTER and d_prev is not None and d <= 100.0 * tol
                and d >= 0.5 * d_prev and math.isfinite(d))  # fmt: skip

    def describe(self) -> dict:
        """The exchange laws and the iteration counts, for the summary."""
        out = {}
        for f in self.faces:
            laws = {"Bi_contact": f.h_contact.text if f.h_contact is not None else f.Bi,
                    "Bi_gap": f.h_gap.text if f.h_gap is not None else f.Bi_gap}  # fmt: skip
            if f.name == "layer":
                out.update(laws)
            else:
                out["right"] = laws
        return {**out, "operators": self.version, "iterations": self.iterations}


class _Face:
    """The exchange laws of one face's wall nodes (``idx``; None: every wall node)."""

    def __init__(self, idx, h_contact, h_gap, Bi: float, Bi_gap: float, name="layer") -> None:
        self.idx, self.name = idx, name
        self.h_contact, self.h_gap = h_contact, h_gap
        self.Bi, self.Bi_gap = float(Bi), float(Bi_gap)

    def law(self, active: bool):
        return self.h_contact if active else self.h_gap

    def select(self, n: int):
        return slice(None) if self.idx is None else self.idx


class PlateExchange:
    """The per-node exchange hooks of :class:`~fe_frog.models.plate2d.model.PlateThermal`.

    A mixin: it works on the plate's ``el`` (the active set, the wall dofs), ``heat``
    (:meth:`~fe_frog.models.plate2d.heat2d.Heat2D.set_exchange`) and stage counters.
    """

    node_exchange: NodeExchange | None = None

    def _init_exchange(self, values: dict, Bi: float) -> None:
        self._x_dprev: float | None = None
        self._h_frozen = False  # the set and h cycle in this stage: h kept (heat_lagged)
        self._h_sets: set = set()
        if self.layers is not None:  # the laws inside each node's wall model (per face)
            sides = [(sd.key, sd.idx, sd.model) for sd in self.layers.sides]
            self.node_exchange = NodeExchange.for_sides(sides, Bi)
        elif NodeExchange.wanted(values, Bi):
            self.node_exchange = NodeExchange(values, Bi, self.Bi_gap)
            self.gap_exchange = True  # the heat operator follows the wall state
            self.heat.enable_gap(self.Bi_gap)

    def _exchange_from(self, st) -> None:
        """x per node from a wall state of the current active set."""
        ne = self.node_exchange
        ne.x = ne.state_x(st.P, st.pen, self.el.active)

    def _exchange_after(self, total, contact_changed: bool) -> bool:
        """The restage of h after the set's update; True: solve the stage again for h."""
        if self.node_exchange is None:
            return False
        if contact_changed:
            self._exchange_contact(total)
            return False  # (the set's change re-solves the stage)
        return self._exchange_restage(total)

    def _exchange_phase(self, theta) -> None:
        """x per node at a contact event (collective): a solve of θ on the new set."""
        if self.node_exchange is not None:
            self._exchange_from(self.el.solve(theta)[1])

    def _sync_exchange(self) -> None:
        """A new stage (or phase): h of the nodal x on the current set, unfrozen."""
        self._h_frozen = False
        self._h_sets = set()
        self._apply_exchange()

    def _exchange_contact(self, total) -> None:
        """The active set changed in the stage: h follows it, unless the set comes back.

        A set seen before in this stage means that the contact and the exchange cycle (a
        law with h_contact(0) ≠ h_gap(0) cools a node differently on either side of the
        transition): h is then kept for the rest of the stage while the elastic set
        settles, as plate2d does for ``Bi_gap`` (counted in ``heat_set_lagged``).
        """
        key = self.el._key()
        if self._h_frozen or key in self._h_sets:
            if not self._h_frozen:
                self.heat_lagged += 1
            self._h_frozen = True
            return
        self._h_sets.add(key)
        self._exchange_from(total)
        self._apply_exchange()

    def _apply_exchange(self) -> None:
        """The heat operator of h(x) on the current active set (collective; cached by key).

        With wall layers (fe_frog.models.plate2d.layers) h enters each node's wall model
        (κ_i = h_i/(1 + U h_i), ...): the layers' operator of this h is selected, every time
        (their load follows the stage's layer history too).
        """
        from mpi4py import MPI

        ne = self.node_exchange
        act = self.el.active
        if ne.x is None or ne.x.size != act.size:
            ne.x = np.zeros(act.size)
        h = ne.h(act, ne.x)
        dh = h - ne.Bi
        same = ne.dh is not None and np.array_equal(dh, ne.dh)
        same = self.comm.allreduce(bool(same), op=MPI.LAND)
        if self.layers is not None:
            if not same:
                ne.dh = dh
                ne.version += 1
            self.layers.sync(h, ne.version)
            return
        if same:
            return
        ne.dh = dh
        if not self.comm.allreduce(bool(np.any(dh != 0.0)), op=MPI.LOR):
            self.heat.set_open(None, None)  # h = Bi everywhere: the constant operator
        else:
            ne.version += 1
            self.heat.set_exchange(("h", ne.version), self.el.wall, dh)
        self._hom = {}  # Θ_hom of another operator is not reused

    def _exchange_restage(self, st) -> bool:
        """The stage's own nodal x moved h beyond round-off: adopt it; True: solve again."""
        ne = self.node_exchange
        if self._h_frozen:
            return False
        if self._stage_restages == 0:
            self._x_dprev = None
        x_new = ne.state_x(st.P, st.pen, self.el.active)
        d, tol = ne.moved(self.comm, self.el.active, x_new, None)
        done = ne.converged(d, tol, self._stage_restages, self._x_dprev)
        self._x_dprev = d
        ne.x = x_new
        if done:
            return False
        ne.iterations += 1
        self._apply_exchange()
        return True
