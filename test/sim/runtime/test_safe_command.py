"""The safe command: zero volts and zero speed, the tick after the last state, stamped for it."""
from __future__ import annotations

from feed_axis_sim.basics.records import CommandSample
from feed_axis_sim.sim.runtime.safe_command import safe_command


def test_the_safe_command_zeroes_volts_and_speeds_on_the_tick_after_the_last_state():
    last = CommandSample(7_000_000, 7, ("u_x", "u_y"), (3.0, -2.0), True, drive_state=1,
                         following_error=(1e-6, 2e-6), velocity=(10.0, -5.0))
    cmd = safe_command(last, state_seq=9, control_hz=1000)
    assert (cmd.seq, cmd.stamp_ns) == (10, 10_000_000)
    assert cmd.voltage == (0.0, 0.0) and cmd.velocity == (0.0, 0.0)
    assert cmd.channel_names == last.channel_names and cmd.drive_state == 1


def test_a_voltage_drive_keeps_no_speed_channels():
    last = CommandSample(0, 0, ("u",), (12.0,), False)
    assert safe_command(last, 0, 1000).velocity == ()
