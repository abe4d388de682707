"""Lockstep look-ahead: the stream runs a bounded number of ticks ahead of /clock; a sample the
full history refuses is published on the next clock, nothing skipped."""
from __future__ import annotations

from feed_axis_sim.sim.runtime.lookahead import LOOKAHEAD, Lookahead


def test_the_stream_runs_ahead_of_the_clock_by_the_bound():
    la = Lookahead(n_samples=1000, d_sp=2, clock_divider=10)
    out: list[int] = []
    la.publish_ahead(0, lambda j: out.append(j) is None)
    assert out == list(range((LOOKAHEAD + 10) // 2))
    la.publish_ahead(10, lambda j: out.append(j) is None)
    assert out == list(range(10 // 2 + (LOOKAHEAD + 10) // 2))


def test_a_full_history_delays_the_sample_to_the_next_clock_nothing_skipped():
    la = Lookahead(n_samples=100, d_sp=1, clock_divider=1)
    out: list[int] = []
    full = {5}

    def publish(j: int) -> bool:
        if j in full:
            full.discard(j)             # refused once, taken on the retry
            return False
        out.append(j)
        return True

    la.publish_ahead(0, publish)
    assert out == [0, 1, 2, 3, 4] and la.next == 5 and la.refused == 1
    la.publish_ahead(1, publish)
    assert out == list(range(LOOKAHEAD + 2))


def test_the_stream_ends_with_the_run():
    la = Lookahead(n_samples=3, d_sp=1, clock_divider=1)
    out: list[int] = []
    la.publish_ahead(10_000, lambda j: out.append(j) is None)
    assert out == [0, 1, 2] and la.complete()
