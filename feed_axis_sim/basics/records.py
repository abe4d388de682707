"""The samples that flow between the stages, one per topic: plain frozen records.

Their field names are those of the messages in ``msg_defs`` so that the node adapters and
the bag writer convert them the same way (:meth:`fields`). Time is carried as integer
nanoseconds (``stamp_ns``), the tick index times the period, so batch and nodes stamp
identically.
"""
from __future__ import annotations

from dataclasses import Field, dataclass, fields as dc_fields
from typing import Any, ClassVar

from feed_axis_sim.typing import FloatArray

__all__ = ["SetpointSample", "PulseTrainSample", "CommandSample", "StateSample", "DeviationSample", "StatusSample",
           "TOPIC_TYPES"]


class _Record:
    stamp_ns: int
    __dataclass_fields__: ClassVar[dict[str, Field[Any]]]     # every record is a dataclass

    def fields(self) -> dict[str, Any]:
        """Message fields except the header (``stamp_ns`` goes into header.stamp)."""
        out = {}
        for f in dc_fields(self):
            if f.name == "stamp_ns":
                continue
            v = getattr(self, f.name)
            out[f.name] = v
        return out


@dataclass(frozen=True)
class SetpointSample(_Record):
    """Per-axis setpoint at a setpoint tick: position [m], velocity [m/s], acceleration [m/s^2]."""

    stamp_ns: int
    seq: int
    axis_names: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    acceleration: tuple[float, ...]


@dataclass(frozen=True)
class PulseTrainSample(_Record):
    """Pulse-and-direction input of a stepper drive at a setpoint tick."""

    stamp_ns: int
    seq: int
    pulse_frequency_hz: float
    pulse_count: int
    direction: int
    microsteps: int
    ideal_position: float


@dataclass(frozen=True)
class CommandSample(_Record):
    """The drive command of a control tick: a voltage [V] (or a speed setpoint [rad/s]) per channel."""

    stamp_ns: int
    seq: int
    channel_names: tuple[str, ...]
    voltage: tuple[float, ...]
    saturated: bool
    drive_state: int = 0          # 0 following, 1 braking after an alarm, 2 halted
    following_error: tuple[float, ...] = ()     # [m] per axis, x_ref - x_meas; () open loop
    velocity: tuple[float, ...] = ()    # [rad/s] motor speed setpoints where the drive closes the velocity loop


@dataclass(frozen=True)
class StateSample(_Record):
    """The plant's state and drive signals at a control tick (SI, arrays per axis or motor)."""

    stamp_ns: int
    seq: int
    machine: str
    x: FloatArray
    axis_position: FloatArray
    axis_velocity: FloatArray
    motor_speed: FloatArray
    motor_current: FloatArray
    motor_torque: FloatArray
    load_position: FloatArray
    electrical_power: FloatArray
    energy_motoring: FloatArray


@dataclass(frozen=True)
class DeviationSample(_Record):
    """The TCP deviation at a monitor tick: X, Y, Z [m] split into following and structural parts."""

    stamp_ns: int
    seq: int
    nominal: tuple[float, float, float]
    actual: tuple[float, float, float]
    deviation: tuple[float, float, float]
    following_part: tuple[float, float, float]
    structural_part: tuple[float, float, float]
    peak: tuple[float, float, float]
    rms: tuple[float, float, float]
    tolerance: float
    breach: bool


@dataclass(frozen=True)
class StatusSample(_Record):
    """A node's run status (``state`` one of STARTING, RUNNING, DONE, FAULT)."""

    STARTING = 0
    RUNNING = 1
    DONE = 2
    FAULT = 3
    stamp_ns: int
    seq: int
    node: str
    machine: str
    mode: str
    state: int
    sim_time_s: float
    wall_time_s: float
    cycles: int
    message: str
    origin_s: float = 0.0       # realtime: the plant's tick 0 on the loop clock


#: topic (relative name) -> (message type, record class); machines may replace "setpoint"
TOPIC_TYPES = {
    "setpoint": ("feed_axis_sim/msg/AxisSetpoint", SetpointSample),
    "command": ("feed_axis_sim/msg/DriveCommand", CommandSample),
    "state": ("feed_axis_sim/msg/PlantState", StateSample),
    "tcp_deviation": ("feed_axis_sim/msg/TcpDeviation", DeviationSample),
    "run_status": ("feed_axis_sim/msg/RunStatus", StatusSample),
}
