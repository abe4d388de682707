"""Realtime pacing: the plant integrates every due period (the late ones counted); the
generator publishes a sample ahead, and a late tick catches up at most CATCH_UP samples and
skips the older ones."""
from __future__ import annotations

from feed_axis_sim.sim.runtime.pacing import CATCH_UP, LEAD, PeriodsDue, SamplesDue, elapsed_periods


def test_elapsed_periods_are_whole_periods_and_none_before_the_origin():
    assert elapsed_periods(10_000_000, 0, 1000) == 10
    assert elapsed_periods(9_999_999, 0, 1000) == 9
    assert elapsed_periods(0, 5_000_000, 1000) == 0


def test_the_plant_integrates_every_due_period_and_counts_the_late_ones(clock):
    pace = PeriodsDue(1000, 50, clock)
    pace.start()
    clock.advance(1e-3)
    assert pace.due() == 1
    pace.integrated(1)
    clock.advance(7e-3)                 # a tick 7 periods late: every period is integrated
    assert pace.due() == 8
    pace.integrated(7)
    assert pace.caught_up == 6
    clock.advance(1.0)
    assert pace.due() == 50             # never beyond the run


def test_the_generator_publishes_a_sample_ahead_each_once(clock):
    gen = SamplesDue(100, 1000, clock)
    gen.start(0)                        # no origin known: from now
    assert list(gen.due()) == list(range(LEAD + 1))
    assert list(gen.due()) == []        # the same instant: nothing new
    clock.advance(0.01)
    assert list(gen.due()) == [LEAD + 1]
    assert gen.skipped == 0


def test_a_late_tick_catches_up_at_most_catch_up_and_skips_older_ones(clock):
    gen = SamplesDue(100, 1000, clock)
    gen.start(0)
    list(gen.due())
    clock.advance(0.01 * 50)            # 50 periods late
    due = list(gen.due())
    last = 50 + LEAD
    assert due == list(range(last - CATCH_UP + 1, last + 1))
    assert gen.skipped == last + 1 - (LEAD + 1) - CATCH_UP
    assert gen.next == last + 1


def test_the_generator_counts_from_the_plants_tick_0_unless_it_is_ahead_of_its_clock(clock):
    clock.ns = 10_000_000_000
    gen = SamplesDue(100, 1000, clock)
    gen.start(clock.ns - 30_000_000)    # the plant started 3 periods ago
    assert list(gen.due()) == list(range(3 + LEAD + 1))
    ahead = SamplesDue(100, 1000, clock)
    ahead.start(clock.ns + 1)           # a foreign origin in the future: from now
    assert list(ahead.due()) == list(range(LEAD + 1))


def test_the_last_sample_is_never_passed(clock):
    gen = SamplesDue(100, 5, clock)
    gen.start(0)
    clock.advance(10.0)
    assert list(gen.due()) == [0, 1, 2, 3, 4]
    assert list(gen.due()) == []
