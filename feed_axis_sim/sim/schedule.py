"""The multi-rate schedule in one process: setpoints -> controller -> plant -> monitor.

Exactly the order and hold semantics of the node suite (see docs/architecture.md):
at control tick k, with t_k = k / base_tick_hz,

1. the setpoint stage emits sample j = k / d_sp when d_sp divides k (the controller and
   the monitor hold the latest one),
2. the plant emits state k (before command k is applied),
3. the controller computes command k from (latest setpoint, state k),
4. the monitor, when d_mon divides k, computes deviation from (latest setpoint, state k),
5. the plant integrates over [t_k, t_k+1) with the command of slot k held: command k - d,
   d = ``rates.command_delay_ticks`` (zero volts before the first; :mod:`.runtime.slot`).

N = round(duration * control_hz) ticks: every stream holds duration x its rate samples.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Mapping

import numpy as np

from feed_axis_sim.params import ParameterError
from feed_axis_sim.sim.machine import LoopBatch, Machine
from feed_axis_sim.basics.records import StateSample
from feed_axis_sim.sim.runtime.slot import CommandSlots
from feed_axis_sim.typing import FloatArray

__all__ = ["BatchResult", "run_batch", "run_stages", "tick_count", "TOPICS"]

#: the topics of a batch run, in schedule order
TOPICS = ("setpoint", "state", "command", "tcp_deviation")

Sink = Callable[[str, Any], None]


def tick_count(duration: float, rate_hz: int) -> int:
    """Ticks of a run of ``duration`` [s] at ``rate_hz`` [Hz]: round(duration * rate_hz). A
    run with no end (inf) is refused: only a realtime run of nodes has no end."""
    if not math.isfinite(duration):
        raise ParameterError("duration", "a run with no end is a realtime run of the nodes "
                             "(feed-axis-sim launch --mode realtime); a batch run must end")
    return int(round(duration * rate_hz))


class _LazyRecords(Mapping[str, list[Any]]):
    """topic -> records of a compiled run, each topic built on first access."""

    def __init__(self, batch: LoopBatch) -> None:
        self._batch = batch
        self._built: dict[str, list[Any]] = {}

    def __getitem__(self, topic: str) -> list[Any]:
        if topic not in TOPICS:
            raise KeyError(topic)
        if topic not in self._built:
            self._built[topic] = self._batch.records(topic)
        return self._built[topic]

    def __iter__(self) -> Iterator[str]:
        return iter(TOPICS)

    def __len__(self) -> int:
        return len(TOPICS)


@dataclass
class BatchResult:
    """What :func:`run_batch` returns: the records of each topic, in schedule order."""

    machine: str
    ticks: int
    wall_time_s: float
    records: Mapping[str, list[Any]] = field(default_factory=dict)     # topic -> its records (types differ)
    #: the compiled loop's run (its columns), None for a run through the stages
    batch: LoopBatch | None = None

    def states(self) -> FloatArray:
        """The plant states, shape (ticks, n_states), SI units of the machine's state names."""
        return np.array([s.x for s in self.records["state"]])


def run_batch(machine: Machine, sink: Sink | None = None, keep: bool = True,
              progress: Callable[[int, int], None] | None = None) -> BatchResult:
    """Run the whole configuration in this process.

    ``sink(topic, record)`` receives every sample in schedule order (the bag writer);
    ``keep`` also collects them in the result. A machine with a compiled closed loop
    (``machine.compiled_batch``) runs through it, the others tick by tick through their
    stages (:func:`run_stages`); both give the same records.
    """
    N = tick_count(machine.duration, machine.cfg.rates.control_hz)
    t0 = time.perf_counter()
    batch = machine.compiled_batch(N, progress)
    if batch is None:
        return run_stages(machine, sink, keep, progress)
    wall = time.perf_counter() - t0
    if sink is not None:
        for topic, rec in batch.in_schedule_order():
            sink(topic, rec)
    if batch.error is not None:
        raise batch.error
    return BatchResult(machine.name, N, wall, _LazyRecords(batch) if keep else {t: [] for t in TOPICS}, batch)


def run_stages(machine: Machine, sink: Sink | None = None, keep: bool = True,
               progress: Callable[[int, int], None] | None = None) -> BatchResult:
    """:func:`run_batch` tick by tick through the machine's four stages, the objects the
    nodes run (the reference the compiled loops are tested against)."""
    rates = machine.cfg.rates
    N = tick_count(machine.duration, rates.control_hz)
    d_sp, d_mon = rates.divider(rates.setpoint_hz), rates.divider(rates.monitor_hz)
    gen, ctrl = machine.setpoint_stage(), machine.controller_stage()
    plant, mon = machine.plant_stage(), machine.monitor_stage()
    out: dict[str, list[Any]] = {t: [] for t in TOPICS}

    def emit(topic: str, rec: Any) -> None:
        if keep:
            out[topic].append(rec)
        if sink is not None:
            sink(topic, rec)

    x = plant.initial_state()
    u = np.zeros(plant.n_inputs)
    slots = CommandSlots(rates.command_delay_ticks, plant.zero_command())
    sp = None
    t0 = time.perf_counter()
    for k in range(N):
        if k % d_sp == 0:
            sp = gen.sample(k // d_sp)
            emit("setpoint", sp)
        st: StateSample = plant.observe(x, u, k, rates.control_hz)
        emit("state", st)
        cmd = ctrl.update(sp, st)
        emit("command", cmd)
        if k % d_mon == 0:
            emit("tcp_deviation", mon.update(sp, st, k // d_mon))
        slots.put(cmd)
        applied, _ = slots.take(k)
        x = plant.advance(x, applied)
        u = plant.applied
        if progress is not None and k % 1000 == 0:
            progress(k, N)
    return BatchResult(machine.name, N, time.perf_counter() - t0, out)
