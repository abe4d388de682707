"""What every machine's compiled closed loop shares: the resumable driver of its kernel and
the records of its run in the schedule's order (each machine builds its own state, command
and deviation records from its columns)."""
from __future__ import annotations

from typing import Any, Callable, Iterator

from feed_axis_sim.basics.records import CommandSample, DeviationSample, StateSample
from feed_axis_sim.models.ballscrew_step import STEP_DIVERGED, STEP_NODE_MISSING
from feed_axis_sim.models.base import DivergenceError

__all__ = ["ScheduledRecords", "run_in_chunks"]


def run_in_chunks(N: int, chunk: int, call: Callable[[int], int], fill: Callable[[], None],
                  diverged: Callable[[], tuple[DivergenceError, int]],
                  progress: Callable[[int, int], None] | None = None) -> tuple[int, DivergenceError | None]:
    """Drive a resumable loop kernel over N control ticks.

    Parameters
    ----------
    N, chunk : int
        Control ticks, and ticks per call between progress reports (0: one call).
    call : callable
        ``call(k1)`` runs the kernel up to tick k1 - 1 and returns its status (STEP_DONE,
        STEP_NODE_MISSING, STEP_DIVERGED of :mod:`feed_axis_sim.models.ballscrew_step`).
    fill : callable
        Fills the node (or bin) the kernel asked for; the kernel then resumes where it stopped.
    diverged : callable
        The error and the tick of a row that left its envelope.
    progress : callable, optional
        ``progress(k, N)`` after every chunk.

    Returns
    -------
    ticks : int
        N, or the ticks up to the diverging one.
    error : DivergenceError or None
        Why the run ended early.
    """
    step = chunk if chunk > 0 else N
    k1 = 0
    while k1 < N:
        k1 = min(N, k1 + step)
        status = call(k1)
        while status == STEP_NODE_MISSING:
            fill()
            status = call(k1)
        if status == STEP_DIVERGED:
            error, tick = diverged()
            return tick + 1, error          # the ticks up to the diverging one are the run's
        if progress is not None:
            progress(k1, N)
    return N, None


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
