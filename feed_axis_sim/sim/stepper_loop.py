"""The stepper stage's closed loop over R rows, compiled: the offline driver of the schedule.

One call runs control ticks k0 .. k1 - 1 of R closed loops in the order of
:mod:`feed_axis_sim.sim.schedule` (and of the node suite): the pulse count and the ideal
position held from the last setpoint tick, state k observed (its drive signals,
:func:`~feed_axis_sim.models.stepper_stage.signals_row`), the driver's translator and output
stage (:func:`~feed_axis_sim.control.stepper_driver.excitation_direction` when the counter
moves, :func:`~feed_axis_sim.control.stepper_driver.phase_voltages`: the law the driver stage
calls), the TCP deviation at the monitor ticks
(:func:`~feed_axis_sim.monitor.deviation_row.deviation_row`), the command put in its slot and
command k - d applied over the period through the plant's own compiled step
(:func:`~feed_axis_sim.models.stepper_stage.lawson_rk4_steps`), whose motoring energy the
loop sums per period as the plant stage does.

Rows share the rates and the plant; each row has its own driver (a column of the driver
table), initial state and, optionally, setpoints. The loop is resumable: it runs up to any
tick and goes on from there with the same state arrays (:class:`StepperLoop` runs in chunks).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numba
import numpy as np

from feed_axis_sim.control.stepper_driver import (StepperDriverParams, driver_table, excitation_direction,
                                                  phase_voltages)
from feed_axis_sim.models.base import DivergenceError
from feed_axis_sim.models.stepper_stage import StepperStage, in_envelope, lawson_rk4_steps, signals_row
from feed_axis_sim.monitor.deviation_row import ROW_FIELDS, ROW_STATE, deviation_row, row_state
from feed_axis_sim.typing import FloatArray, IntArray

__all__ = ["StepperLoop", "StepperLoopResult", "MONITOR_FIELDS", "SIGNAL_FIELDS"]

#: the monitor's outputs per monitor tick, X direction (Y and Z are zero on one axis)
MONITOR_FIELDS = ROW_FIELDS
#: the drive signals of state k the loop keeps (``StepperStage.signals``' computed ones)
SIGNAL_FIELDS = ("motor_current", "motor_torque", "electrical_power")
_DONE, _DIVERGED = 0, 1


@numba.njit(cache=True)
def _loop(k1: int, pos: IntArray, info: IntArray, delay: int, d_sp: int, d_mon: int, tol: float,
          SP_n: IntArray, SP_x: FloatArray, D: FloatArray,
          n_steps: int, hs: float, E: FloatArray, E2: FloatArray, c: FloatArray,
          X: FloatArray, applied: FloatArray, energy: FloatArray, vbuf: FloatArray, hold_n: IntArray,
          hold_x: FloatArray, dir_n: IntArray, dir_c: FloatArray, M: FloatArray, W: FloatArray,
          out_X: FloatArray, out_u: FloatArray, out_E: FloatArray, out_V: FloatArray, out_S: FloatArray,
          out_mon: FloatArray) -> int:
    """Ticks pos[0] .. k1 - 1. Returns _DONE, or _DIVERGED (row in info[0], tick in info[1]:
    the state left the plant's envelope over that tick's period)."""
    R = X.shape[0]
    spR, dR = SP_n.shape[1], D.shape[1]
    keep_x = out_X.shape[0] > 0
    nb = delay + 1
    while pos[0] < k1:
        k = pos[0]
        if k % d_sp == 0:
            j = k // d_sp
            for r in range(R):
                col = 0 if spR == 1 else r
                hold_n[r], hold_x[r] = SP_n[j, col], SP_x[j, col]
        for r in range(R):
            x = X[r]
            ua, ub = applied[0, r], applied[1, r]
            if keep_x:
                for i in range(8):
                    out_X[k, i, r] = x[i]
            out_u[k, 0, r], out_u[k, 1, r], out_E[k, r] = ua, ub, energy[r]
            out_S[k, 0, r], out_S[k, 1, r], out_S[k, 2, r] = signals_row(x, ua, ub, c)
            d = 0 if dR == 1 else r
            if k == 0 or hold_n[r] != dir_n[r]:           # the translator moves with the counter
                dir_n[r] = hold_n[r]
                dir_c[0, r], dir_c[1, r] = excitation_direction(D, d, hold_n[r])
            Va, Vb = phase_voltages(D, d, dir_c[0, r], dir_c[1, r], x[0], x[1])
            out_V[k, 0, r], out_V[k, 1, r] = Va, Vb
            if d_mon > 0 and k % d_mon == 0:
                deviation_row(M, r, hold_x[r], x[6], 0.0, tol, out_mon, k // d_mon)
            # the command's slot; the one of period k is command k - d (zero volts before)
            s = k % nb
            vbuf[s, 0, r], vbuf[s, 1, r] = Va, Vb
            if k >= delay:
                s = (k - delay) % nb
                ua, ub = vbuf[s, 0, r], vbuf[s, 1, r]
            else:
                ua, ub = 0.0, 0.0
            applied[0, r], applied[1, r] = ua, ub
            energy[r] += lawson_rk4_steps(x, ua, ub, n_steps, hs, E, E2, c, W)
            if not in_envelope(x):
                info[0], info[1] = r, k
                return _DIVERGED
        pos[0] = k + 1
    return _DONE


@dataclass(frozen=True)
class StepperLoopResult:
    """R closed loops of the stepper stage over N control ticks (and Nm monitor ticks).

    Attributes
    ----------
    ticks : int
        Ticks run: N, or up to the one in which a row diverged (``error``); the arrays keep N rows.
    x : ndarray (N, 8, R) or None
        State k, before command k (None where not kept).
    u : ndarray (N, 2, R)
        The phase voltages the plant saw over period k - 1 [V] (state k's power is u . i).
    energy : ndarray (N, R)
        Motoring energy up to tick k [J] (the plant's integral of max(u . i, 0)).
    energy_final : ndarray (R,)
        Motoring energy at the end of the run [J].
    V : ndarray (N, 2, R)
        Command k: the phase voltages u_a, u_b [V].
    signals : ndarray (N, 3, R)
        :data:`SIGNAL_FIELDS` of state k: current-vector magnitude [A], T_em [N m], u . i [W].
    monitor : ndarray (Nm, 8, R)
        :data:`MONITOR_FIELDS` along X at each monitor tick [m] (breach 0 / 1).
    monitor_held : ndarray (R,)
        Monitor updates whose inputs were not usable.
    error : DivergenceError or None
        Why the run ended before N ticks (a row left its physical envelope).
    """

    ticks: int
    x: FloatArray | None
    u: FloatArray
    energy: FloatArray
    energy_final: FloatArray
    V: FloatArray
    signals: FloatArray
    monitor: FloatArray
    monitor_held: IntArray
    error: DivergenceError | None = None

    def raise_error(self) -> None:
        """Raise the divergence that ended the run early, if one did."""
        if self.error is not None:
            raise self.error


def _columns(a: FloatArray | IntArray, dtype: type) -> np.ndarray[Any, Any]:
    """Setpoint columns as (N_sp, R) or (N_sp, 1), C order."""
    out: np.ndarray[Any, Any] = np.ascontiguousarray(a, dtype=dtype)
    return out.reshape(out.shape[0], -1)


class StepperLoop:
    """R closed loops of one stepper stage (plant, rates, monitor) with a driver per row.

    Parameters
    ----------
    plant : StepperStage
    drivers : StepperDriverParams or sequence of them
        One driver for every row, or one per row.
    substeps, h : int, float
        Plant steps per control period and the plant step [s] (the plant sub-steps each to h_max).
    delay : int
        d [control periods]: command k acts over period k + d.
    d_sp, d_mon : int
        Control ticks per setpoint tick and per monitor tick (d_mon 0: no monitor).
    tolerance : float
        The monitor's tunnel half-width [m].
    x_init : ndarray (8,) or (8, R), optional
        Initial state (default: the plant's).
    rows : int, optional
        R (default: the number of drivers, or of the columns of ``x_init``).
    """

    def __init__(self, plant: StepperStage, drivers: StepperDriverParams | Sequence[StepperDriverParams],
                 substeps: int, h: float, delay: int = 0, d_sp: int = 1, d_mon: int = 0,
                 tolerance: float = math.inf, x_init: FloatArray | None = None, rows: int | None = None) -> None:
        self.plant, self.sub, self.h = plant, int(substeps), float(h)
        self.delay, self.d_sp, self.d_mon, self.tolerance = int(delay), int(d_sp), int(d_mon), float(tolerance)
        self.D = driver_table(drivers)
        x0 = (plant.initial_state() if x_init is None else np.asarray(x_init, dtype=float)).reshape(8, -1)
        R = self.R = int(rows) if rows is not None else max(self.D.shape[1], x0.shape[1])
        if self.D.shape[1] not in (1, R) or x0.shape[1] not in (1, R):
            raise ValueError(f"{self.D.shape[1]} drivers and {x0.shape[1]} initial states for {R} rows")
        self.X = np.array(np.broadcast_to(x0, (8, R)).T, dtype=np.float64, order="C")
        self.applied = np.zeros((2, R))
        self.energy = np.zeros(R)
        self.vbuf = np.zeros((self.delay + 1, 2, R))
        self.hold_n = np.zeros(R, dtype=np.int64)
        self.hold_x = np.zeros(R)
        self.dir_n, self.dir_c = np.zeros(R, dtype=np.int64), np.zeros((2, R))
        self.M = row_state(R)
        self.W = np.empty((8, 8))
        self.pos = np.zeros(1, dtype=np.int64)

    def run(self, counts: IntArray, ideal: FloatArray | None, N: int, keep_states: bool = True, chunk: int = 0,
            progress: Callable[[int, int], None] | None = None) -> StepperLoopResult:
        """N control ticks from the start.

        Parameters
        ----------
        counts : ndarray (N_sp,), (N_sp, 1) or (N_sp, R) of int
            The signed pulse count of each setpoint tick, per row or shared.
        ideal : ndarray of the shape of ``counts``, or None
            The ideal table position of each setpoint tick [m] (the monitor's nominal; None: zeros).
        N : int
            Control ticks.
        keep_states : bool
            Keep state k of every tick.
        chunk, progress :
            ``progress(k, N)`` after every ``chunk`` ticks (0: one call).
        """
        R = self.R
        SP_n = _columns(counts, np.int64)
        SP_x = _columns(np.zeros(SP_n.shape) if ideal is None else ideal, np.float64)
        if SP_n.shape[0] * self.d_sp < N:
            raise ValueError(f"{SP_n.shape[0]} setpoint samples do not cover {N} control ticks")
        if SP_n.shape[1] not in (1, R) or SP_x.shape != SP_n.shape:
            raise ValueError(f"setpoints of shape {SP_n.shape} / {SP_x.shape} for {R} rows")
        Nm = (N + self.d_mon - 1) // self.d_mon if self.d_mon else 0
        out_X = np.zeros((N if keep_states else 0, 8, R))
        out_u, out_V = np.zeros((N, 2, R)), np.zeros((N, 2, R))
        out_E, out_S = np.zeros((N, R)), np.zeros((N, 3, R))
        out_mon = np.zeros((Nm, len(MONITOR_FIELDS), R))
        k_int, hs, E, E2, c = self.plant.step_arrays(self.h)
        info = np.zeros(2, dtype=np.int64)
        error: DivergenceError | None = None
        step = chunk if chunk > 0 else N
        k1 = 0
        while k1 < N:
            k1 = min(N, k1 + step)
            status = _loop(k1, self.pos, info, self.delay, self.d_sp, self.d_mon, self.tolerance, SP_n, SP_x,
                           self.D, self.sub * k_int, hs, E, E2, c, self.X, self.applied, self.energy, self.vbuf,
                           self.hold_n, self.hold_x, self.dir_n, self.dir_c, self.M, self.W, out_X, out_u, out_E,
                           out_V, out_S, out_mon)
            if status == _DIVERGED:
                r = int(info[0])
                error = self.plant.divergence_error(self.X[r].copy(), self.applied[:, r].copy(), self.h)
                k1 = N = int(info[1]) + 1        # the ticks up to the diverging one are the run's
                break
            if progress is not None:
                progress(k1, N)
        held = self.M[ROW_STATE.index("held")].astype(np.int64)
        return StepperLoopResult(N, out_X if keep_states else None, out_u, out_E, self.energy.copy(), out_V, out_S,
                                 out_mon, held, error)
