"""Drive alarm bookkeeping: the run_status message on each edge, the alarm latched until a
reset changes it, the cell's drive state read from the same messages."""
from __future__ import annotations

from feed_axis_sim.basics.records import CommandSample
from feed_axis_sim.sim.runtime.alarm import AlarmChange, DriveAlarm, drive_state_of


def _cmd(drive_state: int, saturated: bool = False) -> CommandSample:
    return CommandSample(0, 0, ("u",), (0.0,), saturated, drive_state=drive_state)


def test_each_edge_gives_one_status_message_the_cell_understands():
    a = DriveAlarm()
    assert a.edge(_cmd(0), "") == ""
    on = a.edge(_cmd(1), "contour error 20 um")
    assert on == "drive alarm: contour error 20 um" and drive_state_of(on, 0) == 1
    assert a.edge(_cmd(2), "contour error 20 um") == ""       # braking, then halted: one alarm
    off = a.edge(_cmd(0), "")
    assert off.startswith("drive following") and drive_state_of(off, 1) == 0
    assert drive_state_of("reset: taken over", 1) == 1         # any other message: unchanged


def test_commands_are_counted_saturated_and_in_alarm():
    a = DriveAlarm()
    for c in (_cmd(0, True), _cmd(1), _cmd(2, True), _cmd(0)):
        a.count(c)
    assert (a.saturated_ticks, a.alarm_ticks) == (2, 2)


def test_the_alarm_latches_until_it_changes():
    a = DriveAlarm()
    assert a.latch("") == AlarmChange()
    assert a.latch("contour error") == AlarmChange(cleared="", raised="contour error")
    assert a.latch("contour error") == AlarmChange()         # latched: reported once
    assert a.latch("") == AlarmChange(cleared="contour error", raised="")   # a reset acknowledged it
    assert a.latch("travel limit") == AlarmChange(cleared="", raised="travel limit")
