"""Realtime: which inputs have fallen silent, each silent episode reported once."""
from __future__ import annotations

from typing import Iterable

from feed_axis_sim.sim.runtime.clock import NsClock
from feed_axis_sim.sim.runtime.policy import STALE_S
from feed_axis_sim.basics.timebase import seconds

__all__ = ["StaleInputs"]


class StaleInputs:
    """Silence per input on the node's loop clock: an input older than ``timeout`` is stale
    (its producer died or stalled); the consumer goes to its safe state and says so once per
    episode, and once more when the input resumes.

    Parameters
    ----------
    names : iterable of str
        The inputs watched.
    clock : NsClock
        [ns] The loop clock.
    timeout : float
        [s] Silence after which an input is stale.
    """

    def __init__(self, names: Iterable[str], clock: NsClock, timeout: float = STALE_S) -> None:
        self.timeout = timeout
        self.clock = clock
        self.stale = {n: False for n in names}
        self.arrival_ns: dict[str, int | None] = {n: None for n in self.stale}

    def arrived(self, name: str) -> bool:
        """A sample of ``name`` arrived now: does it end a stale episode (report it)?"""
        self.arrival_ns[name] = self.clock()
        was, self.stale[name] = self.stale[name], False
        return was

    def age(self, name: str) -> float:
        """[s] Since the last sample of ``name`` (0 before the first: silence before a
        stream starts is the start-up's business)."""
        t = self.arrival_ns[name]
        return 0.0 if t is None else float(seconds(self.clock() - t))

    def went_stale(self) -> list[tuple[str, float]]:
        """The inputs stale from now on, with their age [s]: each episode once."""
        out = []
        for name, was in self.stale.items():
            age = self.age(name)
            if age > self.timeout and not was:
                self.stale[name] = True
                out.append((name, age))
        return out
