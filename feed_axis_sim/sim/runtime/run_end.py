"""The end of a run at a node: DONE can overtake the last stream samples (topics are not
ordered against each other), so a lockstep node finishes once its work is complete, or
``END_GRACE_S`` after DONE at the latest; a realtime node finishes at once."""
from __future__ import annotations

from feed_axis_sim.sim.runtime.clock import NsClock, monotonic_ns
from feed_axis_sim.basics.timebase import seconds

__all__ = ["END_GRACE_S", "RunEnd"]

#: lockstep: how long after DONE a node waits for the rest of its inputs [s]
END_GRACE_S = 2.0


class RunEnd:
    """When a node leaves the run, on an injected clock [ns]."""

    def __init__(self, clock: NsClock = monotonic_ns, grace: float = END_GRACE_S) -> None:
        self.clock, self.grace = clock, grace
        self.done_ns: int | None = None

    def done(self) -> bool:
        """The plant said DONE or FAULT: True the first time."""
        if self.done_ns is not None:
            return False
        self.done_ns = self.clock()
        return True

    @property
    def announced(self) -> bool:
        """Whether the plant has said DONE or FAULT (:meth:`done` was called)."""
        return self.done_ns is not None

    def over(self, realtime: bool, work_complete: bool) -> bool:
        """May the node finish now?"""
        if self.done_ns is None:
            return False
        return realtime or work_complete or float(seconds(self.clock() - self.done_ns)) > self.grace
