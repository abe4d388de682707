"""The stages every machine shares: the plant stage, the drives' velocity loops, the stamps.

The plant stage observes state k and advances the plant one control period with the command
of its slot held; where the drive closes the velocity loop (``rates.drive_velocity_loop_hz``
> 0) the command is a speed setpoint and :class:`DriveVelocityLoops` sets the voltage.
"""
from __future__ import annotations

import numpy as np

from feed_axis_sim.control.cascade import CascadeController, CascadeGains
from feed_axis_sim.models.base import Plant
from feed_axis_sim.basics.records import CommandSample, StateSample
from feed_axis_sim.basics.timebase import tick_stamp_ns

__all__ = ["DriveVelocityLoops", "PlantStage", "speed_channels", "stamp_ns"]


def stamp_ns(tick: int, rate_hz: int) -> int:
    """Integer-nanosecond stamp of tick ``tick`` at ``rate_hz`` (exact for rates dividing 1 GHz)."""
    return tick_stamp_ns(tick, rate_hz)


class DriveVelocityLoops:
    """The drives' velocity loops, where the drive closes them (``rates.drive_velocity_loop_hz``
    > 0, cyclic synchronous velocity): per axis the PI of the cascade
    (:meth:`CascadeController.voltage`, at the drive's period) on the motor speed, ``periods``
    times a control period, while the NC's speed setpoint is held. The NC runs the position
    loop alone (:meth:`CascadeController.speed_reference`)."""

    def __init__(self, ctrls: list[CascadeController], periods: int) -> None:
        self.ctrls, self.periods = ctrls, periods
        self.saturations = 0

    def set_gains(self, gains: CascadeGains) -> None:
        """A single-axis drive's new velocity-loop gains (k_p, k_i, V_max) from the next
        period on; the integrator is kept (bumpless)."""
        (ctrl,) = self.ctrls
        ctrl.gains = gains

    def voltages(self, omega_ref: tuple[float, ...], omega: np.ndarray) -> np.ndarray:
        """[V] per axis, shape (n_axes,), from the speed setpoints and the motor speeds [rad/s]."""
        out = np.empty(len(self.ctrls))
        for j, c in enumerate(self.ctrls):
            out[j], sat = c.voltage(float(omega_ref[j]), float(omega[j]))
            self.saturations += sat
        return out



def speed_channels(input_names: tuple[str, ...]) -> tuple[str, ...]:
    """The channels of speed commands: V_a -> omega_a, V_x -> omega_x."""
    return tuple("omega_" + n.split("_", 1)[-1] for n in input_names)



class PlantStage:
    """Any plant: observe state k, advance one control period with the command held.

    It sums the motoring energy the plant integrates over each period (``plant.advance``: the
    integral of max(V i, 0) over the plant steps, trapezoidal in i, V held): regenerated
    energy is dissipated, as the servo paper counts it, and a per-tick sample of V i would
    miss the current's ripple within a period.
    """

    def __init__(self, plant: Plant, substeps: int, h: float, name: str,
                 drive: "DriveVelocityLoops | None" = None) -> None:
        self.plant, self.substeps, self.h, self.name, self.drive = plant, substeps, h, name, drive
        self.n_inputs = len(plant.input_names)
        self.energy = np.zeros(len(plant.signals(plant.initial_state(), np.zeros(self.n_inputs)).motor_current))
        #: the input the plant saw last [V] (the drive's output where it closes the velocity loop)
        self.applied = np.zeros(self.n_inputs)

    def zero_command(self) -> CommandSample:
        """The command before the first slot and in the safe state: zero volts, or, where the
        drive closes the velocity loop, zero speed (the drive stops the axis itself)."""
        zero = tuple(0.0 for _ in range(self.n_inputs))
        if self.drive is None:
            return CommandSample(0, -1, (), zero, False)
        return CommandSample(0, -1, (), (), False, velocity=zero)

    def initial_state(self) -> np.ndarray:
        """The plant's state at the start of a run, shape (n_states,)."""
        return self.plant.initial_state()

    def observe(self, x: np.ndarray, u: np.ndarray, k: int, rate_hz: int) -> StateSample:
        """State sample of control tick k (stamped at ``rate_hz``) from the state x (n_states,) and
        the input u (n_inputs,) the plant saw: a copy of x, the drive signals (SI) and the motoring
        energy so far [J]."""
        s = self.plant.signals(x, u)
        return StateSample(stamp_ns(k, rate_hz), k, self.name, x.copy(), s.axis_position,
                           s.axis_velocity, s.motor_speed, s.motor_current, s.motor_torque,
                           s.load_position, s.electrical_power, self.energy.copy())

    def warm_up(self) -> None:
        """One throw-away step from the initial state: compiles (numba) or loads what the
        first period needs, ~0.2 s, before the run's clock (or its wall-time count) starts.
        Leaves no trace in the results: lockstep still equals batch bit for bit."""
        self.plant.advance(self.plant.initial_state(), np.zeros(self.n_inputs), self.h, 1)

    def advance(self, x: np.ndarray, cmd: CommandSample) -> np.ndarray:
        """One control period with the command of its slot: its voltages held, or its speed
        setpoints held while the drive's velocity loop sets the voltage each of its periods."""
        if self.drive is None:
            self.applied = np.asarray(cmd.voltage, dtype=float)
            return self._hold(x, self.applied, self.substeps)
        steps = self.substeps // self.drive.periods
        for _ in range(self.drive.periods):
            omega = self.plant.signals(x, self.applied).motor_speed
            self.applied = self.drive.voltages(cmd.velocity, omega)
            x = self._hold(x, self.applied, steps)
        return x

    def _hold(self, x: np.ndarray, u: np.ndarray, substeps: int) -> np.ndarray:
        """``substeps`` plant steps with the input u held, the plant's energy of them summed."""
        x, e = self.plant.advance(x, u, self.h, substeps)
        self.energy += e
        return x

