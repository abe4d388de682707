"""The three-axis gantry (seed 002): the paper's motion, one cascade per axis, the 18-DOF plant, the TCP monitor."""
from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, cast

import numpy as np

from feed_axis_sim.control.cascade import CascadeController, CascadeParams
from feed_axis_sim.control.trajectory import MoveLimits
from feed_axis_sim.monitor.deviation import DeviationMonitor, MonitorParams
from feed_axis_sim.params import ParameterError, RunConfig, build, spec
from feed_axis_sim.models.base import Plant
from feed_axis_sim.sim.recorded_setpoints import RecordedSetpointStage, own_or_recorded, run_duration
from feed_axis_sim.basics.records import TOPIC_TYPES, CommandSample, DeviationSample, SetpointSample, StateSample
from feed_axis_sim.sim.stages import DriveVelocityLoops, PlantStage, speed_channels, stamp_ns
from feed_axis_sim.basics.timebase import seconds

if TYPE_CHECKING:     # the plant's module is imported when a gantry is built, not with the registry
    from feed_axis_sim.models.gantry_plant import GantryPlant
    from feed_axis_sim.sim.gantry_batch import GantryBatch

__all__ = ["GantryControllerStage", "GantryMachine", "GantryMonitorStage", "GantrySetpointParams",
           "GantrySetpointStage"]


@dataclass(frozen=True, kw_only=True)
class GantrySetpointParams:
    """The paper's motion (Section 5): the ``moving`` axes follow its speed profile."""

    moving: str = spec("xz", doc="axes that move, any of x, y, z (e.g. 'x', 'xz')")
    start: tuple[float, ...] = spec((0.4, 0.0, 0.0), unit="m", doc="start position x, y, z")
    v: float = spec(0.3, unit="m/s", positive=True, max=1.0, doc="cruise feed (paper: 18 m/min)")

    def __post_init__(self) -> None:
        if not self.moving or any(c not in "xyz" for c in self.moving) or len(set(self.moving)) != len(self.moving):
            raise ParameterError("setpoint.moving", f"axes from x, y, z, each once, got '{self.moving}'")
        if len(self.start) != 3:
            raise ParameterError("setpoint.start", f"needs x, y, z, got {len(self.start)} values")


class GantrySetpointStage:
    """The gantry's own setpoints: the paper's speed profile on the moving axes, the others held at the start."""

    AXES = ("x", "y", "z")
    #: the samples of the motions sampled last, (parameters, rate) -> samples 0 .. n - 1
    _kept: "OrderedDict[tuple[Any, ...], tuple[list[SetpointSample], np.ndarray]]" = OrderedDict()
    KEPT = 8

    def __init__(self, p: GantrySetpointParams, rate_hz: int) -> None:
        from feed_axis_sim.control.gantry_profiles import PaperSpeedProfile
        self.params, self.start, self.rate_hz = p, tuple(p.start), rate_hz
        self.profiles = {"xyz".index(a): PaperSpeedProfile(v=p.v, start=p.start["xyz".index(a)])
                         for a in p.moving}

    def samples(self, n: int) -> list[SetpointSample]:
        """Samples 0 .. n - 1, as :meth:`sample` gives them. The motion is a pure function of its
        parameters and rate, so the samples are kept for the next stage of the same motion (the
        runs of a sweep or a study share them; records are frozen)."""
        return self._kept_samples(n)[0][:n]

    def columns(self, n: int) -> np.ndarray:
        """(n, 3, 3, 1) position, velocity, acceleration (second index) of X, Y, Z of samples
        0 .. n - 1 (the compiled loop's input), kept with the samples; read-only."""
        return self._kept_samples(n)[1][:n]

    def _kept_samples(self, n: int) -> tuple[list[SetpointSample], np.ndarray]:
        key = (self.params, self.rate_hz)
        have, cols = self._kept.pop(key, ([], np.zeros((0, 3, 3, 1))))
        if len(have) < n:
            from feed_axis_sim.sim.gantry_batch import gantry_setpoint_columns
            new = [self.sample(j) for j in range(len(have), n)]
            have, cols = have + new, np.concatenate([cols, gantry_setpoint_columns(new)])
            cols.flags.writeable = False
        self._kept[key] = (have, cols)
        while len(self._kept) > self.KEPT:
            self._kept.popitem(last=False)
        return have, cols

    def sample(self, j: int) -> SetpointSample:
        """Setpoint tick j: position [m], velocity [m/s], acceleration [m/s^2] of X, Y, Z at its stamp."""
        ns = stamp_ns(j, self.rate_hz)
        t = seconds(ns)
        pos, vel, acc = list(self.start), [0.0] * 3, [0.0] * 3
        for i, prof in self.profiles.items():
            pos[i], vel[i], acc[i] = prof.sample(t)
        return SetpointSample(ns, j, self.AXES, tuple(pos), tuple(vel), tuple(acc))


class GantryControllerStage:
    """One cascade controller per axis (per-axis gains from drives.x/y/z)."""

    def __init__(self, ctrls: list[CascadeController], speed_commands: bool = False) -> None:
        self.ctrls = ctrls
        self.speed_commands = speed_commands     # the drives close the velocity loops
        self.saturations = 0
        self.held: list[float | None] = [None] * len(ctrls)   # last finite position per axis
        self.events: dict[str, int] = {}

    def update(self, sp: SetpointSample, st: StateSample) -> CommandSample:
        """The command of control tick ``st.seq``: per axis the armature voltage [V], or the motor
        speed setpoint [rad/s] where the drives close the velocity loops.

        A setpoint that is not finite is rejected per axis: the last finite position is held
        (the measured one before any) with zero velocity, and the event counted.
        """
        V: list[float] = []
        fe: list[float] = []
        sat = False
        for j, c in enumerate(self.ctrls):
            x_ref, v_ref = sp.position[j], sp.velocity[j]
            if math.isfinite(x_ref) and math.isfinite(v_ref) and math.isfinite(sp.acceleration[j]):
                self.held[j] = x_ref
            else:       # the setpoint guard's policy: reject, hold the last valid position, v = 0
                event = "setpoint not finite: rejected, last valid position held"
                self.events[event] = self.events.get(event, 0) + 1
                held = self.held[j]
                x_ref = held if held is not None else float(st.axis_position[j])
                v_ref = 0.0
            x_meas = float(st.axis_position[j])
            if self.speed_commands:
                V.append(c.speed_reference(x_ref, v_ref, x_meas))
                fe.append(x_ref - x_meas)
                continue
            out = c.update(x_ref, v_ref, x_meas, float(st.motor_speed[j]))
            V.append(out.voltage)
            fe.append(out.following_error)
            sat = sat or out.saturated
        if self.speed_commands:
            return CommandSample(st.stamp_ns, st.seq, speed_channels(("V_x", "V_y", "V_z")), (), False, 0, tuple(fe),
                                 tuple(V))
        self.saturations += sat
        return CommandSample(st.stamp_ns, st.seq, ("V_x", "V_y", "V_z"), tuple(V), sat, 0, tuple(fe))

    def report(self) -> dict[str, Any]:
        """Events for /diagnostics and the run summary: saturated ticks and rejected setpoints."""
        return {"saturated_ticks": self.saturations, **self.events}


class GantryMonitorStage:
    """The TCP from the elastic DOFs and lever arms against the nominal TCP of the setpoints,
    split into the axes' following error and the structure's deformation."""

    def __init__(self, monitor: DeviationMonitor, plant: GantryPlant) -> None:
        self.monitor, self.plant = monitor, plant

    def set_params(self, params: MonitorParams) -> None:
        """New monitor parameters (the tolerance) from the next update on; the statistics are kept."""
        self.monitor.params = params

    def update(self, sp: SetpointSample, st: StateSample, seq: int) -> DeviationSample:
        """Monitor tick ``seq``: actual TCP against the nominal TCP of the setpoint positions [m]."""
        nominal, actual, following = self.plant.tcp_parts(st.x, np.asarray(sp.position, dtype=float))
        r = self.monitor.update(nominal, actual, following)
        return DeviationSample(st.stamp_ns, seq, **vars(r))


class GantryMachine:
    """The three-axis gantry: 18-DOF structure with three servo drives."""

    name = "gantry"
    setpoint_type = TOPIC_TYPES["setpoint"]

    @staticmethod
    def parameter_classes() -> dict[str, type]:
        """The machine's sections of the parameter file and the class each is built as."""
        from feed_axis_sim.models.gantry_params import GantryParams
        from feed_axis_sim.sim.gantry_config import GantryDriveSection
        return {"plant": GantryParams, "drives": GantryDriveSection, "setpoint": GantrySetpointParams,
                "monitor": MonitorParams}

    def __init__(self, cfg: RunConfig) -> None:
        from feed_axis_sim.sim.gantry_config import GantryConfig
        s = cfg.sections
        self.cfg = cfg
        g = GantryConfig.from_mapping({k: s[k] for k in ("plant", "drives") if k in s})
        self.plant_params, self.drives = g.plant, g.drives
        self.setpoint = build(GantrySetpointParams, s.get("setpoint", {}), "setpoint.")
        # the machine starts at rest where its setpoints start
        x0, y0, z0 = self.setpoint.start
        self.plant_params = dataclasses.replace(self.plant_params, x_initial=x0, y_initial=y0, z_initial=z0)
        self.monitor = MonitorParams.from_mapping(s.get("monitor", {}))
        self.duration = run_duration(self, 2.5)   # the paper's motion ends at 2.0 s
        self._plant: GantryPlant | None = None
        self._law: CascadeParams | None = None

    @property
    def plant_model(self) -> GantryPlant:
        """The plant, built (and its module imported) on first use and shared by the stages."""
        if self._plant is None:
            from feed_axis_sim.models.gantry_plant import GantryPlant
            self._plant = GantryPlant(self.plant_params, self.drives)
        return self._plant

    def setpoint_stage(self) -> GantrySetpointStage | RecordedSetpointStage:
        """A new setpoint stage: the paper's motion, or the recorded setpoints when the run replays a bag."""
        return own_or_recorded(self, lambda: GantrySetpointStage(self.setpoint, self.cfg.rates.setpoint_hz))

    def voltage_limits(self) -> tuple[float, ...]:
        """What each axis amplifier can put on its motor [V] (its controller's limit)."""
        return tuple(a.controller.V_max for a in (self.drives.x, self.drives.y, self.drives.z))

    def controller_stage(self) -> GantryControllerStage:
        """A new controller stage: one cascade per axis with the gains of drives.x/y/z, at the control period."""
        T = self.cfg.rates.control_period
        return GantryControllerStage([
            CascadeController(a.controller, a.h, T, a.R, a.k_e, a.i_max)
            for a in (self.drives.x, self.drives.y, self.drives.z)], speed_commands=self.cfg.rates.velocity_periods > 0)

    def plant_stage(self) -> PlantStage:
        """A new plant stage on the shared plant, with the drives' velocity loops where the drives close them."""
        r = self.cfg.rates
        drive = None
        if r.velocity_periods:
            drive = DriveVelocityLoops([CascadeController(a.controller, a.h, 1.0 / r.drive_velocity_loop_hz, a.R,
                                                          a.k_e, a.i_max)
                                        for a in (self.drives.x, self.drives.y, self.drives.z)], r.velocity_periods)
        # the stage reads the model's fixed name tuples as the protocol's tuple[str, ...]
        return PlantStage(cast(Plant, self.plant_model), r.plant_substeps, r.plant_step, self.name, drive)

    def compiled_batch(self, N: int, progress: Callable[[int, int], None] | None = None) -> GantryBatch | None:
        """N control ticks through the compiled closed loop (:mod:`.gantry_loop`); None where the
        drives close the velocity loops (the batch then runs the stages tick by tick)."""
        from feed_axis_sim.sim.gantry_batch import run_gantry_loop
        rates = self.cfg.rates
        if rates.velocity_periods:
            return None
        gen, d_sp = self.setpoint_stage(), rates.divider(rates.setpoint_hz)
        n = (N + d_sp - 1) // d_sp
        if isinstance(gen, GantrySetpointStage):
            return run_gantry_loop(self, N, gen.samples(n), progress, gen.columns(n))
        return run_gantry_loop(self, N, [gen.sample(j) for j in range(n)], progress)

    def control_law(self) -> CascadeParams:
        """The three axes' control law at the control period (columns X, Y, Z), built once: the
        compiled loop's (each controller stage builds its own controllers)."""
        if self._law is None:
            from feed_axis_sim.sim.gantry_batch import gantry_law
            self._law = gantry_law(self, self.cfg.rates.control_period)
        return self._law

    def monitor_stage(self) -> GantryMonitorStage:
        """A new monitor stage with fresh statistics."""
        return GantryMonitorStage(DeviationMonitor(self.monitor), self.plant_model)

    def move_limits(self, n_axes: int) -> MoveLimits:
        """Moves without travel limits (the paper gives none), at the cycle's feed ``setpoint.v``;
        path acceleration 2 m/s^2 and jerk 50 m/s^3."""
        return MoveLimits((-math.inf,) * n_axes, (math.inf,) * n_axes, self.setpoint.v, 2.0, 50.0, "jerk_limited")

    def warm_up_realtime(self) -> None:
        """Fill the plant's table of bin discretisations along this run's own move: a batch
        run of the machine, results dropped. A bin costs milliseconds to discretise and the
        paper's move crosses about a hundred, which a realtime period cannot absorb; warm, a
        plant step costs a few microseconds (the compiled step, :mod:`~feed_axis_sim.models.gantry_step`).
        The table holds functions of the bin alone: the run's numbers do not change."""
        from feed_axis_sim.sim.schedule import run_batch
        run_batch(self, keep=False)

