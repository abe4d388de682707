"""What every plant model offers to the simulator, the nodes and the studies.

A plant is a frozen parameter object plus pure functions of (state, input). The simulator
(:mod:`feed_axis_sim.sim`) owns time and the state vector; a plant never stores either.
SI units throughout: m, rad, s, N, N m, V, A.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from feed_axis_sim.typing import FloatArray

__all__ = ["Plant", "DriveSignals", "DivergenceError"]


class DivergenceError(ArithmeticError):
    """The integrated state left its physical envelope (unstable gains, too coarse a step)."""


@dataclass(frozen=True)
class DriveSignals:
    """What a drive measures and what a user plots, per axis/motor (arrays, SI)."""

    axis_position: FloatArray     # [m] position feedback (encoder or scale, as configured)
    axis_velocity: FloatArray     # [m/s] velocity feedback
    motor_speed: FloatArray       # [rad/s]
    motor_current: FloatArray     # [A]
    motor_torque: FloatArray      # [N m]
    load_position: FloatArray     # [m] actual slide/table position
    electrical_power: FloatArray  # [W] V*i, negative when regenerating


class Plant(Protocol):
    """Continuous-time plant  dx/dt = f(x, u)  with an own fixed-step integrator."""

    state_names: tuple[str, ...]
    input_names: tuple[str, ...]

    def initial_state(self) -> FloatArray:
        """The state at the start of a run, shape (n_states,)."""

    def derivatives(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """f(x, u): the model's equations, for reference solvers (solve_ivp) and tests."""

    def step(self, x: FloatArray, u: FloatArray, h: float) -> FloatArray:
        """Advance the state by h with the input u held (zero-order hold)."""

    def advance(self, x: FloatArray, u: FloatArray, h: float, n: int) -> tuple[FloatArray, FloatArray]:
        """n steps of h with u held: the state and the motoring energy of the steps per motor
        [J] (the integral of max(V i, 0), trapezoidal at the step): the one energy integral."""

    def signals(self, x: FloatArray, u: FloatArray) -> DriveSignals:
        """What the drive measures at state ``x`` with input ``u``."""

    def electrical_power(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """Electrical input power per motor [W] (cheap: the plant stage calls it every step)."""
