"""Period statistics of a fixed-rate loop, on an injected clock, bounded in memory."""
from __future__ import annotations

import math
import time

import numpy as np

from feed_axis_sim.sim.runtime.clock import NsClock
from feed_axis_sim.basics.timebase import seconds

__all__ = ["LoopTimer"]


class LoopTimer:
    """Measures the period of a fixed-rate loop: mean, p99, max, overruns (period > 1.5 T),
    on the loop's own ``clock`` [ns] (the wall clock, or ROS time with use_sim_time); the
    statistics are reported in seconds.

    Bounded in memory and time however long the run: the periods go into a histogram of
    ``BIN_NS`` bins (the p99 is read from it, to that resolution; longer periods than the
    histogram holds count in its last bin), the mean and the max are exact.

    Parameters
    ----------
    period_ns : int
        [ns] The loop's nominal period T.
    clock : NsClock
        [ns] The loop's clock.
    """

    BIN_NS = 10_000
    N_BINS = 20_000         # 0.2 s

    def __init__(self, period_ns: int, clock: NsClock = time.perf_counter_ns) -> None:
        self.period_ns = int(period_ns)
        self.clock = clock
        self._last: int | None = None
        self.counts = np.zeros(self.N_BINS, dtype=np.int64)
        self.cycles = self.overruns = 0
        self.total_ns = self.max_ns = 0
        # the window since the last window_stats(): the totals then, and its own max
        self._w0 = (self.counts.copy(), 0, 0, 0)
        self._wmax_ns = 0

    def tick(self) -> None:
        """One cycle of the loop: the period since the previous tick enters the statistics (none at the first)."""
        now = self.clock()
        if self._last is not None:
            dt = now - self._last
            self.counts[min(dt // self.BIN_NS, self.N_BINS - 1)] += 1
            self.cycles += 1
            self.total_ns += dt
            self.max_ns = max(self.max_ns, dt)
            self._wmax_ns = max(self._wmax_ns, dt)
            self.overruns += 2 * dt > 3 * self.period_ns
        self._last = now

    def _stats(self, counts: np.ndarray, cycles: int, total_ns: int, max_ns: int, overruns: int) -> dict[str, float]:
        if not cycles:
            return {"period_mean_s": math.nan, "period_p99_s": math.nan, "period_max_s": math.nan,
                    "overruns": 0, "cycles": 0}
        k = int(np.searchsorted(np.cumsum(counts), 0.99 * cycles))
        return {"period_mean_s": seconds(total_ns / cycles), "period_p99_s": seconds(min((k + 1) * self.BIN_NS, max_ns)),
                "period_max_s": seconds(max_ns), "overruns": int(overruns), "cycles": int(cycles)}

    def stats(self) -> dict[str, float]:
        """The whole run."""
        return self._stats(self.counts, self.cycles, self.total_ns, self.max_ns, self.overruns)

    def window_stats(self) -> dict[str, float]:
        """Since the last call (then a new window starts): what a soak samples."""
        c0, n0, t0, o0 = self._w0
        out = self._stats(self.counts - c0, self.cycles - n0, self.total_ns - t0, self._wmax_ns, self.overruns - o0)
        self._w0, self._wmax_ns = (self.counts.copy(), self.cycles, self.total_ns, self.overruns), 0
        return out
