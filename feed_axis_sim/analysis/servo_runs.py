"""R closed-loop runs of the servo axis for the studies, and their result.

:func:`run_closed_loop_many` runs R rows (gain sets) through the batch's compiled closed loop
(:class:`feed_axis_sim.sim.servo_loop.ServoLoop`) as the paper's loop runs: no setpoint
guard, no contour monitoring, no transport delay; :class:`ClosedLoopRun` holds the rows
sampled at the control ticks and at the plant steps, with the definitions of the paper's
figures of merit over them (motoring energy, response time, slide error).
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from feed_axis_sim.control.cascade import CascadeParams
from feed_axis_sim.params import ParameterError, RunConfig
from feed_axis_sim.sim.machines import build_machine
from feed_axis_sim.sim.servo_axis import ServoAxisMachine, ServoSetpointStage
from feed_axis_sim.sim.servo_loop import ServoLoop
from feed_axis_sim.typing import FloatArray

__all__ = ["ClosedLoopRun", "cycle_setpoints", "run_closed_loop_many", "servo_machine"]

@dataclass(frozen=True)
class ClosedLoopRun:
    """R closed-loop runs sampled at the control ticks and (slide, current) at the plant steps.

    Attributes
    ----------
    T, h : float
        Control period and plant step [s].
    x : ndarray (N, R, 13)
        State k (before command k), as ``run_batch``'s state records.
    V : ndarray (N, R)
        Command k [V], held over [t_k, t_k+1).
    x_ref, v_ref : ndarray (N, R)
        Position [m] and velocity [m/s] setpoint held at tick k.
    measured_position : ndarray (N, R)
        Position-loop feedback at tick k [m] (h θ1 or x3, per ``position_feedback``).
    saturated : ndarray (N, R) of bool
        Command k clipped (voltage limit or current-limit window).
    x3_fine, i_fine : ndarray (N * substeps + 1, R)
        Slide position [m] and armature current [A] at every plant step from t = 0.
    wall_time_s, cpu_time_s : float
        Wall and process CPU time of the stepping [s].
    setup_time_s : float
        Wall time of the node matrices computed before the stepping [s].
    energy : ndarray (N, R)
        Motoring energy up to tick k [J], as the plant integrates it.
    energy_final : ndarray (R,)
        Motoring energy over the whole run [J].
    """

    T: float
    h: float
    x: np.ndarray
    V: np.ndarray
    x_ref: np.ndarray
    v_ref: np.ndarray
    measured_position: np.ndarray
    saturated: np.ndarray
    x3_fine: np.ndarray
    i_fine: np.ndarray
    wall_time_s: float
    cpu_time_s: float
    setup_time_s: float
    energy: np.ndarray
    energy_final: np.ndarray

    def motoring_energy(self, n_ticks: int | Sequence[int] | np.ndarray | None = None,
                        reading: str = "electrical") -> np.ndarray:
        """Energy per cycle counted over the motoring intervals only (Section 7) per row [J].

        The paper leaves out "the time intervals in which the motor shaft is dragged by the
        screw" (the energy generated there "is simply dissipated"). Two readings:

        * ``"electrical"`` (the one the studies use): ∫ max(V_a i_a, 0) dt, the amplifier's
          input power wherever it is positive;
        * ``"mechanical"``: ∫ V_a i_a dt over the intervals where the motor drives the
          shaft, T_M ω1 = k_T i_a ω1 > 0 (the intervals in which the screw drags the motor
          left out whole, the R i² of a braking interval included in neither).

        ``"electrical"`` is the plant's own integral (trapezoidal at the plant step, the
        command held over each control period: the energy of the state records);
        ``"mechanical"`` is left-point, the interval test at each plant step.

        Parameters
        ----------
        n_ticks : int or sequence of int, optional
            Control periods counted per row (default: all), for rows whose cycles are
            shorter than the run.
        reading : {"electrical", "mechanical"}
        """
        N, R = self.V.shape
        if reading == "electrical":
            if n_ticks is None:
                return np.array(self.energy_final)
            n = np.broadcast_to(np.asarray(n_ticks, dtype=np.int64), (R,))
            upto = np.vstack([self.energy, self.energy_final[None, :]])       # energy before tick k, k = 0 .. N
            counted: FloatArray = upto[np.minimum(n, N), np.arange(R)]
            return counted
        if reading != "mechanical":
            raise ValueError(f"unknown energy reading '{reading}': electrical, mechanical")
        sub = (self.i_fine.shape[0] - 1) // N
        V = np.repeat(self.V, sub, axis=0)
        i = self.i_fine
        omega = np.repeat(self.x[:, :, 6], sub, axis=0)
        dE = self.h * np.where(i[:-1] * omega > 0.0, V * i[:-1], 0.0)
        if n_ticks is None:
            total: FloatArray = dE.sum(axis=0)
            return total
        n = np.broadcast_to(np.asarray(n_ticks, dtype=np.int64), (R,))
        cum = np.concatenate([np.zeros((1, R)), np.cumsum(dE, axis=0)])
        mech: FloatArray = cum[np.minimum(n, N) * sub, np.arange(R)]
        return mech

    def response_time(self, t_start: float | np.ndarray, x_from: float | np.ndarray,
                      x_to: float | np.ndarray, fraction: float | np.ndarray = 0.99) -> np.ndarray:
        """τ per row [s]: from ``t_start`` until the slide first reaches x_from + fraction
        (x_to - x_from), linearly interpolated between plant steps (NaN: never reached).

        With ``x_from`` the mid-stroke and ``x_to`` the end of stroke this is the paper's
        "time the axis needs to travel from middle stroke to 99 % of its end" (Section 7).
        """
        R = self.x3_fine.shape[1]
        t0, xf, xt = (np.broadcast_to(np.asarray(v, dtype=float), (R,)) for v in (t_start, x_from, x_to))
        target = xf + fraction * (xt - xf)
        sgn = np.where(xt >= xf, 1.0, -1.0)
        d = sgn * (self.x3_fine - target)
        j = np.argmax(d >= 0.0, axis=0)
        cols = np.arange(R)
        dj, dj1 = d[j, cols], d[np.maximum(j - 1, 0), cols]
        tc = (j - 1) * self.h + self.h * (-dj1) / np.where(dj != dj1, dj - dj1, 1.0)
        tc = np.where(j == 0, 0.0, tc)
        return np.where(dj >= 0.0, tc - t0, math.nan)

    def slide_error_at(self, t: float | np.ndarray, x_set: float | np.ndarray) -> np.ndarray:
        """x_set - x3 per row [m] at time ``t`` (per row), x3 interpolated linearly between
        plant steps; > 0: the slide lags."""
        R = self.x3_fine.shape[1]
        u = np.broadcast_to(np.asarray(t, dtype=float), (R,)) / self.h
        j = np.clip(np.floor(u).astype(np.int64), 0, self.x3_fine.shape[0] - 2)
        w = np.clip(u - j, 0.0, 1.0)
        cols = np.arange(R)
        x3 = (1.0 - w) * self.x3_fine[j, cols] + w * self.x3_fine[j + 1, cols]
        err: FloatArray = np.asarray(x_set, dtype=float) - x3
        return err

    def slide_error(self, k: int | np.ndarray, x_set: float | np.ndarray) -> np.ndarray:
        """x_set - x3 per row [m] at control tick ``k`` (per row), > 0: the slide lags."""
        R = self.x.shape[1]
        kk = np.broadcast_to(np.asarray(k, dtype=np.int64), (R,))
        err: FloatArray = np.asarray(x_set, dtype=float) - self.x[np.minimum(kk, self.x.shape[0] - 1), np.arange(R), 5]
        return err


def cycle_setpoints(machine: ServoAxisMachine, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and velocity [m/s] setpoints held at each of N control ticks, sampled by the
    machine's own setpoint stage (the same numbers as the batch run and the node)."""
    rates = machine.cfg.rates
    d_sp = rates.divider(rates.setpoint_hz)
    gen, n = machine.setpoint_stage(), (N + d_sp - 1) // d_sp
    samples = gen.samples(n) if isinstance(gen, ServoSetpointStage) else [gen.sample(j) for j in range(n)]
    xs = np.repeat(np.array([s.position[0] for s in samples]), d_sp)[:N]
    vs = np.repeat(np.array([s.velocity[0] for s in samples]), d_sp)[:N]
    return xs, vs


def run_closed_loop_many(machine: ServoAxisMachine, kv_per_min: Sequence[float] | np.ndarray,
                         x_ref: np.ndarray, v_ref: np.ndarray,
                         x_init: np.ndarray | None = None,
                         k_FF: float | Sequence[float] | np.ndarray | None = None,
                         k_p: float | Sequence[float] | np.ndarray | None = None,
                         k_i: float | Sequence[float] | np.ndarray | None = None) -> ClosedLoopRun:
    """R closed loops of one machine stepped together, one row per gain set.

    The batch run's compiled loop (:class:`~feed_axis_sim.sim.servo_loop.ServoLoop`: state k
    observed, command k from the held setpoint and state k, the plant advanced over the
    period with command k held, ``plant_substeps`` steps) as the paper runs it: no setpoint
    guard, no contour monitoring, no transport delay.

    Parameters
    ----------
    machine : ServoAxisMachine
    kv_per_min : sequence of float, length R
        Position-loop gain per row [1/min].
    x_ref, v_ref : ndarray, shape (N,) or (N, R)
        Position [m] and velocity [m/s] setpoint held at each control tick.
    x_init : ndarray (13,) or (13, R), optional
        Initial state, shared or per row (default: the plant's).
    k_FF : float or sequence of float (length R), optional
        Velocity feed-forward gain per row [-] (default: the machine's ``controller.k_FF``).
    k_p, k_i : float or sequence of float (length R), optional
        Velocity-loop gains per row [V s/rad], [V/rad] (default: the machine's).
    """
    plant = machine.plant_model
    rates = machine.cfg.rates
    T, h, sub = rates.control_period, rates.plant_step, rates.plant_substeps
    g = machine.params.controller
    m = machine.params.plant.motor
    kv = np.asarray(kv_per_min, dtype=float).reshape(-1)
    R = kv.size
    k_ff, kp, ki = (np.broadcast_to(np.asarray(d if v is None else v, dtype=float), (R,))
                    for v, d in ((k_FF, g.k_FF), (k_p, g.k_p), (k_i, g.k_i)))
    gains = [dataclasses.replace(g, kv_per_min=float(kv[r]), k_FF=float(k_ff[r]), k_p=float(kp[r]),
                                 k_i=float(ki[r])) for r in range(R)]
    law = CascadeParams.of(gains, plant.h_screw, T, m.R, m.k_e, m.i_max)
    N = x_ref.shape[0]
    xr = np.ascontiguousarray(np.broadcast_to(x_ref.reshape(N, -1), (N, R)))
    vr = np.ascontiguousarray(np.broadcast_to(v_ref.reshape(N, -1), (N, R)))
    t_setup = time.perf_counter()
    # the plant's own e^{Ah} per grid node along the setpoints' travel, before the clock starts
    plant.prepare(h, float(xr.min()), float(xr.max()))
    t_setup = time.perf_counter() - t_setup
    sp = np.zeros((N, 3, R))
    sp[:, 0], sp[:, 1] = xr, vr
    # the paper's loop: no guard, no transport delay, no monitor (the schedule's loop otherwise)
    loop = ServoLoop(plant, law, sub, h, x_init=x_init)
    t0, c0 = time.perf_counter(), time.process_time()
    res = loop.run(sp, N, keep_fine=True)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    res.raise_error()
    assert res.x is not None and res.fine is not None
    xs = res.x.transpose(0, 2, 1)
    y = plant.measured_positions(res.x)
    return ClosedLoopRun(T, h, xs, res.V, xr, vr, y, res.saturated, res.fine[:, 0], res.fine[:, 1], wall, cpu,
                         t_setup, res.energy, res.energy_final)


def servo_machine(cfg: RunConfig) -> ServoAxisMachine:
    """The machine of a servo-* study: the paper's loop has no transport delay, so the studies
    run with d = 0 whatever ``rates.command_delay_ticks`` says (their R-row loop applies command
    k over period k)."""
    if cfg.machine != "servo_axis":
        raise ParameterError("machine", f"the servo-* studies are for a servo_axis file, this one is {cfg.machine}")
    machine = build_machine(dataclasses.replace(cfg, rates=dataclasses.replace(cfg.rates, command_delay_ticks=0)))
    assert isinstance(machine, ServoAxisMachine)        # the registry's servo_axis
    return machine
