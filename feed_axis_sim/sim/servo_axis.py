"""The ball-screw servo axis (seed 000): cycle setpoints, guard and cascade controller, plant, monitor."""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Callable


from feed_axis_sim.control.cascade import CascadeController, CascadeGains
from feed_axis_sim.control.guard import (DRIVE_FOLLOWING, DRIVE_HALTED, FollowingErrorMonitor, LimitsParams,
                                        SetpointGuard)
from feed_axis_sim.control.profiles import Cycle, CycleParams
from feed_axis_sim.control.trajectory import MoveLimits
from feed_axis_sim.models.ballscrew_axis import BallScrewAxis, BallScrewAxisParams
from feed_axis_sim.monitor.deviation import DeviationMonitor, MonitorParams
from feed_axis_sim.params import ParameterError, RunConfig
from feed_axis_sim.sim.recorded_setpoints import RecordedSetpointStage, own_or_recorded, run_duration
from feed_axis_sim.basics.records import TOPIC_TYPES, CommandSample, DeviationSample, SetpointSample, StateSample
from feed_axis_sim.sim.servo_batch import ServoBatch, run_servo_loop
from feed_axis_sim.sim.stages import DriveVelocityLoops, PlantStage, speed_channels, stamp_ns
from feed_axis_sim.basics.timebase import seconds

__all__ = ["ServoAxisConfig", "ServoAxisMachine", "ServoControllerStage", "ServoMonitorStage", "ServoSetpointStage"]


class ServoSetpointStage:
    """The axis's own setpoints: the point-to-point cycle sampled at the setpoint rate."""

    #: the samples of the cycles sampled last, (cycle parameters, rate, axis) -> samples 0 .. n - 1
    _kept: "OrderedDict[tuple[Any, ...], list[SetpointSample]]" = OrderedDict()
    KEPT = 8

    def __init__(self, cycle: Cycle, rate_hz: int, axis: str) -> None:
        self.cycle, self.rate_hz, self.axis = cycle, rate_hz, (axis,)

    def samples(self, n: int) -> list[SetpointSample]:
        """Samples 0 .. n - 1, as :meth:`sample` gives them. A cycle is a pure function of its
        parameters and rate, so the samples are kept for the next stage of the same cycle (the
        runs of a sweep or a study share them; records are frozen)."""
        key = (self.cycle.params, self.rate_hz, self.axis)
        have = self._kept.pop(key, [])
        have.extend(self.sample(j) for j in range(len(have), n))
        self._kept[key] = have
        while len(self._kept) > self.KEPT:
            self._kept.popitem(last=False)
        return have[:n]

    def sample(self, j: int) -> SetpointSample:
        """Setpoint tick j: the cycle's position [m], velocity [m/s], acceleration [m/s^2] at its stamp."""
        ns = stamp_ns(j, self.rate_hz)
        x, v, a = self.cycle.sample(seconds(ns))
        return SetpointSample(ns, j, self.axis, (x,), (v,), (a,))



class ServoControllerStage:
    """Setpoint guard -> contour monitoring -> cascade controller (one axis)."""

    #: [s] how long a requested reset waits for a setpoint at the standing axis
    RESET_WINDOW_S = 0.5

    def __init__(self, ctrl: CascadeController, guard: SetpointGuard, fe: FollowingErrorMonitor,
                 speed_commands: bool = False) -> None:
        self.ctrl, self.guard, self.fe = ctrl, guard, fe
        self.speed_commands = speed_commands     # the drive closes the velocity loop
        self._last_seq: int | None = None
        self.saturations = 0
        self.resets = 0
        self._reset_ticks = 0

    @property
    def gains(self) -> CascadeGains:
        """The cascade's gains in use."""
        return self.ctrl.gains

    def set_gains(self, gains: CascadeGains) -> None:
        """New gains from the next tick on; the integrator state is kept (bumpless)."""
        self.ctrl.gains = gains

    def set_limits(self, limits: LimitsParams) -> None:
        """New speed limit, contour limit and braking ramp from the next tick on."""
        self.guard.limits = self.fe.limits = limits

    def request_reset(self) -> None:
        """The CNC's reset (realtime, from the generator's run_control RESET, which takes the
        setpoint over at the actual position): the alarm is acknowledged at the first tick,
        within RESET_WINDOW_S, at which the axis stands and the setpoint is within the
        contour limit of it; a setpoint still far away would trip it again at once."""
        self._reset_ticks = max(1, int(round(self.RESET_WINDOW_S / self.ctrl.T)))

    def update(self, sp: SetpointSample, st: StateSample) -> CommandSample:
        """The command of control tick ``st.seq`` from the latest setpoint and the state.

        The setpoint passes the guard; the following-error monitor checks it against the measured
        position and, after an alarm, supplies the braking setpoint; the cascade then gives the
        armature voltage V_a [V], or the motor speed setpoint [rad/s] where the drive closes the
        velocity loop. A pending :meth:`request_reset` is acknowledged here.
        """
        x_meas, v_meas = float(st.axis_position[0]), float(st.axis_velocity[0])
        if self._reset_ticks:
            self._reset_ticks -= 1
            if self.fe.state == DRIVE_HALTED and abs(sp.position[0] - x_meas) <= self.fe.limits.following_error_limit:
                self.guard.take_over(x_meas)
                self.fe.reset()
                self._reset_ticks = 0
                self.resets += 1
        # realtime: a state the plant caught up late never comes, and the guard's ramp counts ticks
        ticks = st.seq - self._last_seq if self._last_seq is not None and st.seq > self._last_seq else 1
        self._last_seq = st.seq
        g = self.guard.filter(sp.position[0], sp.velocity[0], sp.acceleration[0], ticks)
        self.fe.check(g.x, x_meas, v_meas)
        x_ref, v_ref = (g.x, g.v) if self.fe.state == DRIVE_FOLLOWING else self.fe.braking_setpoint()[:2]
        if self.speed_commands:         # the drive closes the velocity loop
            w = self.ctrl.speed_reference(x_ref, v_ref, x_meas)
            return CommandSample(st.stamp_ns, st.seq, speed_channels(("V_a",)), (), False, self.fe.state,
                                 (x_ref - x_meas,), (w,))
        out = self.ctrl.update(x_ref, v_ref, x_meas, float(st.motor_speed[0]))
        self.saturations += out.saturated
        return CommandSample(st.stamp_ns, st.seq, ("V_a",), (out.voltage,), out.saturated, self.fe.state,
                             (out.following_error,))

    def report(self) -> dict[str, Any]:
        """Events for /diagnostics and the run summary."""
        return {"drive_state": ("following", "braking", "halted")[self.fe.state], "alarm": self.fe.alarm,
                "saturated_ticks": self.saturations, "alarm_resets": self.resets, **self.guard.events}



class ServoMonitorStage:
    """Single axis: the slide (tool) against the setpoint, along X."""

    def __init__(self, monitor: DeviationMonitor, h: float) -> None:
        self.monitor, self.h = monitor, h

    def set_params(self, params: MonitorParams) -> None:
        """New monitor parameters (the tolerance) from the next update on; the statistics are kept."""
        self.monitor.params = params

    def update(self, sp: SetpointSample, st: StateSample, seq: int) -> DeviationSample:
        """Monitor tick ``seq``: slide x3 against the setpoint [m]; the following part is the
        motor encoder's indicated position h θ1 minus the setpoint, the rest is structural."""
        x_set = sp.position[0]
        x3 = float(st.x[5])
        indicated = self.h * float(st.x[0])        # where the drive's encoder puts the slide
        r = self.monitor.update((x_set, 0.0, 0.0), (x3, 0.0, 0.0), (indicated - x_set, 0.0, 0.0))
        return DeviationSample(st.stamp_ns, seq, **vars(r))



@dataclass(frozen=True)
class ServoAxisConfig:
    """The servo axis's validated parameter sections, one object per section of the file."""

    plant: BallScrewAxisParams
    controller: CascadeGains
    setpoint: CycleParams
    monitor: MonitorParams
    limits: LimitsParams



class ServoAxisMachine:
    """The ball-screw servo axis with its cascade controller."""

    name = "servo_axis"
    setpoint_type = TOPIC_TYPES["setpoint"]
    axis_names = ("x",)

    @staticmethod
    def parameter_classes() -> dict[str, type]:
        """The machine's sections of the parameter file and the class each is built as."""
        return {"plant": BallScrewAxisParams, "controller": CascadeGains, "setpoint": CycleParams,
                "monitor": MonitorParams, "limits": LimitsParams}

    def __init__(self, cfg: RunConfig) -> None:
        s = cfg.sections
        self.cfg = cfg
        self.params = ServoAxisConfig(
            plant=BallScrewAxisParams.from_mapping(s.get("plant", {})),
            controller=CascadeGains.from_mapping(s.get("controller", {})),
            setpoint=CycleParams.from_mapping(s.get("setpoint", {})),
            monitor=MonitorParams.from_mapping(s.get("monitor", {})),
            limits=LimitsParams.from_mapping(s.get("limits", {})),
        )
        lim = self.params.limits
        stroke = self.params.plant.screw.stroke
        if lim.travel_min < 0.0 or lim.travel_max > stroke:
            raise ParameterError("limits.travel_max", f"travel limits [{lim.travel_min:g}, {lim.travel_max:g}] m "
                                 f"exceed the screw's stroke 0 .. {stroke:g} m")
        for i, w in enumerate((self.params.setpoint.start,) + self.params.setpoint.waypoints):
            if not lim.travel_min <= w <= lim.travel_max:
                name = "setpoint.start" if i == 0 else f"setpoint.waypoints[{i - 1}]"
                raise ParameterError(name, f"{w:g} m is outside the travel {lim.travel_min:g} .. "
                                     f"{lim.travel_max:g} m")
        if self.params.setpoint.v_max > lim.v_max:
            raise ParameterError("setpoint.v_max", f"{self.params.setpoint.v_max:g} m/s exceeds the axis's "
                                 f"limits.v_max {lim.v_max:g} m/s")
        self.cycle = Cycle(self.params.setpoint)
        self.duration = run_duration(self, self.cycle.duration)
        self._plant: BallScrewAxis | None = None

    @property
    def plant_model(self) -> BallScrewAxis:
        """The plant, built on first use and shared by the stages."""
        if self._plant is None:
            self._plant = BallScrewAxis(self.params.plant)
        return self._plant

    def setpoint_stage(self) -> ServoSetpointStage | RecordedSetpointStage:
        """A new setpoint stage: the cycle, or the recorded setpoints when the run replays a bag."""
        return own_or_recorded(self, lambda: ServoSetpointStage(self.cycle, self.cfg.rates.setpoint_hz,
                                                                self.axis_names[0]))

    def move_limits(self, n_axes: int) -> MoveLimits:
        """Travel from ``limits``, the path's feed bound from ``limits.v_max``, acceleration, jerk
        and profile from the cycle's ``setpoint``."""
        lim, sp = self.params.limits, self.params.setpoint
        return MoveLimits((lim.travel_min,) * n_axes, (lim.travel_max,) * n_axes, lim.v_max,
                          sp.a_max, sp.j_max, sp.profile)

    def voltage_limits(self) -> tuple[float, ...]:
        """What the amplifier can put on each input channel [V] (the controller's limit)."""
        return (self.params.controller.V_max,)

    def controller_stage(self) -> ServoControllerStage:
        """A new controller stage at the control period: setpoint guard, following-error monitor, cascade."""
        m, T = self.params.plant.motor, self.cfg.rates.control_period
        ctrl = CascadeController(self.params.controller, self.params.plant.h, T, m.R, m.k_e, m.i_max)
        return ServoControllerStage(ctrl, SetpointGuard(self.params.limits, T, self.params.plant.x3_initial),
                                    FollowingErrorMonitor(self.params.limits, T),
                                    speed_commands=self.cfg.rates.velocity_periods > 0)

    def plant_stage(self) -> PlantStage:
        """A new plant stage on the shared plant, with the drive's velocity loop where the drive closes it."""
        r, m = self.cfg.rates, self.params.plant.motor
        drive = None
        if r.velocity_periods:
            drive = DriveVelocityLoops([CascadeController(self.params.controller, self.params.plant.h,
                                                          1.0 / r.drive_velocity_loop_hz, m.R, m.k_e, m.i_max)],
                                       r.velocity_periods)
        return PlantStage(self.plant_model, r.plant_substeps, r.plant_step, self.name, drive)

    def compiled_batch(self, N: int, progress: Callable[[int, int], None] | None = None) -> ServoBatch | None:
        """N control ticks through the compiled closed loop (:mod:`.servo_loop`); None where the
        drive closes the velocity loop (the batch then runs the stages tick by tick)."""
        rates = self.cfg.rates
        if rates.velocity_periods:
            return None
        gen, d_sp = self.setpoint_stage(), rates.divider(rates.setpoint_hz)
        n = (N + d_sp - 1) // d_sp
        samples = gen.samples(n) if isinstance(gen, ServoSetpointStage) else [gen.sample(j) for j in range(n)]
        return run_servo_loop(self, N, samples, progress)

    def monitor_stage(self) -> ServoMonitorStage:
        """A new monitor stage with fresh statistics."""
        return ServoMonitorStage(DeviationMonitor(self.params.monitor), self.params.plant.h)

