"""What a waiting node says at start-up, on an injected clock: when it repeats its wait, and
how a line names what is missing and what has arrived."""
from __future__ import annotations

from feed_axis_sim.sim.runtime.startup import REPORT_EVERY_S, StartupReport, describe_wait, missing_of
from feed_axis_sim.sim.runtime.watchdog import ProgressWatchdog


def test_a_wait_is_repeated_every_few_seconds_and_a_new_phase_starts_the_count_again(clock):
    r = StartupReport(clock=clock)
    assert not r.due()                      # the executable said at once what it waits for
    clock.advance(REPORT_EVERY_S - 0.01)
    assert not r.due()
    clock.advance(0.02)
    assert r.due() and not r.due()          # one line, then the next REPORT_EVERY_S later
    clock.advance(REPORT_EVERY_S)
    assert r.due() and r.lines == 2
    clock.advance(3.0)
    r.restart()
    clock.advance(REPORT_EVERY_S - 1.0)
    assert not r.due()


def test_a_wait_line_names_what_is_missing_and_what_has_arrived():
    assert missing_of(["axis_controller", "tcp_deviation_monitor"], ["tcp_deviation_monitor", "foreign"]) == \
        ["axis_controller"]
    line = describe_wait(["axis_controller (publisher of 'command')"], ["tcp_deviation_monitor"], 12.4, 20.0)
    assert line == ("waiting for axis_controller (publisher of 'command') (arrived: tcp_deviation_monitor) "
                    "[12 s of startup_timeout 20 s]")
    assert "arrived" not in describe_wait(["x"], [], 0.0, 60.0)


def test_the_startup_timeout_counts_from_the_process_start(clock):
    started = clock()
    clock.advance(8.0)                      # imports and the machine's build took 8 s
    w = ProgressWatchdog(20.0, clock, since_ns=started)
    clock.advance(12.0)
    assert not w.expired()
    clock.advance(0.01)
    assert w.expired()
