"""What a machine is to the schedule and the nodes: its run, its duration and its four stages,
each a typed protocol (the registry of machines is :mod:`.machines`).

    setpoint stage  -> the setpoint record of setpoint tick j       (no state needed: may run ahead)
    controller      -> CommandSample from (latest setpoint, state k)
    plant           -> StateSample k; advance(x, command) over one control period
    monitor         -> DeviationSample from (latest setpoint, state k)

Optional abilities of a stage (runtime gains, limits, a drive reset) are protocols too, checked
with ``isinstance`` where a node offers them.
"""
from __future__ import annotations

from typing import Any, Callable, Iterator, Protocol, runtime_checkable

import numpy as np

from feed_axis_sim.basics.records import CommandSample, DeviationSample, StateSample
from feed_axis_sim.control.cascade import CascadeGains
from feed_axis_sim.control.guard import LimitsParams
from feed_axis_sim.control.trajectory import MoveLimits
from feed_axis_sim.monitor.deviation import MonitorParams
from feed_axis_sim.params import RunConfig
from feed_axis_sim.sim.stages import DriveVelocityLoops

__all__ = ["Machine", "SetpointStage", "ControllerStage", "PlantStageLike", "MonitorStage", "LoopBatch",
           "TunableController", "LimitedController", "ResettableController", "CycleSetpoints", "RealtimeWarmUp", "TravelLimited"]


class SetpointStage(Protocol):
    """The setpoint stream: a record of the machine's setpoint type per setpoint tick."""

    def sample(self, j: int) -> Any:
        """The setpoint record of setpoint tick j (SetpointSample or PulseTrainSample)."""


class CycleMoves(Protocol):
    """A configured cycle's moves."""

    def moves(self) -> list[tuple[float, float, float, float]]:
        """(start [s], duration [s], from [m], to [m]) of every move of the cycle."""


@runtime_checkable
class CycleSetpoints(Protocol):
    """A setpoint stage that plays a configured cycle of moves (a cell resumes it after a stop)."""

    cycle: CycleMoves


class ControllerStage(Protocol):
    """The controller (or the stepper's driver): the command of a control tick."""

    def update(self, sp: Any, st: StateSample) -> CommandSample:
        """The command of control tick ``st.seq`` from the latest setpoint and state k."""

    def report(self) -> dict[str, Any]:
        """Events for /diagnostics and the run summary (``alarm`` among them, '' when none)."""


@runtime_checkable
class TunableController(Protocol):
    """A controller whose cascade gains change at runtime (bumpless)."""

    @property
    def gains(self) -> CascadeGains:
        """The gains in use."""

    def set_gains(self, gains: CascadeGains) -> None:
        """New gains from the next tick on."""


@runtime_checkable
class LimitedController(Protocol):
    """A controller with contour monitoring whose limits change at runtime."""

    def set_limits(self, limits: LimitsParams) -> None:
        """New speed limit, contour limit and braking ramp from the next tick on."""


@runtime_checkable
class ResettableController(Protocol):
    """A controller whose latched drive alarm a CNC reset acknowledges."""

    def request_reset(self) -> None:
        """Acknowledge the alarm once the axis stands at the setpoint."""


class PlantStageLike(Protocol):
    """The plant: observe state k, advance one control period with the command of its slot."""

    n_inputs: int
    #: the input the plant saw last [V]
    applied: np.ndarray
    #: the motoring energy so far per motor [J]
    energy: np.ndarray
    #: the drives' velocity loops where the drive closes them, else None
    drive: DriveVelocityLoops | None

    def zero_command(self) -> CommandSample:
        """The command before the first slot and in the safe state."""

    def initial_state(self) -> np.ndarray:
        """The plant's state at the start of a run."""

    def observe(self, x: np.ndarray, u: np.ndarray, k: int, rate_hz: int) -> StateSample:
        """State sample of control tick k."""

    def advance(self, x: np.ndarray, cmd: CommandSample) -> np.ndarray:
        """The state one control period later, the command held."""

    def warm_up(self) -> None:
        """Compile or load what the first period needs, before the run's clock starts."""


class MonitorStage(Protocol):
    """The TCP deviation monitor."""

    def set_params(self, params: MonitorParams) -> None:
        """New monitor parameters (the tolerance) from the next update on."""

    def update(self, sp: Any, st: StateSample, seq: int) -> DeviationSample:
        """The deviation of monitor tick ``seq`` from the latest setpoint and state."""


class LoopBatch(Protocol):
    """A batch run that a machine's compiled loop made: its records per topic, built on demand."""

    #: why the run stopped before its end (its records run up to there), or None
    error: Exception | None

    def records(self, topic: str) -> list[Any]:
        """The records of ``topic`` in schedule order."""

    def in_schedule_order(self) -> Iterator[tuple[str, Any]]:
        """(topic, record) of every sample in the schedule's order."""

    def columns(self) -> dict[str, dict[str, Any]]:
        """topic -> ``stamps``, ``first`` record and ``cols`` (the analysed fields as columns)."""


@runtime_checkable
class RealtimeWarmUp(Protocol):
    """A machine with start-up work of its own before a realtime run (the gantry's modal bins
    along its move), beyond its stages' ``warm_up``."""

    def warm_up_realtime(self) -> None:
        """Do it, before the run's clock starts."""


@runtime_checkable
class TravelLimited(Protocol):
    """A machine whose moves from a ROS cell (MoveAxes goals, resumes) keep to its own travel
    and path limits; a machine without them moves unbounded at the cell's default feed."""

    def move_limits(self, n_axes: int) -> MoveLimits:
        """The limits of a move over ``n_axes`` axes."""


class Machine(Protocol):
    """What the schedule and the nodes need of a machine: its run, its duration, its four stages."""

    name: str
    cfg: RunConfig
    duration: float
    #: message type and record class of the setpoint stream
    setpoint_type: tuple[str, type]

    def setpoint_stage(self) -> SetpointStage:
        """A new setpoint stage."""

    def controller_stage(self) -> ControllerStage:
        """A new controller stage."""

    def plant_stage(self) -> PlantStageLike:
        """A new plant stage."""

    def monitor_stage(self) -> MonitorStage:
        """A new monitor stage."""

    def compiled_batch(self, N: int, progress: Callable[[int, int], None] | None = None) -> LoopBatch | None:
        """N control ticks through the machine's compiled closed loop, or None: the batch runs
        the four stages tick by tick."""
