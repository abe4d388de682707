"""Lockstep: the setpoint stream runs ahead of the simulated clock by a bounded number of ticks.

The stream does not depend on the state, so the generator publishes ahead of /clock and stays
off the critical path; the bound keeps its reliable history (and its readers' queues) finite.
A sample the history cannot take now is published again on the next clock: nothing is skipped.
"""
from __future__ import annotations

from typing import Callable

__all__ = ["LOOKAHEAD", "Lookahead"]

#: how many control ticks the generator may run ahead of /clock, beyond one clock period
#: (the plant publishes /clock every ``clock_divider`` ticks)
LOOKAHEAD = 32


class Lookahead:
    """The lockstep setpoint stream's position against the simulated clock.

    Parameters
    ----------
    n_samples : int
        Samples of the run.
    d_sp : int
        Control ticks per setpoint sample.
    clock_divider : int
        Control ticks per /clock message.
    """

    def __init__(self, n_samples: int, d_sp: int, clock_divider: int) -> None:
        self.n_samples, self.d_sp = int(n_samples), int(d_sp)
        self.ahead = (LOOKAHEAD + int(clock_divider)) // self.d_sp
        self.next = 0               # the next sample to publish
        self.refused = 0            # publishes the history refused (each retried)

    def limit(self, clock_tick: int) -> int:
        """The first sample not to publish yet at simulated control tick ``clock_tick``."""
        return min(self.n_samples, clock_tick // self.d_sp + self.ahead)

    def publish_ahead(self, clock_tick: int, publish: Callable[[int], bool]) -> None:
        """``publish(j)`` every sample up to the limit in order; ``publish`` returns False when
        the history is full, and the sample waits for the next call."""
        limit = self.limit(clock_tick)
        while self.next < limit:
            if not publish(self.next):
                self.refused += 1
                return
            self.next += 1

    def complete(self) -> bool:
        """Every sample of the run published."""
        return self.next >= self.n_samples
