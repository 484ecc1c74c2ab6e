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
A constant law costs one operator per contact set, as ``Bi_gap`` does. No DOLFINx here.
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

    def __init__(self, values: dict, Bi: float, Bi_gap: float) -> None:
        hc, hg = values["Bi_contact"], values["Bi_gap_law"]
        self.h_contact = ExchangeLaw("Bi_contact", hc, "p") if hc is not None else None
        self.h_gap = ExchangeLaw("Bi_gap_law", hg, "g") if hg is not None else None
        self.Bi, self.Bi_gap = float(Bi), float(Bi_gap)
        self.x: np.ndarray | None = None  #: the nodal P (in contact) or gap (open) of h
        self.dh: np.ndarray | None = None  #: h − Bi of the operator in use
        self.version = 0  #: operators formed (the key of the heat operator)
        self.iterations = 0  #: stage re-solves for h

    @staticmethod
    def wanted(values: dict, Bi: float) -> bool:
        """Whether a scene's exchange differs from the plate's Bi (and Bi_gap) node by node."""
        hc = values["Bi_contact"]
        same = hc is None or (isinstance(hc, int | float) and not isinstance(hc, bool)
                              and float(hc) == Bi)  # fmt: skip
        return values["Bi_gap_law"] is not None or not same

    def _law(self, active: bool):
        return self.h_contact if active else self.h_gap

    def varying(self, active: np.ndarray) -> np.ndarray:
        """The nodes whose h depends on their x (a law that is not a constant)."""
        out = np.zeros(active.size, dtype=bool)
        for flag in (True, False):
            law = self._law(flag)
            if law is not None and law.const is None:
                out |= active == flag
        return out

    @staticmethod
    def state_x(P: np.ndarray, pen: np.ndarray, active: np.ndarray) -> np.ndarray:
        """x per node: P where in contact, the gap max(−pen, 0) where open."""
        return np.where(active, P, np.maximum(-pen, 0.0))

    def values(self, active: np.ndarray, x: np.ndarray) -> np.ndarray:
        """h − Bi per node (0 at a node in contact without ``Bi_contact``)."""
        dh = np.empty(x.size)
        closed = self.Bi if self.h_contact is None else None
        opened = self.Bi_gap if self.h_gap is None else None
        for i, (a, xi) in enumerate(zip(active, x, strict=True)):
            const = closed if a else opened
            h = const if const is not None else self._law(bool(a))(float(xi))
            dh[i] = h - self.Bi
        return dh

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
        return {
            "Bi_contact": self.h_contact.text if self.h_contact is not None else self.Bi,
            "Bi_gap": self.h_gap.text if self.h_gap is not None else self.Bi_gap,
            "operators": self.version,
            "iterations": self.iterations,
        }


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
        if NodeExchange.wanted(values, Bi):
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
        """The heat operator of h(x) on the current active set (collective; cached by key)."""
        from mpi4py import MPI

        ne = self.node_exchange
        act = self.el.active
        if ne.x is None or ne.x.size != act.size:
            ne.x = np.zeros(act.size)
        dh = ne.values(act, ne.x)
        same = ne.dh is not None and np.array_equal(dh, ne.dh)
        if self.comm.allreduce(bool(same), op=MPI.LAND):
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
