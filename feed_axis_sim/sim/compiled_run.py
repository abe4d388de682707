"""The resumable driver of a compiled loop kernel: chunks of ticks, the nodes (or bins) the
kernel asks for filled, a diverging row's error (the records of a run: :mod:`.loop_records`)."""
from __future__ import annotations

from typing import Callable

from feed_axis_sim.models.ballscrew_step import STEP_DIVERGED, STEP_NODE_MISSING
from feed_axis_sim.models.base import DivergenceError

__all__ = ["run_in_chunks"]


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
