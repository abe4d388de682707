"""The stepper-driven micro-stage (seed 001): pulse train, translator and output stage, plant, monitor."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, cast

import numpy as np

from feed_axis_sim.control.stepper_driver import PulseTrain, StepperDriver, StepperDriverParams, ideal_position
from feed_axis_sim.models.base import Plant
from feed_axis_sim.models.stepper_stage import StepperStage, StepperStageParams
from feed_axis_sim.monitor.deviation import DeviationMonitor, MonitorParams
from feed_axis_sim.params import ParameterError, RunConfig, build, spec
from feed_axis_sim.sim.recorded_setpoints import RecordedSetpointStage, own_or_recorded, run_duration
from feed_axis_sim.basics.records import CommandSample, DeviationSample, PulseTrainSample, StateSample
from feed_axis_sim.sim.stages import PlantStage, stamp_ns
from feed_axis_sim.sim.stepper_batch import SetpointColumns, StepperBatch, run_stepper_loop, setpoint_columns
from feed_axis_sim.basics.timebase import period_ns, seconds

__all__ = ["PulseSetpointParams", "StepperDriverStage", "StepperMonitorStage", "StepperSetpointStage",
           "StepperStageMachine"]


@dataclass(frozen=True, kw_only=True)
class PulseSetpointParams:
    """The pulse train of a run: ``count`` pulses at ``frequency``, the first at ``t_start``."""

    frequency: float = spec(200.0, unit="Hz", positive=True, max=1.0e5, doc="pulse rate (paper: 200 Hz)")
    count: int = spec(20, min=0, doc="number of pulses (20 full steps = 100 um)")
    direction: int = spec(1, min=-1, max=1, doc="+1 / -1")
    t_start: float = spec(0.01, unit="s", min=0.0, doc="time of the first pulse")
    settle: float = spec(0.08, unit="s", min=0.0, doc="run time after the last pulse (duration 0)")

    def __post_init__(self) -> None:
        if self.direction not in (1, -1):
            raise ParameterError("setpoint.direction", f"must be +1 or -1, got {self.direction}")


class StepperSetpointStage:
    """The stage's own setpoints: the pulse train's counter and its ideal position at the setpoint rate."""

    def __init__(self, train: PulseTrain, microsteps: int, lead: float, rate_hz: int,
                 full_steps_per_rev: int) -> None:
        self.train, self.microsteps, self.lead, self.rate_hz = train, microsteps, lead, rate_hz
        self.full_steps_per_rev = full_steps_per_rev

    def sample(self, j: int) -> PulseTrainSample:
        """Setpoint tick j: the signed pulse count up to its stamp and the ideal table position [m]."""
        ns = stamp_ns(j, self.rate_hz)
        n = self.train.count_at(seconds(ns))
        return PulseTrainSample(ns, j, self.train.frequency, n, self.train.direction, self.microsteps,
                                float(ideal_position(n, self.lead, self.full_steps_per_rev, self.microsteps)))

    def columns(self, n: int) -> SetpointColumns:
        """Setpoint ticks 0 .. n - 1 as columns, the numbers :meth:`sample` gives, in one pass."""
        ns = np.arange(n, dtype=np.int64) * period_ns(self.rate_hz)
        counts = self.train.counts_at(seconds(ns))
        return {"pulse_count": counts,
                "ideal_position": ideal_position(counts, self.lead, self.full_steps_per_rev, self.microsteps),
                "pulse_frequency_hz": np.full(n, self.train.frequency), "stamps": ns}


class StepperDriverStage:
    """The drive's translator and output stage in the controller's place."""

    def __init__(self, driver: StepperDriver) -> None:
        self.driver = driver

    def update(self, sp: PulseTrainSample, st: StateSample) -> CommandSample:
        """The phase voltages u_a, u_b [V] of control tick ``st.seq`` for the latest pulse count
        (the measured phase currents, state components 0 and 1, feed the chopper)."""
        currents = st.x[0:2]
        u = self.driver.update(sp.pulse_count, seconds(st.stamp_ns), currents)
        return CommandSample(st.stamp_ns, st.seq, ("u_a", "u_b"), (float(u[0]), float(u[1])), False, 0)

    def report(self) -> dict[str, Any]:
        """Events for /diagnostics and the run summary: none (the driver reports no events)."""
        return {}


class StepperMonitorStage:
    """Table position against the ideal pulse position (5 um per full step), along X."""

    def __init__(self, monitor: DeviationMonitor) -> None:
        self.monitor = monitor

    def set_params(self, params: MonitorParams) -> None:
        """New monitor parameters (the tolerance) from the next update on; the statistics are kept."""
        self.monitor.params = params

    def update(self, sp: PulseTrainSample, st: StateSample, seq: int) -> DeviationSample:
        """Monitor tick ``seq``: table position x_T against the ideal pulse position [m] (no following part)."""
        x_T = float(st.x[6])
        r = self.monitor.update((sp.ideal_position, 0.0, 0.0), (x_T, 0.0, 0.0), (0.0, 0.0, 0.0))
        return DeviationSample(st.stamp_ns, seq, **vars(r))


class StepperStageMachine:
    """The stepper-driven micro-stage: pulse train -> driver -> refined plant."""

    name = "stepper_stage"
    setpoint_type = ("feed_axis_sim/msg/PulseTrain", PulseTrainSample)

    @staticmethod
    def parameter_classes() -> dict[str, type]:
        """The machine's sections of the parameter file and the class each is built as."""
        return {"plant": StepperStageParams, "driver": StepperDriverParams, "setpoint": PulseSetpointParams,
                "monitor": MonitorParams}

    def __init__(self, cfg: RunConfig) -> None:
        s = cfg.sections
        self.cfg = cfg
        self.plant_params = StepperStageParams.from_mapping(s.get("plant", {}))
        self.driver_params = StepperDriverParams.from_mapping(s.get("driver", {}))
        if cfg.rates.drive_velocity_loop_hz:
            raise ParameterError("rates.drive_velocity_loop_hz", "the stepper's driver has no velocity loop "
                                 "(open-loop phase voltages): leave it 0")
        self.setpoint = build(PulseSetpointParams, s.get("setpoint", {}), "setpoint.")
        self.monitor = MonitorParams.from_mapping(s.get("monitor", {}))
        sp = self.setpoint
        self.train = PulseTrain(sp.frequency, sp.count, sp.direction, sp.t_start)
        self.duration = run_duration(self, self.train.t_last + sp.settle)
        self._plant: StepperStage | None = None

    @property
    def plant_model(self) -> StepperStage:
        """The plant, built on first use and shared by the stages."""
        if self._plant is None:
            self._plant = StepperStage(self.plant_params, self.driver_params.excitation)
        return self._plant

    def setpoint_stage(self) -> StepperSetpointStage | RecordedSetpointStage:
        """A new setpoint stage: the pulse train, or the recorded setpoints when the run replays a bag."""
        return own_or_recorded(self, lambda: StepperSetpointStage(
            self.train, self.driver_params.microsteps, self.plant_params.screw.lead, self.cfg.rates.setpoint_hz,
            self.plant_params.motor.full_steps_per_rev))

    def voltage_limits(self) -> tuple[float, ...]:
        """What the driver can put on each phase [V]: its supply (chopper), or sqrt(2) V_rated in
        voltage mode (two phases on; one phase on gives V_rated, within it)."""
        d = self.driver_params
        v = d.V_supply if d.mode == "chopper" else math.sqrt(2.0) * d.V_rated
        return (v, v)

    def controller_stage(self) -> StepperDriverStage:
        """A new driver stage (translator and output stage) in the controller's place."""
        return StepperDriverStage(StepperDriver(self.driver_params))

    def plant_stage(self) -> PlantStage:
        """A new plant stage on the shared plant (phase voltages held over the control period)."""
        # the stage reads the model's fixed name tuples as the protocol's tuple[str, ...]
        return PlantStage(cast(Plant, self.plant_model), self.cfg.rates.plant_substeps,
                          self.cfg.rates.plant_step, self.name)

    def compiled_batch(self, N: int, progress: Callable[[int, int], None] | None = None) -> StepperBatch:
        """N control ticks through the compiled closed loop (:mod:`.stepper_loop`)."""
        rates = self.cfg.rates
        gen = self.setpoint_stage()
        n = (N + rates.divider(rates.setpoint_hz) - 1) // rates.divider(rates.setpoint_hz)
        sp = gen.columns(n) if isinstance(gen, StepperSetpointStage) else setpoint_columns(
            [gen.sample(j) for j in range(n)])
        return run_stepper_loop(self, N, gen.sample, sp, progress)

    def monitor_stage(self) -> StepperMonitorStage:
        """A new monitor stage with fresh statistics."""
        return StepperMonitorStage(DeviationMonitor(self.monitor))

