"""The drive's command slot: the command computed from state k is applied over period k + d.

A CNC and its drives exchange setpoints and actual values over a fieldbus in fixed cycles:
the command of cycle k takes effect in a known later cycle (``rates.command_delay_ticks``,
d), the loop's transport delay, for which the gains are tuned. Batch, lockstep and realtime
apply commands through :class:`CommandSlots`, so the three agree on which command acts when.

In realtime a command that has not arrived by its slot is not applied late: the drive holds
the command it applied last and counts a missed slot; after ``watchdog`` consecutive misses
it goes to its safe state (zero volts, as a fieldbus sync watchdog trips) until a command
arrives in its slot again.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from feed_axis_sim.basics.records import CommandSample

__all__ = ["CommandSlots", "SlotEvent"]


@dataclass(frozen=True)
class SlotEvent:
    """What one slot did: ``kind`` is "" (nothing to report), "fault" (the watchdog
    tripped at this slot) or "resumed" (a command in its slot after a fault)."""

    kind: str
    misses_in_a_row: int = 0
    last_seq: int = -1

    def describe(self, period: float, speed: bool) -> str:
        """A watchdog trip in words: how long the commands stopped (``period`` [s] a slot),
        and the safe state (zero speed for a drive that closes the velocity loop, ``speed``,
        else zero armature voltage)."""
        return (f"no command for {self.misses_in_a_row * period * 1e3:.0f} ms ({self.misses_in_a_row} "
                f"slots missed in a row, last seq {self.last_seq}): axis_controller stale, "
                + ("speed setpoint set to zero" if speed else "armature voltage set to zero"))


class CommandSlots:
    """Commands by seq, taken at their slot (tick seq + delay).

    Parameters
    ----------
    delay : int
        d [control periods]: the command of state k acts over period k + d.
    zero : CommandSample
        The command before the first slot and in the safe state (zero volts or zero speed:
        ``PlantStage.zero_command``).
    watchdog : int or float
        Consecutive missed slots after which the drive goes to its safe state (``math.inf``:
        never, as in batch and lockstep, where every slot is served).
    """

    def __init__(self, delay: int, zero: CommandSample, watchdog: float = math.inf) -> None:
        if delay < 0:
            raise ValueError(f"command delay {delay} < 0")
        self.delay = int(delay)
        self.watchdog = watchdog
        self.zero = zero
        self.pending: dict[int, CommandSample] = {}
        self.applied = self.zero        # held over a missed slot
        self.hits = self.misses = 0
        self.in_a_row = self.longest_miss_run = 0
        self.faults = 0
        self.faulted = False
        self.late = 0                   # commands that arrived after their slot (dropped)
        self.next_seq = 0               # the oldest command a later slot can still use

    def put(self, cmd: CommandSample) -> bool:
        """Keep ``cmd`` for its slot; False when its slot has passed (too late: dropped, counted)."""
        if cmd.seq < self.next_seq:
            self.late += 1
            return False
        self.pending[cmd.seq] = cmd
        return True

    def ready(self, k: int) -> bool:
        """Lockstep: is the command of slot k here (or is k before the first slot)?"""
        return k < self.delay or (k - self.delay) in self.pending

    def take(self, k: int) -> tuple[CommandSample, SlotEvent]:
        """The command applied over period k, and what the slot did."""
        if k < self.delay:              # before the first command can act: no voltage
            return self.zero, SlotEvent("")
        seq = k - self.delay
        cmd = self.pending.pop(seq, None)
        for old in [s for s in self.pending if s < seq]:      # their slots have passed
            del self.pending[old]
        self.next_seq = seq + 1
        if cmd is not None:
            self.hits += 1
            self.in_a_row = 0
            self.applied = cmd
            if self.faulted:
                self.faulted = False
                return cmd, SlotEvent("resumed", 0, seq)
            return cmd, SlotEvent("")
        self.misses += 1
        self.in_a_row += 1
        self.longest_miss_run = max(self.longest_miss_run, self.in_a_row)
        event = SlotEvent("")
        if not self.faulted and self.in_a_row >= self.watchdog:
            self.faulted = True
            self.faults += 1
            event = SlotEvent("fault", self.in_a_row, self.applied.seq)
        return (self.zero if self.faulted else self.applied), event

    def report(self) -> dict[str, int]:
        """Slots hit and missed, the longest run of misses, watchdog trips."""
        return {"slots_hit": self.hits, "slots_missed": self.misses,
                "longest_miss_run": self.longest_miss_run, "watchdog_faults": self.faults}
