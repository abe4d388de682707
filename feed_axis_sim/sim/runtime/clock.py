"""The runtime's injected clock: a callable returning integer nanoseconds.

The nodes pass the loop clock (the monotonic wall clock, or ROS time with use_sim_time); tests
pass a counter they advance by hand, so every decision of the runtime is tested without DDS.
"""
from __future__ import annotations

import time
from typing import Callable

__all__ = ["NsClock", "monotonic_ns"]

#: a clock [ns]: monotonic within a run
NsClock = Callable[[], int]


def monotonic_ns() -> int:
    """[ns] The process's monotonic clock (the default of the runtime's watches)."""
    return time.monotonic_ns()
