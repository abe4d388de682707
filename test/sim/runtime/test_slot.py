"""CommandSlots: the command of state k acts over period k + d; a missed slot holds the last
command and is counted; a run of misses trips the watchdog into the safe state."""
from __future__ import annotations

import math

import pytest

from feed_axis_sim.basics.records import CommandSample
from feed_axis_sim.sim.runtime.slot import CommandSlots


def _zero(n: int) -> CommandSample:
    return CommandSample(0, -1, (), (0.0,) * n, False)


def _cmd(seq: int, v: float = 1.0) -> CommandSample:
    return CommandSample(seq * 1_000_000, seq, ("a",), (v + seq,), False)


@pytest.mark.parametrize("d", [0, 1, 2, 5])
def test_the_command_of_state_k_acts_over_period_k_plus_d(d):
    slots = CommandSlots(d, _zero(1))
    applied = []
    for k in range(20):
        slots.put(_cmd(k))
        cmd, ev = slots.take(k)
        assert ev.kind == ""
        applied.append(cmd.seq)
    assert applied == [-1] * d + list(range(20 - d))      # -1: zero volts before the first slot
    assert slots.report() == {"slots_hit": 20 - d, "slots_missed": 0, "longest_miss_run": 0, "watchdog_faults": 0}


def test_lockstep_readiness_waits_for_the_slots_command_only():
    slots = CommandSlots(2, _zero(1))
    assert slots.ready(0) and slots.ready(1) and not slots.ready(2)
    slots.put(_cmd(0))
    assert slots.ready(2) and not slots.ready(3)


def test_a_missed_slot_holds_the_last_command_and_a_late_command_is_dropped():
    slots = CommandSlots(1, _zero(1), watchdog=10)
    slots.put(_cmd(0))
    slots.take(0)
    assert slots.take(1)[0].seq == 0                    # hit
    cmd, ev = slots.take(2)                             # command 1 missed its slot
    assert cmd.seq == 0 and cmd.voltage == (1.0,) and ev.kind == ""
    assert not slots.put(_cmd(1))                       # arrives after its slot: never applied late
    assert slots.put(_cmd(2))
    assert slots.take(3)[0].seq == 2
    assert slots.report() == {"slots_hit": 2, "slots_missed": 1, "longest_miss_run": 1, "watchdog_faults": 0}


def test_n_misses_in_a_row_trip_the_watchdog_into_zero_volts_until_a_command_hits_its_slot():
    n = 4
    slots = CommandSlots(0, _zero(2), watchdog=n)
    slots.put(CommandSample(0, 0, ("a", "b"), (3.0, -2.0), False))
    slots.take(0)
    events = [slots.take(k) for k in range(1, n + 3)]
    held = [c.voltage for c, _ in events[:n - 1]]
    assert held == [(3.0, -2.0)] * (n - 1)              # held while the watchdog counts
    cmd, ev = events[n - 1]
    assert ev.kind == "fault" and ev.misses_in_a_row == n and ev.last_seq == 0
    assert cmd.voltage == (0.0, 0.0)                    # the safe state
    assert all(c.voltage == (0.0, 0.0) and e.kind == "" for c, e in events[n:])    # reported once
    k = n + 3
    slots.put(CommandSample(k, k, ("a", "b"), (1.0, 1.0), False))
    cmd, ev = slots.take(k)
    assert ev.kind == "resumed" and cmd.voltage == (1.0, 1.0)
    r = slots.report()
    assert r["watchdog_faults"] == 1 and r["longest_miss_run"] == n + 2 and r["slots_missed"] == n + 2


def test_batch_and_lockstep_never_trip_the_watchdog():
    slots = CommandSlots(0, _zero(1))
    assert slots.watchdog == math.inf
    for k in range(1000):
        slots.take(k)
    assert slots.report()["watchdog_faults"] == 0 and slots.report()["longest_miss_run"] == 1000
