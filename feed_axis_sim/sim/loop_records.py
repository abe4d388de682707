"""The records of a compiled batch run, in the schedule's order: what every machine's loop
result shares (each builds its own state, command and deviation records from its columns)."""
from __future__ import annotations

from typing import Any, Callable, Iterator

from feed_axis_sim.basics.records import CommandSample, DeviationSample, StateSample

__all__ = ["ScheduledRecords"]


class ScheduledRecords:
    """The topics of a compiled run of N control ticks as records, each built on first use.

    A subclass sets ``setpoints`` (the setpoint stage's samples), ``N``, ``d_sp`` and ``d_mon``
    (control ticks per setpoint and per monitor tick) and builds :meth:`state`,
    :meth:`command` and :meth:`tcp_deviation` from its loop's columns.
    """

    setpoints: list[Any]
    N: int
    d_sp: int
    d_mon: int

    def setpoint(self) -> list[Any]:
        """The setpoint records of the run's setpoint ticks."""
        return self.setpoints[: (self.N + self.d_sp - 1) // self.d_sp]

    def state(self, lo: int = 0, hi: int | None = None) -> list[StateSample]:
        """State record k of every control tick, k = lo .. hi - 1."""
        raise NotImplementedError

    def command(self) -> list[CommandSample]:
        """Command record k of every control tick."""
        raise NotImplementedError

    def tcp_deviation(self) -> list[DeviationSample]:
        """Deviation record of every monitor tick."""
        raise NotImplementedError

    def state_at(self, k: int) -> StateSample:
        """State record k alone."""
        return self.state(k, k + 1)[0]

    def records(self, topic: str) -> list[Any]:
        """The records of ``topic`` (setpoint, state, command, tcp_deviation)."""
        build: Callable[[], list[Any]] = getattr(self, topic)
        return build()

    def in_schedule_order(self) -> Iterator[tuple[str, Any]]:
        """(topic, record) of every sample in the schedule's order: per control tick the
        setpoint (at setpoint ticks), the state, the command, the deviation (at monitor ticks)."""
        sp, st, cmd, dev = self.setpoint(), self.state(), self.command(), self.tcp_deviation()
        for k in range(self.N):
            if k % self.d_sp == 0:
                yield "setpoint", sp[k // self.d_sp]
            yield "state", st[k]
            yield "command", cmd[k]
            if k % self.d_mon == 0:
                yield "tcp_deviation", dev[k // self.d_mon]
