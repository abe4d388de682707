"""Bounded waits on an injected clock: progress, the run's end after DONE, the status seq."""
from __future__ import annotations

from feed_axis_sim.basics.records import StatusSample
from feed_axis_sim.sim.runtime.run_end import END_GRACE_S, RunEnd
from feed_axis_sim.sim.runtime.status import StatusSource
from feed_axis_sim.sim.runtime.watchdog import ProgressWatchdog


def test_silence_beyond_the_timeout_expires_and_progress_feeds_it(clock):
    w = ProgressWatchdog(10.0, clock)
    clock.advance(10.0)
    assert not w.expired()
    clock.advance(0.5)
    assert w.expired() and w.silent_for() == 10.5
    w.feed()
    assert not w.expired() and w.silent_for() == 0.0


def test_a_lockstep_node_ends_when_its_work_is_complete_or_after_the_grace(clock):
    end = RunEnd(clock)
    assert not end.over(realtime=False, work_complete=True)      # not before DONE
    assert end.done() and not end.done()                         # DONE noted once
    assert not end.over(realtime=False, work_complete=False)
    assert end.over(realtime=False, work_complete=True)
    assert end.over(realtime=True, work_complete=False)          # realtime: at once
    clock.advance(END_GRACE_S + 1e-3)
    assert end.over(realtime=False, work_complete=False)


def test_status_samples_count_their_seq_and_stamp_the_simulated_time():
    src = StatusSource("plant_integrator", "servo_axis", "lockstep")
    a = src.sample(StatusSample.STARTING, message="ready")
    b = src.sample(StatusSample.RUNNING, sim_time=0.25, cycles=250)
    assert (a.seq, b.seq) == (0, 1) and b.stamp_ns == 250_000_000
    assert (b.node, b.machine, b.mode, b.state) == ("plant_integrator", "servo_axis", "lockstep", 1)
