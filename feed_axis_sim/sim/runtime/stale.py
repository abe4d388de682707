"""Realtime: which inputs have fallen silent, each silent episode reported once."""
from __future__ import annotations

from typing import Iterable

from feed_axis_sim.sim.runtime.policy import STALE_S

__all__ = ["StaleInputs"]


class StaleInputs:
    """Silence per input [s of the node's loop clock]: an input older than ``timeout`` is
    stale (its producer died or stalled); the consumer goes to its safe state and says so
    once per episode, and once more when the input resumes."""

    def __init__(self, names: Iterable[str], timeout: float = STALE_S) -> None:
        self.timeout = timeout
        self.stale = {n: False for n in names}

    def went_stale(self, name: str, age: float) -> bool:
        """Is ``name``, ``age`` old, stale from now on (report it)? Once per episode."""
        if age > self.timeout and not self.stale[name]:
            self.stale[name] = True
            return True
        return False

    def resumed(self, name: str) -> bool:
        """A sample of ``name`` arrived: does it end a stale episode (report it)?"""
        was, self.stale[name] = self.stale[name], False
        return was
