"""What a node waiting at start-up says: at once which peers or matches it waits for, then
every ``REPORT_EVERY_S`` what has arrived and what is still missing, naming only what is
missing (a peer that is up but waits itself is not missing: it names its own wait).

The start-up timeout counts from the process's start (``nodes.stop.STARTED_NS``, noted when
the executable takes over its stop signals, before its imports), so ``startup_timeout`` is
what a person at the terminal sees: the process ends that long after it was started.
"""
from __future__ import annotations

from typing import Sequence

from feed_axis_sim.sim.runtime.clock import NsClock, monotonic_ns
from feed_axis_sim.basics.timebase import NS_PER_S, seconds

__all__ = ["REPORT_EVERY_S", "StartupReport", "describe_wait", "missing_of"]

#: [s] how often a waiting node repeats what it waits for
REPORT_EVERY_S = 5.0

def missing_of(expected: Sequence[str], present: Sequence[str]) -> list[str]:
    """The names of ``expected`` not in ``present``, in the order expected."""
    have = set(present)
    return [n for n in expected if n not in have]


def describe_wait(missing: Sequence[str], arrived: Sequence[str], waited_s: float, timeout_s: float) -> str:
    """One log line of a wait: what is missing, what has arrived, how long it has waited of
    its timeout."""
    text = f"waiting for {'; '.join(missing)}"
    if arrived:
        text += f" (arrived: {', '.join(arrived)})"
    return text + f" [{waited_s:.0f} s of startup_timeout {timeout_s:g} s]"


class StartupReport:
    """When a waiting node logs its wait: ``every`` [s] after it began (its executable said at
    once which peers it waits for, :func:`feed_axis_sim.nodes.entry.announce_start`), then
    every ``every`` since its last line; :meth:`restart` begins a new phase of the wait.

    Parameters
    ----------
    every : float
        [s] Between two lines.
    clock : NsClock
        [ns] The clock the interval is measured on.
    """

    def __init__(self, every: float = REPORT_EVERY_S, clock: NsClock = monotonic_ns) -> None:
        self.every_ns = int(every * NS_PER_S)
        self.clock = clock
        self.last_ns = clock()
        self.lines = 0

    def due(self) -> bool:
        """Is a line due now? (True marks it as given.)"""
        now = self.clock()
        if now - self.last_ns < self.every_ns:
            return False
        self.last_ns = now
        self.lines += 1
        return True

    def restart(self) -> None:
        """A new phase of the wait (its first line ``every`` from now)."""
        self.last_ns = self.clock()

    def since_last(self) -> float:
        """[s] Since the last line (or the start of the wait)."""
        return float(seconds(self.clock() - self.last_ns))
