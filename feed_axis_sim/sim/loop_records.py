"""What every compiled batch run offers the schedule: its records per topic and in schedule order.

A machine's batch class (:class:`~.servo_batch.ServoBatch`, :class:`~.stepper_batch.StepperBatch`)
builds each topic's records from its loop's columns (``setpoint()``, ``state()``, ``command()``,
``tcp_deviation()``); this base puts them in the order of :mod:`.schedule`.
"""
from __future__ import annotations

from typing import Any, Callable, Iterator

from feed_axis_sim.basics.records import StateSample

__all__ = ["LoopRecords"]


class LoopRecords:
    """The records of a compiled run: N control ticks, a setpoint every ``d_sp`` and a
    deviation every ``d_mon`` of them; subclasses build each topic."""

    N: int
    d_sp: int
    d_mon: int

    def setpoint(self) -> list[Any]:
        """The setpoint records of the run's setpoint ticks."""
        raise NotImplementedError

    def state(self, lo: int = 0, hi: int | None = None) -> list[StateSample]:
        """State record k of control ticks k = lo .. hi - 1 (all by default)."""
        raise NotImplementedError

    def command(self) -> list[Any]:
        """Command record k of every control tick."""
        raise NotImplementedError

    def tcp_deviation(self) -> list[Any]:
        """The deviation record of every monitor tick."""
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
