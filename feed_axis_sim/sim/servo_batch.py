"""A batch run of the servo axis through the compiled loop (:mod:`.servo_loop`), as records.

The loop returns columns; the records of each topic (the same objects, field for field and
bit for bit, that the stages give tick by tick) are built from them only when asked for:
a run whose records nobody reads pays for none.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from feed_axis_sim.control.cascade import CascadeParams
from feed_axis_sim.basics.records import CommandSample, DeviationSample, StateSample
from feed_axis_sim.sim.servo_loop import ServoLoop, ServoLoopResult
from feed_axis_sim.basics.timebase import period_ns
from feed_axis_sim.sim.loop_records import LoopRecords

__all__ = ["ServoBatch", "run_servo_loop"]


class ServoBatch(LoopRecords):
    """The records of one servo-axis batch run, built per topic on first use.

    Parameters
    ----------
    name : str
        The machine's name (state records carry it).
    setpoints : list of SetpointSample
        The setpoint stage's samples, one per setpoint tick.
    res : ServoLoopResult
        The loop's columns (R = 1).
    N, d_sp, d_mon, rate_hz : int
        Control ticks, control ticks per setpoint and per monitor tick, the control rate [Hz].
    h_screw, k_T, tolerance : float
        Screw ratio [m/rad], torque constant [N m/A], the monitor's tolerance [m].
    encoder : bool
        Position feedback from the motor encoder (h θ1), else the linear scale (x3).
    """

    def __init__(self, name: str, setpoints: list[Any], res: ServoLoopResult, N: int, d_sp: int, d_mon: int,
                 rate_hz: int, h_screw: float, k_T: float, tolerance: float, encoder: bool) -> None:
        self.name, self.setpoints, self.res = name, setpoints, res
        self.N, self.d_sp, self.d_mon, self.period = N, d_sp, d_mon, period_ns(rate_hz)
        self.h_screw, self.k_T, self.tolerance, self.encoder = h_screw, k_T, tolerance, encoder
        #: why the run stopped early (its records run up to that tick)
        self.error = res.error

    def setpoint(self) -> list[Any]:
        """The setpoint records of the run's setpoint ticks."""
        return self.setpoints[: (self.N + self.d_sp - 1) // self.d_sp]

    def state(self, lo: int = 0, hi: int | None = None) -> list[StateSample]:
        """State record k of every control tick (``PlantStage.observe``'s numbers), k = lo .. hi - 1."""
        assert self.res.x is not None
        X = self.res.x[:, :, 0]
        i_a, w, u = X[:, 12], X[:, 6], self.res.u[:, 0]
        pos = self.h_screw * X[:, 0] if self.encoder else X[:, 5]
        vel, torque, power = self.h_screw * w, self.k_T * i_a, u * i_a
        E, p = self.res.energy[:, 0], self.period
        return [StateSample(k * p, k, self.name, X[k].copy(), pos[k:k + 1].copy(), vel[k:k + 1].copy(),
                            w[k:k + 1].copy(), i_a[k:k + 1].copy(), torque[k:k + 1].copy(), X[k, 5:6].copy(),
                            power[k:k + 1].copy(), E[k:k + 1].copy()) for k in range(lo, self.N if hi is None else hi)]

    def command(self) -> list[CommandSample]:
        """Command record k of every control tick (``ServoControllerStage.update``'s numbers)."""
        r, p = self.res, self.period
        V, sat, st, fe = (a[:, 0].tolist() for a in (r.V, r.saturated, r.drive_state, r.following_error))
        return [CommandSample(k * p, k, ("V_a",), (V[k],), sat[k], st[k], (fe[k],)) for k in range(self.N)]

    def tcp_deviation(self) -> list[DeviationSample]:
        """Deviation record of every monitor tick (``ServoMonitorStage.update``'s numbers)."""
        cols = [c.tolist() for c in self.res.monitor[:, :, 0].T]
        nom, act, fol, dev, struct, peak, rms, breach = cols
        p, d, tol = self.period * self.d_mon, self.d_mon, self.tolerance
        return [DeviationSample(m * p, m, (nom[m], 0.0, 0.0), (act[m], 0.0, 0.0), (dev[m], 0.0, 0.0),
                                (fol[m], 0.0, 0.0), (struct[m], 0.0, 0.0), (peak[m], 0.0, 0.0), (rms[m], 0.0, 0.0),
                                tol, breach[m] != 0.0) for m in range((self.N + d - 1) // d)]

    def columns(self) -> dict[str, dict[str, Any]]:
        """topic -> its stamps [ns], first record and the fields an analysis reads, as columns
        (float64, the values of the records' fields)."""
        r, N, p = self.res, self.N, self.period
        X = r.x[:N, :, 0] if r.x is not None else np.zeros((N, 13))
        i_a, w = X[:, 12], X[:, 6]
        sp = self.setpoint()
        n_m = (N + self.d_mon - 1) // self.d_mon
        mon = r.monitor[:n_m, :, 0]
        zeros = np.zeros(n_m)
        return {
            "setpoint": {"stamps": np.array([s.stamp_ns for s in sp], dtype=np.int64), "first": sp[0],
                         "cols": {"position": np.array([s.position for s in sp], dtype=float),
                                  "velocity": np.array([s.velocity for s in sp], dtype=float)}},
            "state": {"stamps": np.arange(N, dtype=np.int64) * p, "first": self.state_at(0),
                      "cols": {"axis_position": (self.h_screw * X[:, 0] if self.encoder else X[:, 5])[:, None],
                               "load_position": X[:, 5:6], "axis_velocity": (self.h_screw * w)[:, None],
                               "motor_current": X[:, 12:13], "motor_torque": (self.k_T * i_a)[:, None],
                               "electrical_power": (r.u[:N, 0] * i_a)[:, None], "energy_motoring": r.energy[:N]}},
            "command": {"stamps": np.arange(N, dtype=np.int64) * p, "first": None,
                        "cols": {"voltage": r.V[:N], "saturated": r.saturated[:N, 0].astype(float),
                                 "drive_state": r.drive_state[:N, 0].astype(float)}},
            "tcp_deviation": {"stamps": np.arange(n_m, dtype=np.int64) * p * self.d_mon, "first": None,
                              "cols": {"deviation": np.column_stack([mon[:, 3], zeros, zeros]),
                                       "tolerance": np.full(n_m, self.tolerance), "breach": mon[:, 7].copy()}},
        }


def setpoint_columns(samples: list[Any]) -> np.ndarray:
    """(n, 3, 1) position, velocity, acceleration of single-axis setpoint records, the loop's input."""
    out = np.empty((len(samples), 3, 1))
    out[:, 0, 0] = [s.position[0] for s in samples]
    out[:, 1, 0] = [s.velocity[0] for s in samples]
    out[:, 2, 0] = [s.acceleration[0] for s in samples]
    return out


def run_servo_loop(machine: Any, N: int, samples: list[Any],
                   progress: Callable[[int, int], None] | None = None) -> ServoBatch:
    """N control ticks of a servo-axis machine (:class:`~.servo_axis.ServoAxisMachine`) through
    the compiled loop, with its guard, limits, monitor and command delay, on the setpoint
    stage's ``samples`` (at least one per setpoint tick)."""
    rates, pp = machine.cfg.rates, machine.params
    d_sp, d_mon = rates.divider(rates.setpoint_hz), rates.divider(rates.monitor_hz)
    plant, m, T = machine.plant_model, pp.plant.motor, rates.control_period
    law = CascadeParams.of(pp.controller, pp.plant.h, T, m.R, m.k_e, m.i_max)
    loop = ServoLoop(plant, law, rates.plant_substeps, rates.plant_step, rates.command_delay_ticks, d_sp, d_mon,
                     pp.limits, pp.monitor.tolerance, x_last=pp.plant.x3_initial)
    res = loop.run(setpoint_columns(samples), N, chunk=1000, progress=progress)
    return ServoBatch(machine.name, samples, res, res.ticks, d_sp, d_mon, rates.control_hz, plant.h_screw, pp.plant.motor.k_T,
                      pp.monitor.tolerance, plant.p.position_feedback != "linear_scale")
