"""The coupler's events: stick and slip, contact loss and closure, located inside a step.

:class:`Events` is the part of :class:`~fe_frog.engine.coupler.Coupler` that decides the
body's mode (stick while |m0 h_F| ≤ F0 p, F0 the static coefficient of eq. (43)),
evaluates the event functions of a trial step (the slip condition in stick, the
velocity's reversal in slip; p < 0 in contact, a positive reaction while the contact is
open), locates the switching instant by the Illinois method on the step length, switches
to the new phase, and stops a run whose events chatter (a Zeno point). A mixin: the state
it works on is the coupler's, and it calls the coupler's trial step and rank agreement.
"""

from __future__ import annotations

from fe_frog.cloop import layout as loop_layout
from fe_frog.engine.state import SLIP_BWD, SLIP_FWD, STICK, RunStopped, Snapshot

__all__ = ["CHATTER_EVENTS", "Events"]

#: located events in a row, each with a step below dt_min, that stop a run (chatter)
CHATTER_EVENTS = 8


class Events:
    """Mode decisions and event location of :class:`~fe_frog.engine.coupler.Coupler` (a mixin)."""

    # ----------------------------------------------------------------- modes
    def _mode_at_rest(self, snap: Snapshot, hF: float) -> int:
        if self.body.sticks(hF, snap.p):
            return STICK
        return SLIP_FWD if self.m0 * hF > 0 else SLIP_BWD

    def _stick_coefficient(self, snap: Snapshot) -> float:
        return self.m0 * snap.hF / snap.p if snap.p > 0.0 else 0.0

    # ----------------------------------------------------------------- events
    def _event_function(self, stages: list[Snapshot], mode: int) -> float:
        """> 0 once the mode must change: slip condition in stick, reversal in slip."""
        end = stages[-1]
        if mode == STICK:
            return abs(self.m0 * end.hF) - self.body.F0 * end.p
        return -mode * end.zd

    def _contact_function(self, stages: list[Snapshot]) -> float:
        """> 0 once the contact must change: p < 0 in contact, reaction > 0 while open."""
        end = stages[-1]
        return end.reaction if self.contact_open else -end.p

    def _locate_event(
        self, dt: float, mode: int, phi_dt: float, scheme=None, *, contact: bool = False
    ) -> float:
        """Locate the switching instant in (0, dt] by the Illinois method on step length.

        ``contact``: the event of :meth:`_contact_function` (loss or closure) instead of
        the body's stick/slip switch.
        """
        now = self.now
        if contact:
            fa = self.th.pressure(now.theta) if self.contact_open else -now.p
        elif mode == STICK:
            fa = abs(self.m0 * self.h_F(self.tau)) - self.body.F0 * now.p
        else:
            fa = -mode * now.zd
        fa = min(fa, -loop_layout.EVENT_PHI_FLOOR)  # φ(0) < 0: the mode was valid at the start
        a, b, fb = 0.0, dt, phi_dt
        tol = loop_layout.EVENT_RTOL * max(1.0, self.tau) + loop_layout.EVENT_ATOL
        side = 0
        for _ in range(loop_layout.EVENT_MAX_ITER):
            if b - a <= tol:
                break
            m = b - fb * (b - a) / (fb - fa)
            if not a < m < b or fb - fa == 0.0:
                m = 0.5 * (a + b)
            trial = self._trial(m, mode, keep=False, scheme=scheme)
            phi = self._contact_function(trial) if contact else self._event_function(trial, mode)
            (fm,) = self._agree(phi)
            self.counters.event_trials += 1
            if fm > 0.0:
                b, fb = m, fm
                if side == -1:
                    fa *= 0.5
                side = -1
            else:
                a, fa = m, fm
                if side == 1:
                    fb *= 0.5
                side = 1
            if fm == 0.0:
                a = b = m
                break
        # the far end: the new mode is strictly admissible there (no zero-length chatter)
        return b

    def _switch_contact(self, event: str) -> None:
        """After a located contact loss or closure: p = 0 at that instant, the new phase."""
        now = self.now
        self.counters.events += 1
        now.p = now.g = 0.0
        if event == "contact-loss":
            self.counters.contact_loss += 1
            self.contact_open = True
            now.F = 0.0
        else:
            self.counters.contact_closure += 1
            self.contact_open = False
            now.F = self.body.coefficient(now.zd)[0]
            if self.set_valued:
                self.mode = self._mode_at_rest(now, now.hF)
                if now.zd != 0.0:
                    self.mode = SLIP_FWD if now.zd > 0 else SLIP_BWD
                now.F = (
                    self._stick_coefficient(now)
                    if self.mode == STICK
                    else self.body.coefficient(now.zd, self.mode)[0]
                )
        self.dt_prev = None  # a kink: restart multistep history

    def _switch_mode(self, event: str) -> None:
        now = self.now
        self.counters.events += 1
        if event == "stick-to-slip":
            self.counters.stick_to_slip += 1
            self.mode = SLIP_FWD if self.m0 * now.hF > 0 else SLIP_BWD
        else:
            now.zd = 0.0
            now.g = 0.0
            self.mode = self._mode_at_rest(now, now.hF)
            if self.mode == STICK:
                self.counters.slip_to_stick += 1
                now.F = self._stick_coefficient(now)
        self.dt_prev = None  # a kink: restart multistep history

    def _check_chatter(self, dt: float, event: str | None) -> None:
        """Stop when located events follow each other with steps below dt_min.

        Contact loss and closure (or stick and slip) can alternate ever faster at a
        grazing contact, a Zeno point: each located step is shorter than the last, time
        stops advancing and the run would never end. After :data:`CHATTER_EVENTS` such
        events in a row the run stops with a diagnosis instead (both engines: the
        compiled loop hands its rows through the same check).
        """
        if event is not None and dt < self.controller.dt_min:
            self._chatter = getattr(self, "_chatter", 0) + 1
            if self._chatter >= CHATTER_EVENTS:
                raise RunStopped(
                    "dt-underflow",
                    f"at tau = {self.tau:.6g}: {self._chatter} {event} events in a row with "
                    f"steps below dt_min = {self.controller.dt_min:g} (the events chatter: "
                    "a grazing contact or stick); change the loads or the initial state, or "
                    "use contact = 'bilateral' / friction = 'regularized'",
                )
        else:
            self._chatter = 0
