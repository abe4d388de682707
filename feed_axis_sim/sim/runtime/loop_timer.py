"""Period statistics of a fixed-rate loop, on an injected clock, bounded in memory."""
from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

__all__ = ["LoopTimer"]


class LoopTimer:
    """Measures the period of a fixed-rate loop: mean, p99, max, overruns (period > 1.5 T),
    on the loop's own ``clock`` [s] (the wall clock, or ROS time with use_sim_time).

    Bounded in memory and time however long the run: the periods go into a histogram of
    ``BIN_S`` bins (the p99 is read from it, to that resolution; longer periods than the
    histogram holds count in its last bin), the mean and the max are exact."""

    BIN_S = 10e-6
    N_BINS = 20_000         # 0.2 s

    def __init__(self, period: float, clock: Callable[[], float] = time.perf_counter) -> None:
        self.period = period
        self.clock = clock
        self._last: float | None = None
        self.counts = np.zeros(self.N_BINS, dtype=np.int64)
        self.cycles = self.overruns = 0
        self.total = self.max = 0.0
        # the window since the last window_stats(): the totals then, and its own max
        self._w0 = (self.counts.copy(), 0, 0.0, 0)
        self._wmax = 0.0

    def tick(self) -> None:
        now = self.clock()
        if self._last is not None:
            dt = now - self._last
            self.counts[min(int(dt / self.BIN_S), self.N_BINS - 1)] += 1
            self.cycles += 1
            self.total += dt
            self.max = max(self.max, dt)
            self._wmax = max(self._wmax, dt)
            self.overruns += dt > 1.5 * self.period
        self._last = now

    def _stats(self, counts: np.ndarray, cycles: int, total: float, pmax: float, overruns: int) -> dict[str, float]:
        if not cycles:
            return {"period_mean_s": math.nan, "period_p99_s": math.nan, "period_max_s": math.nan,
                    "overruns": 0, "cycles": 0}
        k = int(np.searchsorted(np.cumsum(counts), 0.99 * cycles))
        return {"period_mean_s": total / cycles, "period_p99_s": min((k + 1) * self.BIN_S, pmax),
                "period_max_s": pmax, "overruns": int(overruns), "cycles": int(cycles)}

    def stats(self) -> dict[str, float]:
        """The whole run."""
        return self._stats(self.counts, self.cycles, self.total, self.max, self.overruns)

    def window_stats(self) -> dict[str, float]:
        """Since the last call (then a new window starts): what a soak samples."""
        c0, n0, t0, o0 = self._w0
        out = self._stats(self.counts - c0, self.cycles - n0, self.total - t0, self._wmax, self.overruns - o0)
        self._w0, self._wmax = (self.counts.copy(), self.cycles, self.total, self.overruns), 0.0
        return out
