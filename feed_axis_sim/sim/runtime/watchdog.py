"""Bounded waits of a node without its launcher: start-up and lockstep progress.

Under ``ros2 run`` or ``ros2 launch`` nothing else stops a lockstep graph whose peer is
missing or died: each node watches its own wait and gives up after a bounded time, naming
what it waited for.
"""
from __future__ import annotations

from feed_axis_sim.sim.runtime.clock import NsClock, monotonic_ns
from feed_axis_sim.basics.timebase import seconds

__all__ = ["LOCKSTEP_STALL_S", "ProgressWatchdog"]

#: lockstep: how long a running node waits for its next input before it stops the run [s]
LOCKSTEP_STALL_S = 10.0


class ProgressWatchdog:
    """Time since the last progress on an injected clock.

    Parameters
    ----------
    timeout : float
        [s] Silence after which :meth:`expired` is true.
    clock : NsClock
        [ns] The clock the silence is measured on.
    since_ns : int, optional
        [ns] The silence began then on ``clock`` (default: now), e.g. the process's start.
    """

    def __init__(self, timeout: float, clock: NsClock = monotonic_ns, since_ns: int | None = None) -> None:
        self.timeout = timeout
        self.clock = clock
        self.last_ns = clock() if since_ns is None else min(int(since_ns), clock())

    def feed(self) -> None:
        """Progress now."""
        self.last_ns = self.clock()

    def silent_for(self) -> float:
        """[s] Since the last progress (or the start)."""
        return float(seconds(self.clock() - self.last_ns))

    def expired(self) -> bool:
        """Silent for longer than the timeout."""
        return self.silent_for() > self.timeout
