"""The conventional second-order model of the stepper stage the paper compares against (seed 001, Fig. 12)."""
from __future__ import annotations

import math

import numpy as np

from feed_axis_sim.models.base import DriveSignals
from feed_axis_sim.models.stepper_stage import CONVENTIONAL_STATE_NAMES, StepperStageParams
from feed_axis_sim.typing import FloatArray

__all__ = ["ConventionalStage"]


class ConventionalStage:
    """The conventional second-order equivalent model the paper compares against (Fig. 12).

    One rigid degree of freedom at the table with linear friction, driven open loop::

        m_eq dv/dt = T_m / l - c_eq v,     dx/dt = v

    m_eq = m_T + (J_m + J_c + J_s) / l² (64.8 kg for Table 1/2: the rotor dominates),
    c_eq = b_n + (B_m + B_s) / l² (linear friction only). Input ``u = [T_m]``, the motor
    torque [N m]; :meth:`open_loop_torque` gives the paper's "gradually decreasing torque
    under open-loop conditions" for a pulse train. State ``[x, v]`` (table position [m],
    velocity [m/s]), ``x[0]`` the table position.

    Exact discretisation: the model is linear, so :meth:`step` uses its closed-form ZOH
    solution (no integration error at any h).
    """

    state_names = CONVENTIONAL_STATE_NAMES
    input_names = ("T_m",)

    def __init__(self, params: StepperStageParams | None = None) -> None:
        self.params = params = params if params is not None else StepperStageParams()
        self.m_eq = params.m_eq
        self.c_eq = params.c_eq
        self.l = params.l
        self._cache: dict[float, tuple[float, float]] = {}
        self._T0: dict[tuple[float, float], float] = {}

    def initial_state(self) -> FloatArray:
        """At rest at the origin, shape (2,)."""
        return np.zeros(2)

    def derivatives(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """f(x, u) = dx/dt, shape (2,): [v [m/s], dv/dt [m/s^2]] for the torque ``u[0]`` [N m]."""
        F = float(u[0]) / self.l
        return np.array([x[1], (F - self.c_eq * x[1]) / self.m_eq])

    def step(self, x: FloatArray, u: FloatArray, h: float) -> FloatArray:
        """Exact ZOH step, shapes (2,) -> (2,)."""
        co = self._cache.get(h)
        if co is None:
            a = self.c_eq / self.m_eq
            ea = math.exp(-a * h)
            co = (ea, (1.0 - ea) / a)
            self._cache[h] = co
        ea, g = co
        v_inf = float(u[0]) / self.l / self.c_eq
        v0 = float(x[1])
        return np.array([x[0] + v_inf * h + (v0 - v_inf) * g, v_inf + (v0 - v_inf) * ea])

    def open_loop_torque(self, t: float, stroke: float, duration: float) -> float:
        """Open-loop torque programme [N m] for a move of ``stroke`` [m] in ``duration`` [s].

        T_m(t) = T_0 (1 - t / duration) on [0, duration), 0 after: a torque decreasing
        linearly to zero as the pulse train ends, with T_0 sized (closed form with the linear
        friction) so that the rigid model is at ``stroke`` when the pulses stop. The paper
        gives no formula; this is the simplest programme that matches its description
        (Fig. 12: "driven with a gradually decreasing torque under open-loop conditions").
        """
        if t < 0.0 or t >= duration:
            return 0.0
        return self.torque_amplitude(stroke, duration) * (1.0 - t / duration)

    def torque_amplitude(self, stroke: float, duration: float) -> float:
        """T_0 [N m] of :meth:`open_loop_torque` (x(duration) = stroke from rest)."""
        key = (stroke, duration)
        T0 = self._T0.get(key)
        if T0 is None:
            a, tp = self.c_eq / self.m_eq, duration
            # response of m v' + c v = F0 (1 - t/tp) from rest: x(tp) = F0 * X1
            # x(t) = F0/c [t - t²/(2tp)] - F0/(c a) [(1 - e^{-at}) (1 + 1/(a tp)) - t/tp]
            X1 = (tp - 0.5 * tp - ((1.0 - math.exp(-a * tp)) * (1.0 + 1.0 / (a * tp)) - 1.0) / a) / self.c_eq
            T0 = stroke / X1 * self.l
            self._T0[key] = T0
        return T0

    def signals(self, x: FloatArray, u: FloatArray) -> DriveSignals:
        """Drive signals of the rigid model (no current: the input is the torque)."""
        T = float(u[0])
        w = float(x[1]) / self.l
        return DriveSignals(
            axis_position=np.array([x[0]]), axis_velocity=np.array([x[1]]),
            motor_speed=np.array([w]), motor_current=np.array([0.0]),
            motor_torque=np.array([T]), load_position=np.array([x[0]]),
            electrical_power=np.array([T * w]),
        )
