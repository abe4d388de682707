"""The gantry's closed loop over R rows, compiled: the offline driver of the schedule.

One call runs control ticks k0 .. k1 - 1 of R closed loops in the order of
:mod:`feed_axis_sim.sim.schedule` (and of the node suite): the setpoint held from the last
setpoint tick, state k observed, per axis the rejection of a setpoint that is not finite and
the cascade (:func:`~feed_axis_sim.control.cascade.omega_ref_row`,
:func:`~feed_axis_sim.control.cascade.pi_row`, the functions each axis's
:class:`~feed_axis_sim.control.cascade.CascadeController` calls), the TCP deviation at the
monitor ticks (:func:`~feed_axis_sim.models.gantry_step.tcp_parts`, the kinematics the
monitor stage calls), the command put in its slot and command k - d applied over the period
through the plant's own compiled step (:func:`~feed_axis_sim.models.gantry_step.steps_row`),
the motoring energy of each motor integrated as the plant integrates it.

Rows share the rates and the plant; each row has its own gains (three columns of the
cascade's table, axes X, Y, Z), initial state and, optionally, setpoints. The loop is
resumable: a row that reaches a configuration bin without matrices returns
:data:`STEP_NODE_MISSING` with the bin; :class:`GantryLoop` fills it and calls again.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numba
import numpy as np

from feed_axis_sim.control.cascade import CascadeParams, omega_ref_row, pi_row
from feed_axis_sim.models.base import DivergenceError
from feed_axis_sim.models.gantry_plant import GantryPlant
from feed_axis_sim.models.gantry_step import STEP_DIVERGED, STEP_DONE, steps_row, tcp_parts
from feed_axis_sim.sim.compiled_run import run_in_chunks
from feed_axis_sim.monitor.deviation import PLAUSIBLE_M
from feed_axis_sim.typing import BoolArray, FloatArray, IntArray

__all__ = ["GantryLoop", "GantryLoopResult", "MONITOR_FIELDS", "SETPOINT_EVENT"]

#: the controller stage's event of a rejected setpoint (:class:`~.gantry.GantryControllerStage`)
SETPOINT_EVENT = "setpoint not finite: rejected, last valid position held"
#: the monitor's vector outputs per monitor tick, each (3,) along X, Y, Z
MONITOR_FIELDS = ("nominal", "actual", "deviation", "following_part", "structural_part", "peak", "rms")


@numba.njit(cache=True)
def _usable(v: float) -> bool:
    return math.isfinite(v) and abs(v) <= PLAUSIBLE_M


@numba.njit(cache=True)
def _monitor(r: int, m: int, tcp: FloatArray, tol: float, mon: FloatArray, mon_n: IntArray, mon_last: FloatArray,
             mon_has: BoolArray, counts: IntArray, out_mon: FloatArray, out_breach: BoolArray) -> None:
    """DeviationMonitor.update of row r at monitor tick m from tcp (3, 3): nominal, actual, following."""
    ok = True
    for a in range(3):
        for i in range(3):
            ok = ok and _usable(tcp[a, i])
    if ok:
        for a in range(3):
            for i in range(3):
                mon_last[a, i, r] = tcp[a, i]
        mon_has[r] = True
    else:
        counts[1, r] += 1
        if not mon_has[r]:
            act_ok = _usable(tcp[1, 0]) and _usable(tcp[1, 1]) and _usable(tcp[1, 2])
            for i in range(3):
                held = tcp[1, i] if act_ok else 0.0
                mon_last[0, i, r], mon_last[1, i, r], mon_last[2, i, r] = held, held, 0.0
            mon_has[r] = True
    mon_n[r] += 1
    breach = False
    for i in range(3):
        nom, act, fol = mon_last[0, i, r], mon_last[1, i, r], mon_last[2, i, r]
        dev = act - nom
        mon[0, i, r] = max(mon[0, i, r], abs(dev))
        mon[1, i, r] += dev * dev
        out_mon[m, 0, i, r], out_mon[m, 1, i, r], out_mon[m, 2, i, r] = nom, act, dev
        out_mon[m, 3, i, r], out_mon[m, 4, i, r] = fol, dev - fol
        out_mon[m, 5, i, r], out_mon[m, 6, i, r] = mon[0, i, r], math.sqrt(mon[1, i, r] / mon_n[r])
        breach = breach or abs(dev) > tol
    out_breach[m, r] = breach


@numba.njit(cache=True)
def _loop(k1: int, pos: IntArray, done: IntArray, info: IntArray, node: IntArray,
          P: FloatArray, T: float, delay: int, d_sp: int, d_mon: int, tol: float, SP: FloatArray,
          h: float, sub: int, c: FloatArray, index: IntArray, keys: IntArray, data: FloatArray, geo: FloatArray, A0: FloatArray, Ax: FloatArray, Az: FloatArray, h_s: FloatArray,
          X: FloatArray, integ: FloatArray, applied: FloatArray, energy: FloatArray, e_period: FloatArray,
          vbuf: FloatArray, sp_hold: FloatArray, held: FloatArray, has_held: BoolArray,
          mon: FloatArray, mon_n: IntArray, mon_last: FloatArray, mon_has: BoolArray, counts: IntArray,
          out_X: FloatArray, out_u: FloatArray, out_E: FloatArray, out_V: FloatArray, out_sat: BoolArray,
          out_fe: FloatArray, out_mon: FloatArray, out_breach: BoolArray, Vt: FloatArray, St: BoolArray) -> int:
    """Ticks pos[0] .. k1 - 1; pos[1] is the phase of tick pos[0] (0: observe and control, 1:
    the plant's steps, ``done[r]`` of ``sub`` taken). Returns STEP_DONE, STEP_NODE_MISSING
    (bin in ``node``) or STEP_DIVERGED (row in info[0], tick in info[1])."""
    n, R = X.shape[0], X.shape[1]
    xr = np.empty(n)
    g_cmd = np.empty(3)
    tcp = np.empty((3, 3))
    spR = SP.shape[3]
    nb = delay + 1
    while pos[0] < k1:
        k = pos[0]
        if pos[1] == 0:
            if k % d_sp == 0:
                j = k // d_sp
                for r in range(R):
                    cr = 0 if spR == 1 else r
                    for q in range(3):
                        for ax in range(3):
                            sp_hold[q, ax, r] = SP[j, q, ax, cr]
            for r in range(R):
                for i in range(n):
                    out_X[k, i, r] = X[i, r]
                sat = False
                for ax in range(3):
                    out_u[k, ax, r], out_E[k, ax, r] = applied[ax, r], energy[ax, r]
                    x_ref, v_ref, a_ref = sp_hold[0, ax, r], sp_hold[1, ax, r], sp_hold[2, ax, r]
                    x_meas = X[ax, r]
                    if math.isfinite(x_ref) and math.isfinite(v_ref) and math.isfinite(a_ref):
                        held[ax, r], has_held[ax, r] = x_ref, True
                    else:       # the controller stage's policy: the last valid position, v = 0
                        counts[0, r] += 1
                        x_ref = held[ax, r] if has_held[ax, r] else x_meas
                        v_ref = 0.0
                    col = 3 * r + ax
                    pi_row(P, T, integ, col, omega_ref_row(P, col, x_ref, v_ref, x_meas), X[21 + ax, r] / h_s[ax],
                           Vt, St)
                    out_V[k, ax, r], out_fe[k, ax, r] = Vt[col], x_ref - x_meas
                    sat = sat or St[col]
                out_sat[k, r] = sat
                if d_mon > 0 and k % d_mon == 0:
                    for i in range(n):
                        xr[i] = X[i, r]
                    for ax in range(3):
                        g_cmd[ax] = sp_hold[0, ax, r]
                    tcp_parts(xr, g_cmd, geo, A0, Ax, Az, tcp)
                    _monitor(r, k // d_mon, tcp, tol, mon, mon_n, mon_last, mon_has, counts, out_mon, out_breach)
                # the command's slot; the one of period k is command k - d (zero volts before)
                for ax in range(3):
                    vbuf[k % nb, ax, r] = Vt[3 * r + ax]
                    applied[ax, r] = vbuf[(k - delay) % nb, ax, r] if k >= delay else 0.0
                    e_period[ax, r] = 0.0
                done[r] = 0
            pos[1] = 1
        for r in range(R):
            if done[r] >= sub:
                continue
            # scratch of its own: arrays the compiler sees allocated it can vectorise the step over
            status = steps_row(X, r, applied, h, sub, done, e_period, c, index, keys, data, info, np.empty(n),
                               np.empty(n), np.empty(21), np.empty(21), np.empty(5), np.empty(105), np.empty(42), node)
            if status == STEP_DIVERGED:
                info[0], info[1] = r, k
            if status != STEP_DONE:
                return status
        for r in range(R):
            for ax in range(3):
                energy[ax, r] += e_period[ax, r]
        pos[0], pos[1] = k + 1, 0
    return STEP_DONE


@dataclass(frozen=True)
class GantryLoopResult:
    """R closed loops of the gantry over N control ticks (and Nm monitor ticks).

    Attributes
    ----------
    ticks : int
        Ticks run: N, or up to the one in which a row diverged (``error``); the arrays keep N rows.
    x : ndarray (N, 45, R)
        State k, before command k.
    u : ndarray (N, 3, R)
        The voltages the plant saw over period k - 1 [V].
    energy : ndarray (N, 3, R)
        Motoring energy per motor up to tick k [J] (the plant's integral of max(V i, 0)).
    energy_final : ndarray (3, R)
        Motoring energy per motor at the end of the run [J].
    V, following_error : ndarray (N, 3, R)
        Command k [V] and x_ref - x_meas [m] per axis.
    saturated : ndarray (N, R)
        Whether a limit clipped some axis's command k.
    monitor : ndarray (Nm, 7, 3, R)
        :data:`MONITOR_FIELDS` at each monitor tick [m].
    breach : ndarray (Nm, R)
        |deviation| beyond the tolerance in some direction.
    rejected, monitor_held : ndarray (R,)
        Setpoints rejected (per axis and tick); monitor updates whose inputs were not usable.
    error : DivergenceError or None
        Why the run ended before N ticks (a row left its physical envelope).
    """

    ticks: int
    x: FloatArray
    u: FloatArray
    energy: FloatArray
    energy_final: FloatArray
    V: FloatArray
    following_error: FloatArray
    saturated: BoolArray
    monitor: FloatArray
    breach: BoolArray
    rejected: IntArray
    monitor_held: IntArray
    error: DivergenceError | None = None


class GantryLoop:
    """R closed loops of one gantry (plant, rates, monitor) with a gain set per row.

    Parameters
    ----------
    plant : GantryPlant
    law : CascadeParams
        3 R columns of the control law, row r's axes X, Y, Z at columns 3 r .. 3 r + 2 (the
        period T is the control period).
    substeps, h : int, float
        Plant steps per control period and the plant step [s].
    delay : int
        d [control periods]: command k acts over period k + d.
    d_sp, d_mon : int
        Control ticks per setpoint tick and per monitor tick (d_mon 0: no monitor).
    tolerance : float
        The monitor's tunnel half-width per direction [m].
    x_init : ndarray (45,) or (45, R), optional
        Initial state (default: the plant's).
    """

    def __init__(self, plant: GantryPlant, law: CascadeParams, substeps: int, h: float, delay: int = 0,
                 d_sp: int = 1, d_mon: int = 0, tolerance: float = math.inf, x_init: FloatArray | None = None) -> None:
        if law.rows % 3:
            raise ValueError(f"the control law has {law.rows} columns, not three per row")
        self.plant, self.law, self.sub, self.h = plant, law, int(substeps), float(h)
        self.delay, self.d_sp, self.d_mon, self.tolerance = int(delay), int(d_sp), int(d_mon), float(tolerance)
        R = self.R = law.rows // 3
        x0 = plant.initial_state() if x_init is None else np.asarray(x_init, dtype=float)
        self.X = np.array(np.broadcast_to(x0.reshape(45, -1), (45, R)), dtype=np.float64, order="C")
        self.integ = np.zeros(3 * R)
        self.applied, self.energy, self.e_period = (np.zeros((3, R)) for _ in range(3))
        self.vbuf = np.zeros((self.delay + 1, 3, R))
        self.sp_hold = np.zeros((3, 3, R))
        self.held = np.zeros((3, R))
        self.has_held = np.zeros((3, R), dtype=np.bool_)
        self.mon = np.zeros((2, 3, R))
        self.mon_n = np.zeros(R, dtype=np.int64)
        self.mon_last = np.zeros((3, 3, R))
        self.mon_has = np.zeros(R, dtype=np.bool_)
        self.counts = np.zeros((2, R), dtype=np.int64)
        self.pos = np.zeros(2, dtype=np.int64)
        self.done = np.zeros(R, dtype=np.int64)
        self.Vt, self.St = np.zeros(3 * R), np.zeros(3 * R, dtype=np.bool_)

    def run(self, setpoints: FloatArray, N: int, chunk: int = 0,
            progress: Callable[[int, int], None] | None = None) -> GantryLoopResult:
        """N control ticks from the start.

        Parameters
        ----------
        setpoints : ndarray (N_sp, 3, 3, R) or (N_sp, 3, 3, 1)
            Position [m], velocity [m/s], acceleration [m/s^2] (second index) of axes X, Y, Z
            (third index) at each setpoint tick, per row or shared.
        N : int
            Control ticks.
        chunk, progress :
            ``progress(k, N)`` after every ``chunk`` ticks (0: one call).
        """
        R, plant, law, h = self.R, self.plant, self.law, self.h
        SP = np.ascontiguousarray(setpoints, dtype=np.float64)
        if SP.shape[0] * self.d_sp < N:
            raise ValueError(f"{SP.shape[0]} setpoint samples do not cover {N} control ticks")
        Nm = (N + self.d_mon - 1) // self.d_mon if self.d_mon else 0
        out_X = np.zeros((N, 45, R))
        out_u, out_E, out_V, out_fe = (np.zeros((N, 3, R)) for _ in range(4))
        out_sat = np.zeros((N, R), dtype=np.bool_)
        out_mon = np.zeros((Nm, 7, 3, R))
        out_breach = np.zeros((Nm, R), dtype=np.bool_)
        info, node = np.zeros(2, dtype=np.int64), np.zeros(5, dtype=np.int64)
        geo, A0, Ax, Az = plant.tcp_kinematics()

        def call(k1: int) -> int:
            status: int = _loop(k1, self.pos, self.done, info, node, law.table, law.T, self.delay, self.d_sp,
                                self.d_mon, self.tolerance, SP, h, self.sub, plant.step_consts(),
                                *plant.bin_table(h).arrays(), geo, A0, Ax, Az, plant.h_s, self.X, self.integ,
                                self.applied, self.energy, self.e_period, self.vbuf, self.sp_hold, self.held,
                                self.has_held, self.mon, self.mon_n, self.mon_last, self.mon_has, self.counts, out_X,
                                out_u, out_E, out_V, out_sat, out_fe, out_mon, out_breach, self.Vt, self.St)
            return status

        def diverged() -> tuple[DivergenceError, int]:
            r = int(info[0])
            msg = plant.divergence_message(self.X[:, r])
            return DivergenceError(msg if R == 1 else f"row {r}: {msg}"), int(info[1])
        N, error = run_in_chunks(N, chunk, call, lambda: plant.fill_bin(tuple(int(v) for v in node), h), diverged,
                                 progress)
        return GantryLoopResult(N, out_X, out_u, out_E, self.energy.copy(), out_V, out_fe, out_sat, out_mon,
                                out_breach, self.counts[0].copy(), self.counts[1].copy(), error)
