"""The controller's safe command when the plant's states stop: zero volts, or zero speed to a
drive that closes the velocity loop."""
from __future__ import annotations

import dataclasses

from feed_axis_sim.basics.records import CommandSample
from feed_axis_sim.basics.timebase import tick_stamp_ns

__all__ = ["safe_command"]


def safe_command(last: CommandSample, state_seq: int, control_hz: int) -> CommandSample:
    """Zero volts and zero speed on the channels of ``last`` as the command of the tick after
    state ``state_seq``: in order after the last command (the plant's sequence check takes it,
    repeated, and every command once the states return), and after it in the bag's time order.

    Parameters
    ----------
    last : CommandSample
        The last command computed (its channels and drive state are kept).
    state_seq : int
        The seq of the last state received.
    control_hz : int
        [Hz] The control rate (the stamp of tick ``state_seq + 1``).
    """
    k = state_seq + 1
    return dataclasses.replace(last, stamp_ns=tick_stamp_ns(k, control_hz), seq=k,
                               voltage=tuple(0.0 for _ in last.voltage),
                               velocity=tuple(0.0 for _ in last.velocity))
