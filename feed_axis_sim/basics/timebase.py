"""The suite's one timebase: integer nanoseconds, as ROS stamps and MCAP log times count.

Every stamp is an int of nanoseconds (``stamp_ns``); a tick k of a loop at ``rate_hz`` is
stamped k * period_ns(rate_hz), so stamps are exact and equal between batch, lockstep and bag.
Seconds (float) are derived only where physics needs them, always as ``ns * 1e-9`` (one
rounding, the same everywhere, which keeps lockstep and batch equal bit for bit).
"""
from __future__ import annotations

from typing import Any, overload

import numpy as np

from feed_axis_sim.typing import FloatArray

__all__ = ["NS_PER_S", "period_ns", "tick_stamp_ns", "seconds", "to_ns", "split_ns", "stamp_of"]

NS_PER_S = 1_000_000_000


def period_ns(rate_hz: int) -> int:
    """The period of a loop at ``rate_hz`` [Hz] in integer ns (rates divide 1e9 in every config)."""
    return NS_PER_S // int(rate_hz)


def tick_stamp_ns(tick: int, rate_hz: int) -> int:
    """The stamp [ns] of tick ``tick`` of a loop at ``rate_hz`` [Hz]."""
    return tick * period_ns(rate_hz)


@overload
def seconds(ns: int | float | np.integer[Any] | np.floating[Any]) -> float: ...
@overload
def seconds(ns: np.ndarray[Any, Any]) -> FloatArray: ...
def seconds(ns: Any) -> Any:
    """ns -> s [s] of an int (a float) or of an integer array (float64, same shape)."""
    return ns * 1e-9


def to_ns(sec: int, nanosec: int) -> int:
    """A ``builtin_interfaces/Time`` (or Duration) as (sec, nanosec) -> ns."""
    return int(sec) * NS_PER_S + int(nanosec)


def split_ns(ns: int) -> tuple[int, int]:
    """ns -> (sec, nanosec) of a ``builtin_interfaces/Time``; nanosec in [0, 1e9)."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return sec, nanosec


def stamp_of(msg: Any) -> int:
    """The stamp [ns] of a record (``stamp_ns``) or of a message's header (rclpy or rosbags)."""
    if hasattr(msg, "stamp_ns"):
        return int(msg.stamp_ns)
    return to_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)
