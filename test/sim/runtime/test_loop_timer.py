"""LoopTimer: the period statistics every realtime node reports, bounded however long it runs."""
from __future__ import annotations

import numpy as np
import pytest

from feed_axis_sim.sim.runtime import LoopTimer


def _ns_clock(periods_s):
    """A clock [ns] that advances by ``periods_s`` [s] on each call after the first."""
    t = iter(np.concatenate([[0], np.cumsum(np.round(np.asarray(periods_s) * 1e9).astype(np.int64))]))
    return lambda: int(next(t))


def _timer_over(periods):
    lt = LoopTimer(1_000_000, clock=_ns_clock(periods))
    for _ in range(len(periods) + 1):
        lt.tick()
    return lt


def test_loop_statistics_match_the_periods_to_the_histograms_resolution():
    rng = np.random.default_rng(1)
    periods = 1e-3 + rng.exponential(50e-6, 20_000)
    periods[::1000] = 4e-3                              # 20 late cycles
    periods[7] = 0.5                                    # beyond the histogram: exact max, last bin
    periods = np.round(periods * 1e9) * 1e-9            # the clock counts ns
    s = _timer_over(periods).stats()
    assert s["cycles"] == len(periods)
    assert s["period_mean_s"] == pytest.approx(periods.mean(), rel=1e-12)
    assert s["period_max_s"] == pytest.approx(0.5, rel=1e-12)
    assert s["overruns"] == int(np.sum(periods > 1.5e-3))
    assert abs(s["period_p99_s"] - np.percentile(periods, 99)) <= LoopTimer.BIN_NS * 1e-9


def test_loop_statistics_keep_their_memory_however_long_the_run():
    lt = _timer_over(np.full(50_000, 1e-3))
    assert lt.counts.size == LoopTimer.N_BINS and lt.stats()["cycles"] == 50_000


def test_the_window_holds_the_periods_since_the_last_report():
    """window_stats (the 1 s windows on /diagnostics that the soak samples) covers only the
    periods since its last call; the whole-run statistics go on."""
    lt = LoopTimer(1_000_000, clock=_ns_clock(np.r_[np.full(100, 1e-3), np.full(50, 3e-3)]))
    for _ in range(101):
        lt.tick()
    first = lt.window_stats()
    for _ in range(50):
        lt.tick()
    second = lt.window_stats()
    assert first["cycles"] == 100 and first["overruns"] == 0
    assert first["period_max_s"] == pytest.approx(1e-3)
    assert second["cycles"] == 50 and second["overruns"] == 50
    assert second["period_mean_s"] == pytest.approx(3e-3) and second["period_max_s"] == pytest.approx(3e-3)
    assert lt.stats()["cycles"] == 150 and lt.window_stats()["cycles"] == 0
