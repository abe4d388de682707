"""Pairing each state with the setpoint the schedule holds at its tick (controller, monitor)."""
from __future__ import annotations

import time
from collections import deque
from typing import Any, Callable

from feed_axis_sim.control.guard import extrapolate
from feed_axis_sim.sim.runtime.clock import NsClock
from feed_axis_sim.sim.runtime.policy import STALE_S
from feed_axis_sim.basics.timebase import seconds

__all__ = ["SetpointJoin"]


class SetpointJoin:
    """Pairs each state with the setpoint the schedule holds at its tick.

    Lockstep: state k goes with setpoint k // d_sp, waiting (in order) while that setpoint is
    still on its way; the two topics are not ordered against each other. Realtime: the
    generator publishes each sample a period ahead (an interpolator hands the drive the
    setpoint of the next cycle), so state k goes with setpoint k // d_sp at once, and a missing
    one is bridged from the newest older one (:meth:`setpoint_for`); ``handle_in_realtime``
    says whether a state triggers ``handle`` at once (the monitor) or the node asks itself (the
    controller).

    Parameters
    ----------
    d_sp : int
        Control ticks per setpoint sample.
    lockstep : bool
        Lockstep pairing (in order, waiting) or realtime (latest, bridged).
    handle : callable
        ``handle(setpoint, state)`` for each pair.
    handle_in_realtime : bool
        Realtime: a state triggers ``handle`` at once.
    setpoint_period_ns : int
        [ns] The setpoint stream's period.
    clock : NsClock
        [ns] The loop's clock (arrival times of the setpoints).
    """

    #: realtime: how many recent setpoints are kept by seq
    RECENT = 64

    def __init__(self, d_sp: int, lockstep: bool, handle: Callable[[Any, Any], None],
                 handle_in_realtime: bool, setpoint_period_ns: int,
                 clock: NsClock = time.perf_counter_ns) -> None:
        self.clock = clock
        self.d_sp, self.lockstep, self.handle = d_sp, lockstep, handle
        self.handle_in_realtime = handle_in_realtime
        self.setpoints: dict[int, Any] = {}
        self.pending: deque[Any] = deque()
        self.latest_setpoint: Any = None
        self.latest_state: Any = None
        self.n_done = 0
        self.setpoint_arrival_ns = clock()
        self.setpoint_period = seconds(setpoint_period_ns)
        self.grace_ns = 3 * setpoint_period_ns // 2     # an on-time sample may come up to a period late
        self.recent: dict[int, Any] = {}        # realtime: by seq

    def add_setpoint(self, sp: Any) -> None:
        """A setpoint arrived: its arrival time noted; lockstep, pairs the states waiting for it.

        Lockstep refuses (and counts in ``duplicates``) a sample whose seq it already holds or
        one older than the setpoint tick last paired. Realtime keeps the ``RECENT`` newest by seq.
        """
        if self.lockstep:
            # a duplicated seq keeps the first sample; one older than the tick being paired
            # is done with: neither may change a paired value or stay in memory
            if sp.seq in self.setpoints or sp.seq < self._last_j:
                self.duplicates += 1
                return
        self.latest_setpoint = sp
        self.setpoint_arrival_ns = self.clock()
        if self.lockstep:
            self.setpoints[sp.seq] = sp
            self._drain()
        else:
            self.recent[sp.seq] = sp
            if len(self.recent) > self.RECENT:
                del self.recent[min(self.recent)]

    duplicates = 0
    _last_j = 0         # the setpoint tick of the last paired state

    def add_state(self, st: Any) -> None:
        """A state arrived: lockstep, queued and paired in order as its setpoint is there;
        realtime with ``handle_in_realtime``, handled at once with :meth:`setpoint_for` (once any
        setpoint has arrived)."""
        self.latest_state = st
        if self.lockstep:
            self.pending.append(st)
            self._drain()
        elif self.handle_in_realtime and self.latest_setpoint is not None:
            self.handle(self.setpoint_for(st), st)
            self.n_done += 1

    def setpoint_for(self, st: Any) -> Any:
        """Realtime: the setpoint of state ``st``'s tick; missing, the newest older one continued
        over the samples in between, stopped beyond STALE_S (a silent generator's stream
        holds), or the latest by arrival (:meth:`current_setpoint`) when none is older. A
        setpoint without velocity (a pulse train) holds."""
        j = st.seq // self.d_sp
        sp = self.recent.get(j)
        if sp is not None:
            return sp
        older = [s for s in self.recent if s < j]
        if not older:
            return self.current_setpoint(self.clock())
        sp = self.recent[max(older)]
        if not hasattr(sp, "velocity"):
            return sp
        gap = (j - sp.seq) * self.setpoint_period
        return extrapolate(sp, min(gap, STALE_S), stop=gap > STALE_S)

    def current_setpoint(self, now_ns: int) -> Any:
        """Realtime: the latest setpoint, continued over the periods the stream has missed
        beyond ``grace`` (a late generator is not a following error), and stopped where the
        stream went stale (STALE_S). A setpoint without velocity (a pulse train) holds."""
        sp = self.latest_setpoint
        age_ns = now_ns - self.setpoint_arrival_ns
        if age_ns <= self.grace_ns or not hasattr(sp, "velocity"):
            return sp
        age = seconds(age_ns)
        return extrapolate(sp, min(age, STALE_S) - seconds(self.grace_ns), stop=age > STALE_S)

    def _drain(self) -> None:
        while self.pending:
            st = self.pending[0]
            j = st.seq // self.d_sp
            sp = self.setpoints.get(j)
            if sp is None:
                return          # the setpoint of this tick is still on its way
            self.pending.popleft()
            for old in range(self._last_j, j):   # held setpoints before j are done with
                self.setpoints.pop(old, None)
            self._last_j = j
            self.handle(sp, st)
            self.n_done += 1
