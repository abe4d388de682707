"""Bounded waits of a node without its launcher: start-up and lockstep progress.

Under ``ros2 run`` or ``ros2 launch`` nothing else stops a lockstep graph whose peer is
missing or died: each node watches its own wait and gives up after a bounded time, naming
what it waited for.
"""
from __future__ import annotations

import time
from typing import Callable

__all__ = ["LOCKSTEP_STALL_S", "ProgressWatchdog"]
#: lockstep: how long a running node waits for its next input before it stops the run [s]
LOCKSTEP_STALL_S = 10.0


class ProgressWatchdog:
    """Time since the last progress, on an injected clock [s]."""

    def __init__(self, timeout: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.timeout = timeout
        self.clock = clock
        self.last = clock()

    def feed(self) -> None:
        """Progress now."""
        self.last = self.clock()

    def silent_for(self) -> float:
        return self.clock() - self.last

    def expired(self) -> bool:
        return self.silent_for() > self.timeout
