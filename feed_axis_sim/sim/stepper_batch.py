"""A batch run of the stepper stage through the compiled loop (:mod:`.stepper_loop`), as records.

The loop returns columns; the records of each topic (the same objects, field for field and
bit for bit, that the stages give tick by tick) are built from them only when asked for:
a run whose records nobody reads pays for none.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from feed_axis_sim.basics.records import CommandSample, DeviationSample, PulseTrainSample, StateSample
from feed_axis_sim.basics.timebase import period_ns
from feed_axis_sim.sim.loop_records import LoopRecords
from feed_axis_sim.sim.stepper_loop import StepperLoop, StepperLoopResult

__all__ = ["SetpointColumns", "StepperBatch", "run_stepper_loop", "setpoint_columns"]

#: the pulse train's fields as columns: pulse_count (int64), ideal_position [m],
#: pulse_frequency_hz [Hz], stamps [ns]
SetpointColumns = dict[str, np.ndarray]


def setpoint_columns(samples: list[PulseTrainSample]) -> SetpointColumns:
    """The columns of pulse-train records (a recorded stream, any setpoint stage's samples)."""
    return {"pulse_count": np.array([s.pulse_count for s in samples], dtype=np.int64),
            "ideal_position": np.array([s.ideal_position for s in samples], dtype=float),
            "pulse_frequency_hz": np.array([s.pulse_frequency_hz for s in samples], dtype=float),
            "stamps": np.array([s.stamp_ns for s in samples], dtype=np.int64)}


class StepperBatch(LoopRecords):
    """The records of one stepper-stage batch run, built per topic on first use.

    Parameters
    ----------
    name : str
        The machine's name (state records carry it).
    sample : callable
        ``sample(j)``: the setpoint record of setpoint tick j (the setpoint stage's).
    sp : SetpointColumns
        The same setpoints as columns, one per setpoint tick of the run.
    res : StepperLoopResult
        The loop's columns (R = 1).
    N, d_sp, d_mon, rate_hz : int
        Control ticks, control ticks per setpoint and per monitor tick, the control rate [Hz].
    tolerance : float
        The monitor's tolerance [m].
    """

    def __init__(self, name: str, sample: Callable[[int], PulseTrainSample], sp: SetpointColumns,
                 res: StepperLoopResult, N: int, d_sp: int, d_mon: int, rate_hz: int, tolerance: float) -> None:
        self.name, self.sample, self.sp, self.res = name, sample, sp, res
        self.N, self.d_sp, self.d_mon, self.period = N, d_sp, d_mon, period_ns(rate_hz)
        self.tolerance = tolerance
        self.n_sp, self.n_mon = (N + d_sp - 1) // d_sp, (N + d_mon - 1) // d_mon
        #: why the run stopped early (its records run up to that tick)
        self.error = res.error

    def setpoint(self) -> list[PulseTrainSample]:
        """The setpoint records of the run's setpoint ticks."""
        return [self.sample(j) for j in range(self.n_sp)]

    def state(self, lo: int = 0, hi: int | None = None) -> list[StateSample]:
        """State record k of every control tick (``PlantStage.observe``'s numbers), k = lo .. hi - 1."""
        assert self.res.x is not None
        X, S, E, p = self.res.x[:, :, 0], self.res.signals[:, :, 0], self.res.energy[:, 0:1], self.period
        return [StateSample(k * p, k, self.name, X[k].copy(), X[k, 6:7].copy(), X[k, 7:8].copy(), X[k, 3:4].copy(),
                            S[k, 0:1].copy(), S[k, 1:2].copy(), X[k, 6:7].copy(), S[k, 2:3].copy(), E[k].copy())
                for k in range(lo, self.N if hi is None else hi)]

    def command(self) -> list[CommandSample]:
        """Command record k of every control tick (``StepperDriverStage.update``'s numbers)."""
        ua, ub = (self.res.V[:self.N, i, 0].tolist() for i in range(2))
        p = self.period
        return [CommandSample(k * p, k, ("u_a", "u_b"), (ua[k], ub[k]), False, 0) for k in range(self.N)]

    def tcp_deviation(self) -> list[DeviationSample]:
        """Deviation record of every monitor tick (``StepperMonitorStage.update``'s numbers)."""
        nom, act, fol, dev, struct, peak, rms, breach = (c.tolist() for c in self.res.monitor[:, :, 0].T)
        p, tol = self.period * self.d_mon, self.tolerance
        return [DeviationSample(m * p, m, (nom[m], 0.0, 0.0), (act[m], 0.0, 0.0), (dev[m], 0.0, 0.0),
                                (fol[m], 0.0, 0.0), (struct[m], 0.0, 0.0), (peak[m], 0.0, 0.0), (rms[m], 0.0, 0.0),
                                tol, breach[m] != 0.0) for m in range(self.n_mon)]

    def columns(self) -> dict[str, dict[str, Any]]:
        """topic -> its stamps [ns], first record and the fields an analysis reads, as columns
        (float64, the values of the records' fields)."""
        r, N, p, n_sp, n_m = self.res, self.N, self.period, self.n_sp, self.n_mon
        X = r.x[:N, :, 0] if r.x is not None else np.zeros((N, 8))
        S = r.signals[:N, :, 0]
        mon = r.monitor[:n_m, :, 0]
        zeros = np.zeros(n_m)
        return {
            "setpoint": {"stamps": self.sp["stamps"][:n_sp], "first": self.sample(0),
                         "cols": {"ideal_position": self.sp["ideal_position"][:n_sp],
                                  "pulse_count": self.sp["pulse_count"][:n_sp].astype(float),
                                  "pulse_frequency_hz": self.sp["pulse_frequency_hz"][:n_sp]}},
            "state": {"stamps": np.arange(N, dtype=np.int64) * p, "first": self.state_at(0),
                      "cols": {"axis_position": X[:, 6:7], "load_position": X[:, 6:7], "axis_velocity": X[:, 7:8],
                               "motor_current": S[:, 0:1], "motor_torque": S[:, 1:2],
                               "electrical_power": S[:, 2:3], "energy_motoring": r.energy[:N, 0:1]}},
            "command": {"stamps": np.arange(N, dtype=np.int64) * p, "first": None,
                        "cols": {"voltage": r.V[:N, :, 0], "saturated": np.zeros(N), "drive_state": np.zeros(N)}},
            "tcp_deviation": {"stamps": np.arange(n_m, dtype=np.int64) * p * self.d_mon, "first": None,
                              "cols": {"deviation": np.column_stack([mon[:, 3], zeros, zeros]),
                                       "tolerance": np.full(n_m, self.tolerance), "breach": mon[:, 7].copy()}},
        }


def run_stepper_loop(machine: Any, N: int, sample: Callable[[int], PulseTrainSample], sp: SetpointColumns,
                     progress: Callable[[int, int], None] | None = None) -> StepperBatch:
    """N control ticks of a stepper-stage machine (:class:`~.stepper_stage.StepperStageMachine`)
    through the compiled loop, with its driver, monitor and command delay, on the setpoints
    ``sp`` (columns of at least one sample per setpoint tick; ``sample(j)`` gives their records)."""
    rates = machine.cfg.rates
    d_sp, d_mon = rates.divider(rates.setpoint_hz), rates.divider(rates.monitor_hz)
    tol = machine.monitor.tolerance
    loop = StepperLoop(machine.plant_model, machine.driver_params, rates.plant_substeps, rates.plant_step,
                       rates.command_delay_ticks, d_sp, d_mon, tol)
    res = loop.run(sp["pulse_count"], sp["ideal_position"], N, chunk=1000, progress=progress)
    return StepperBatch(machine.name, sample, sp, res, res.ticks, d_sp, d_mon, rates.control_hz, tol)
