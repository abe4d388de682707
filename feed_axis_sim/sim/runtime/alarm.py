"""The drive alarm's bookkeeping: the controller's alarm edges on run_status, the alarm latched
as a fault until a reset acknowledges it, and the cell's view of the drive state.

The controller says "drive alarm: <why>" on run_status when its commands enter an alarm and
"drive following: alarm acknowledged" when they leave it; the setpoint generator's cell reads
the same messages (:func:`drive_state_of`): one pair of prefixes for both sides.
"""
from __future__ import annotations

from dataclasses import dataclass

from feed_axis_sim.basics.records import CommandSample

__all__ = ["ALARM", "FOLLOWING", "AlarmChange", "DriveAlarm", "drive_state_of"]

#: run_status message prefix: the drive's commands entered an alarm
ALARM = "drive alarm"
#: run_status message prefix: the drive follows again (alarm acknowledged)
FOLLOWING = "drive following"


def drive_state_of(message: str, current: int) -> int:
    """The drive state (0 following, 1 alarm) a controller's run_status ``message`` sets;
    ``current`` for any other message."""
    if message.startswith(ALARM):
        return 1
    if message.startswith(FOLLOWING):
        return 0
    return current


@dataclass(frozen=True)
class AlarmChange:
    """A change of the latched alarm: ``cleared`` the text acknowledged ("" none), ``raised``
    the new alarm's text ("" none)."""

    cleared: str = ""
    raised: str = ""


class DriveAlarm:
    """Counts the commands saturated and in alarm, gives the run_status message of each alarm
    edge, and latches the stage's alarm text until it changes (a reset clears it)."""

    def __init__(self) -> None:
        self.saturated_ticks = 0
        self.alarm_ticks = 0
        self.in_alarm = False
        self.latched = ""

    def count(self, cmd: CommandSample) -> None:
        """A command computed: its saturation and drive state counted."""
        self.saturated_ticks += bool(cmd.saturated)
        self.alarm_ticks += cmd.drive_state > 0

    def edge(self, cmd: CommandSample, why: str) -> str:
        """The run_status message when ``cmd`` enters or leaves the alarm ("" otherwise);
        ``why`` is the stage's alarm text."""
        if (cmd.drive_state > 0) == self.in_alarm:
            return ""
        self.in_alarm = not self.in_alarm
        return f"{ALARM}: {why}" if self.in_alarm else f"{FOLLOWING}: alarm acknowledged"

    def latch(self, alarm: str) -> AlarmChange:
        """The stage's alarm text now ("" none): what changed against the latched one."""
        if alarm == self.latched:
            return AlarmChange()
        change = AlarmChange(cleared=self.latched, raised=alarm)
        self.latched = alarm
        return change
