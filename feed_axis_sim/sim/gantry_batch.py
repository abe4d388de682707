"""A batch run of the gantry through the compiled loop (:mod:`.gantry_loop`), as records.

The loop returns columns; the records of each topic (the same objects, field for field and
bit for bit, that the stages give tick by tick) are built from them only when asked for:
a run whose records nobody reads pays for none.
"""
from __future__ import annotations

import itertools
from typing import Any, Callable

import numpy as np

from feed_axis_sim.basics.records import CommandSample, DeviationSample, StateSample
from feed_axis_sim.basics.timebase import period_ns
from feed_axis_sim.sim.loop_records import LoopRecords
from feed_axis_sim.control.cascade import CascadeParams
from feed_axis_sim.models.gantry_plant import GantryPlant
from feed_axis_sim.sim.gantry_loop import GantryLoop, GantryLoopResult

__all__ = ["GantryBatch", "run_gantry_loop", "gantry_setpoint_columns", "CHANNELS"]

#: the command's channels, axis order X, Y, Z
CHANNELS = ("V_x", "V_y", "V_z")


class GantryBatch(LoopRecords):
    """The records of one gantry batch run, built per topic on first use.

    Parameters
    ----------
    name : str
        The machine's name (state records carry it).
    setpoints : list of SetpointSample
        The setpoint stage's samples, one per setpoint tick.
    res : GantryLoopResult
        The loop's columns (R = 1).
    plant : GantryPlant
        The plant whose signals the state records carry (:meth:`GantryPlant.signals`).
    N, d_sp, d_mon, rate_hz : int
        Control ticks, control ticks per setpoint and per monitor tick, the control rate [Hz].
    tolerance : float
        The monitor's tolerance [m].
    """

    def __init__(self, name: str, setpoints: list[Any], res: GantryLoopResult, plant: GantryPlant, N: int,
                 d_sp: int, d_mon: int, rate_hz: int, tolerance: float) -> None:
        self.name, self.setpoints, self.res, self.plant = name, setpoints, res, plant
        self.N, self.d_sp, self.d_mon, self.period = N, d_sp, d_mon, period_ns(rate_hz)
        self.tolerance = tolerance
        #: why the run stopped early (its records run up to that tick)
        self.error: Exception | None = res.error

    def setpoint(self) -> list[Any]:
        """The setpoint records of the run's setpoint ticks."""
        return self.setpoints[: (self.N + self.d_sp - 1) // self.d_sp]

    def state(self, lo: int = 0, hi: int | None = None) -> list[StateSample]:
        """State record k of every control tick (``PlantStage.observe``'s numbers), k = lo .. hi - 1."""
        X, U, E, p = self.res.x[:, :, 0], self.res.u[:, :, 0], self.res.energy[:, :, 0], self.period
        out = []
        for k in range(lo, self.N if hi is None else hi):
            s = self.plant.signals(X[k], U[k])
            out.append(StateSample(k * p, k, self.name, X[k].copy(), s.axis_position, s.axis_velocity, s.motor_speed,
                                   s.motor_current, s.motor_torque, s.load_position, s.electrical_power,
                                   E[k].copy()))
        return out

    def command(self) -> list[CommandSample]:
        """Command record k of every control tick (``GantryControllerStage.update``'s numbers)."""
        r, p = self.res, self.period
        V, fe, sat = r.V[:, :, 0].tolist(), r.following_error[:, :, 0].tolist(), r.saturated[:, 0].tolist()
        return [CommandSample(k * p, k, CHANNELS, tuple(V[k]), sat[k], 0, tuple(fe[k])) for k in range(self.N)]

    def tcp_deviation(self) -> list[DeviationSample]:
        """Deviation record of every monitor tick (``GantryMonitorStage.update``'s numbers)."""
        n_m = (self.N + self.d_mon - 1) // self.d_mon
        mon = self.res.monitor[:n_m, :, :, 0].tolist()
        breach = self.res.breach[:n_m, 0].tolist()
        p, tol = self.period * self.d_mon, self.tolerance
        out = []
        for m in range(n_m):
            nom, act, dev, fol, struct, peak, rms = (tuple(f) for f in mon[m])
            out.append(DeviationSample(m * p, m, nom, act, dev, fol, struct, peak, rms, tol, breach[m]))
        return out

    def columns(self) -> dict[str, dict[str, Any]]:
        """topic -> its stamps [ns], first record and the fields an analysis reads, as columns
        (float64, the values of the records' fields)."""
        r, N, p, plant = self.res, self.N, self.period, self.plant
        X, U = r.x[:N, :, 0], r.u[:N, :, 0]
        i_a = X[:, 42:45]
        sp = self.setpoint()
        n_m = (N + self.d_mon - 1) // self.d_mon
        mon = r.monitor[:n_m, :, :, 0]
        return {
            "setpoint": {"stamps": np.array([s.stamp_ns for s in sp], dtype=np.int64), "first": sp[0],
                         "cols": {"position": np.array([s.position for s in sp], dtype=float),
                                  "velocity": np.array([s.velocity for s in sp], dtype=float)}},
            "state": {"stamps": np.arange(N, dtype=np.int64) * p, "first": self.state_at(0),
                      "cols": {"axis_position": X[:, 0:3].copy(),
                               "load_position": np.array([plant.load_positions(x) for x in X]).reshape(N, 3),
                               "axis_velocity": X[:, 21:24].copy(), "motor_current": i_a.copy(),
                               "motor_torque": plant.kT * i_a, "electrical_power": U * i_a,
                               "energy_motoring": r.energy[:N, :, 0].copy()}},
            "command": {"stamps": np.arange(N, dtype=np.int64) * p, "first": None,
                        "cols": {"voltage": r.V[:N, :, 0].copy(), "saturated": r.saturated[:N, 0].astype(float),
                                 "drive_state": np.zeros(N)}},
            "tcp_deviation": {"stamps": np.arange(n_m, dtype=np.int64) * p * self.d_mon, "first": None,
                              "cols": {"deviation": mon[:, 2].copy(), "tolerance": np.full(n_m, self.tolerance),
                                       "breach": r.breach[:n_m, 0].astype(float)}},
        }


def gantry_setpoint_columns(samples: list[Any]) -> np.ndarray:
    """(n, 3, 3, 1) position, velocity, acceleration (second index) of axes X, Y, Z of the
    setpoint records: the loop's input."""
    flat = itertools.chain.from_iterable(s.position + s.velocity + s.acceleration for s in samples)
    return np.fromiter(flat, dtype=np.float64, count=9 * len(samples)).reshape(len(samples), 3, 3, 1)


def gantry_law(machine: Any, T: float) -> CascadeParams:
    """The three axes' control law at period T [s] from the machine's drives (columns X, Y, Z)."""
    d = [machine.drives.x, machine.drives.y, machine.drives.z]
    return CascadeParams.of([a.controller for a in d], [a.h for a in d], T, [a.R for a in d], [a.k_e for a in d],
                            [a.i_max for a in d])


def run_gantry_loop(machine: Any, N: int, samples: list[Any], progress: Callable[[int, int], None] | None = None,
                    columns: np.ndarray | None = None) -> GantryBatch:
    """N control ticks of a gantry machine (:class:`~.gantry.GantryMachine`) through the compiled
    loop, with its monitor and command delay, on the setpoint stage's ``samples`` (at least one
    per setpoint tick; ``columns`` their :func:`gantry_setpoint_columns` where the stage keeps them)."""
    rates = machine.cfg.rates
    d_sp, d_mon = rates.divider(rates.setpoint_hz), rates.divider(rates.monitor_hz)
    plant = machine.plant_model
    loop = GantryLoop(plant, machine.control_law(), rates.plant_substeps, rates.plant_step,
                      rates.command_delay_ticks, d_sp, d_mon, machine.monitor.tolerance)
    sp = gantry_setpoint_columns(samples) if columns is None else columns
    res = loop.run(sp, N, chunk=1000, progress=progress)
    return GantryBatch(machine.name, samples, res, plant, res.ticks, d_sp, d_mon, rates.control_hz,
                       machine.monitor.tolerance)
