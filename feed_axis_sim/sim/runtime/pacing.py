"""Realtime pacing of a fixed-rate loop on the run's clock: what is due at a clock reading.

Simulated time follows the clock: a late timer does not stretch it. The plant integrates
every period that is due (:class:`PeriodsDue`, the late ones counted as caught up); the
setpoint generator publishes the samples due, a sample ahead, and of those it missed only the
newest ``CATCH_UP`` (:class:`SamplesDue`): older ones are skipped, the seq gap shows it,
rather than the profile shifting in time.
"""
from __future__ import annotations

from feed_axis_sim.sim.runtime.clock import NsClock
from feed_axis_sim.basics.timebase import NS_PER_S

__all__ = ["CATCH_UP", "LEAD", "elapsed_periods", "PeriodsDue", "SamplesDue"]

#: realtime: how many samples a late generator tick still publishes (older ones are skipped)
CATCH_UP = 20
#: realtime: samples published ahead of their time, as an interpolator hands the drive the
#: setpoint of the next cycle: the controller has setpoint k when state k comes
LEAD = 1


def elapsed_periods(now_ns: int, origin_ns: int, rate_hz: int) -> int:
    """Whole periods of a loop at ``rate_hz`` [Hz] from ``origin_ns`` to ``now_ns`` [ns]
    (0 before the origin)."""
    return max(0, (now_ns - origin_ns) * int(rate_hz) // NS_PER_S)


class PeriodsDue:
    """The realtime plant's periods: period k is integrated once k + 1 periods have elapsed
    since tick 0; a late tick integrates every due period and counts those beyond the first.

    Parameters
    ----------
    rate_hz : int
        [Hz] The control rate.
    n_periods : int
        Periods of the run (none is due beyond).
    clock : NsClock
        [ns] The loop clock.
    """

    def __init__(self, rate_hz: int, n_periods: int, clock: NsClock) -> None:
        self.rate_hz, self.n_periods, self.clock = int(rate_hz), int(n_periods), clock
        self.origin_ns = 0
        self.caught_up = 0          # periods integrated late, in a catch-up

    def start(self) -> int:
        """Tick 0 now; returns its clock reading [ns]."""
        self.origin_ns = self.clock()
        return self.origin_ns

    def due(self) -> int:
        """How many periods are due by now (the plant integrates while its k is below)."""
        return min(self.n_periods, elapsed_periods(self.clock(), self.origin_ns, self.rate_hz))

    def integrated(self, steps: int) -> None:
        """A tick integrated ``steps`` periods: all but one were late."""
        self.caught_up += max(0, steps - 1)


class SamplesDue:
    """The realtime generator's samples: sample j is published at (j - LEAD) periods after the
    plant's tick 0; a late tick publishes the newest CATCH_UP of those it missed.

    Parameters
    ----------
    rate_hz : int
        [Hz] The setpoint rate.
    n_samples : int
        Samples of the run (the last one is never passed).
    clock : NsClock
        [ns] The loop clock.
    """

    def __init__(self, rate_hz: int, n_samples: int, clock: NsClock) -> None:
        self.rate_hz, self.n_samples, self.clock = int(rate_hz), int(n_samples), clock
        self.origin_ns = 0
        self.next = 0               # the next sample to publish
        self.skipped = 0            # samples a late tick did not publish

    def start(self, origin_ns: int) -> None:
        """Count from ``origin_ns`` (the plant's tick 0), or from now when that is unknown
        (0) or ahead of this clock."""
        now = self.clock()
        self.origin_ns = origin_ns if 0 < origin_ns <= now else now

    def due(self) -> range:
        """The samples to publish now, in order; :attr:`next` moves past them."""
        last = min(elapsed_periods(self.clock(), self.origin_ns, self.rate_hz) + LEAD, self.n_samples - 1)
        first = max(self.next, last - CATCH_UP + 1)
        self.skipped += first - self.next
        self.next = max(self.next, last + 1)
        return range(first, last + 1)
