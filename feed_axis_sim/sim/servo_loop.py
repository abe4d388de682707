"""The servo axis's closed loop over R rows, compiled: the offline driver of the schedule.

One call runs control ticks k0 .. k1 - 1 of R closed loops in the order of
:mod:`feed_axis_sim.sim.schedule` (and of the node suite): the setpoint held from the last
setpoint tick, state k observed, the setpoint guard and contour monitoring, the cascade
(:func:`~feed_axis_sim.control.cascade.omega_ref_row`, :func:`~feed_axis_sim.control.cascade.pi_row`,
the functions the controller node calls), the TCP deviation at the monitor ticks, the
command put in its slot and command k - d applied over the period through the plant's own
compiled step (:func:`~feed_axis_sim.models.ballscrew_axis.etd2_step`), the motoring energy
integrated as the plant integrates it (trapezoidal at the plant step, per period).

Rows share the rates and the plant; each row has its own gains (a column of the cascade's
table), initial state and, optionally, setpoints. The loop is resumable: a row whose nut
reaches a grid node without matrices returns :data:`STEP_NODE_MISSING` with the node; the
caller fills it and calls again with the same state arrays (:class:`ServoLoop` does).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numba
import numpy as np

from feed_axis_sim.control.cascade import CascadeParams, omega_ref_row, pi_row
from feed_axis_sim.control.guard import DRIVE_BRAKING, DRIVE_FOLLOWING, DRIVE_HALTED, LimitsParams
from feed_axis_sim.models.ballscrew_axis import BallScrewAxis
from feed_axis_sim.models.ballscrew_step import STEP_DIVERGED, STEP_DONE, steps_row
from feed_axis_sim.models.base import DivergenceError
from feed_axis_sim.sim.compiled_run import run_in_chunks
from feed_axis_sim.monitor.deviation_row import ROW_FIELDS, ROW_STATE, deviation_row, row_state
from feed_axis_sim.typing import BoolArray, FloatArray, IntArray

__all__ = ["ServoLoop", "ServoLoopResult", "GUARD_EVENTS", "MONITOR_FIELDS"]

#: the guard's events by code - 1 (the texts of :class:`~feed_axis_sim.control.guard.SetpointGuard`)
GUARD_EVENTS = ("setpoint not finite: rejected, last valid position held",
                "setpoint outside the travel: clamped to the limit",
                "setpoint speed beyond the axis speed: clamped to v_max",
                "setpoint step beyond the axis speed: ramped at v_max")
#: the monitor's outputs per monitor tick, X direction (Y and Z are zero on one axis)
MONITOR_FIELDS = ROW_FIELDS


@numba.njit(cache=True)
def _loop(k1: int, pos: IntArray, done: IntArray, info: IntArray,
          P: FloatArray, T: float, delay: int, d_sp: int, d_mon: int, h_screw: float, encoder: bool,
          guarded: bool, lim: FloatArray, tol: float,
          SP: FloatArray,
          h: float, sub: int, grid: float, lo: int, filled: BoolArray, Phi: FloatArray, g_u: FloatArray,
          G1: FloatArray, G2: FloatArray, kn: FloatArray, consts: FloatArray, tab_w: FloatArray, tab_T: FloatArray,
          speed_limit: float,
          X: FloatArray, integ: FloatArray, applied: FloatArray, energy: FloatArray, e_period: FloatArray,
          vbuf: FloatArray, sp_hold: FloatArray, g_last: FloatArray, fe_state: IntArray, fe_xv: FloatArray,
          M: FloatArray, counts: IntArray,
          out_X: FloatArray, out_u: FloatArray, out_E: FloatArray, out_V: FloatArray, out_sat: BoolArray,
          out_state: IntArray, out_fe: FloatArray, out_mon: FloatArray, fine: FloatArray,
          Vt: FloatArray, St: BoolArray) -> int:
    """Ticks pos[0] .. k1 - 1; pos[1] is the phase of tick pos[0] (0: observe and control, 1:
    the plant's steps, ``done[r]`` of ``sub`` taken). Returns STEP_DONE, STEP_NODE_MISSING
    (node in info[0]) or STEP_DIVERGED (row in info[0], tick in info[1])."""
    n, R = X.shape[0], X.shape[1]
    x = np.empty(n)
    a = np.empty(n)
    n0 = np.empty(4)
    n1 = np.empty(4)
    spR = SP.shape[2]
    keep_x = out_X.shape[0] > 0
    trace = np.array([5, 12]) if fine.shape[0] > 0 else np.zeros(0, dtype=np.int64)      # slide, current
    t_min, t_max, v_max, fe_lim, over, dec = lim[0], lim[1], lim[2], lim[3], lim[4], lim[5]
    nb = delay + 1
    while pos[0] < k1:
        k = pos[0]
        if pos[1] == 0:
            if k % d_sp == 0:
                j = k // d_sp
                for r in range(R):
                    c = 0 if spR == 1 else r
                    sp_hold[0, r], sp_hold[1, r], sp_hold[2, r] = SP[j, 0, c], SP[j, 1, c], SP[j, 2, c]
            for r in range(R):
                x_meas = h_screw * X[0, r] if encoder else X[5, r]
                omega = X[6, r]
                if keep_x:
                    for i in range(n):
                        out_X[k, i, r] = X[i, r]
                out_u[k, r], out_E[k, r] = applied[r], energy[r]
                sx, sv, sa = sp_hold[0, r], sp_hold[1, r], sp_hold[2, r]
                if guarded:
                    # SetpointGuard.filter, one tick after the last
                    event = 0
                    if not (math.isfinite(sx) and math.isfinite(sv) and math.isfinite(sa)):
                        event = 1
                        sx, sv, sa = g_last[r], 0.0, 0.0
                    elif sx < t_min or sx > t_max:
                        event = 2
                        sx, sv, sa = min(max(sx, t_min), t_max), 0.0, 0.0
                    elif abs(sv) > v_max:
                        event = 3
                        sv = math.copysign(v_max, sv)
                    step = sx - g_last[r]
                    max_step = v_max * T
                    if abs(step) > max_step * (1.0 + 1e-9):
                        if event == 0:
                            event = 4
                        sx = g_last[r] + math.copysign(max_step, step)
                        sv, sa = math.copysign(v_max, step), 0.0
                    if event:
                        counts[event - 1, r] += 1
                    g_last[r] = sx
                    # FollowingErrorMonitor.check, then its braking ramp after an alarm
                    if fe_state[r] == DRIVE_FOLLOWING:
                        fe = sx - x_meas
                        alarm = 0
                        if abs(fe) > fe_lim:
                            alarm = 1
                        elif x_meas < t_min - over or x_meas > t_max + over:
                            alarm = 2
                        if alarm:
                            fe_state[r] = DRIVE_BRAKING
                            fe_xv[0, r], fe_xv[1, r] = x_meas, h_screw * omega
                            counts[4, r], counts[5, r] = alarm, k
                    if fe_state[r] != DRIVE_FOLLOWING:
                        d = dec * T
                        if abs(fe_xv[1, r]) <= d:
                            fe_xv[1, r] = 0.0
                            fe_state[r] = DRIVE_HALTED
                            sx, sv = fe_xv[0, r], 0.0
                        else:
                            acc = -math.copysign(dec, fe_xv[1, r])
                            fe_xv[1, r] += acc * T
                            fe_xv[0, r] += fe_xv[1, r] * T
                            sx, sv = fe_xv[0, r], fe_xv[1, r]
                pi_row(P, T, integ, r, omega_ref_row(P, r, sx, sv, x_meas), omega, Vt, St)
                out_V[k, r], out_sat[k, r], out_state[k, r] = Vt[r], St[r], fe_state[r]
                out_fe[k, r] = sx - x_meas
                if d_mon > 0 and k % d_mon == 0:
                    # DeviationMonitor.update: the slide against the setpoint, the encoder's part
                    nom = sp_hold[0, r]
                    deviation_row(M, r, nom, X[5, r], h_screw * X[0, r] - nom, tol, out_mon, k // d_mon)
                # the command's slot; the one of period k is command k - d (zero volts before)
                vbuf[k % nb, r] = Vt[r]
                applied[r] = vbuf[(k - delay) % nb, r] if k >= delay else 0.0
                done[r] = 0
                e_period[r] = 0.0
            pos[1] = 1
        for r in range(R):
            if done[r] >= sub:
                continue
            status = steps_row(X, r, applied[r], h, sub, done, e_period, grid, lo, filled, Phi, g_u, G1, G2, kn,
                               consts, tab_w, tab_T, speed_limit, fine, k * sub + 1, trace, info, x, a, n0, n1)
            if status == STEP_DIVERGED:
                info[0], info[1] = r, k
            if status != STEP_DONE:
                return status
        for r in range(R):
            energy[r] += e_period[r]
        pos[0], pos[1] = k + 1, 0
    return STEP_DONE


@dataclass(frozen=True)
class ServoLoopResult:
    """R closed loops of the servo axis over N control ticks (and Nm monitor ticks).

    Attributes
    ----------
    ticks : int
        Ticks run: N, or up to the one in which a row diverged (``error``); the arrays keep N rows.
    x : ndarray (N, 13, R) or None
        State k, before command k (None where not kept).
    u : ndarray (N, R)
        The voltage the plant saw over period k - 1 [V] (state k's ``electrical_power`` is u i).
    energy : ndarray (N, R)
        Motoring energy up to tick k [J] (the plant's integral of max(V i, 0)).
    energy_final : ndarray (R,)
        Motoring energy at the end of the run [J].
    V, saturated, drive_state, following_error : ndarray (N, R)
        Command k [V], clipped, the drive state (following, braking, halted), x_ref - x_meas [m].
    monitor : ndarray (Nm, 8, R)
        :data:`MONITOR_FIELDS` along X at each monitor tick [m] (breach 0 / 1).
    fine : ndarray (N * substeps + 1, 2, R) or None
        Slide x3 [m] and armature current [A] at every plant step from t = 0.
    guard_events : ndarray (4, R)
        How often each of :data:`GUARD_EVENTS` acted.
    alarm : ndarray (2, R)
        The contour alarm's kind (0 none, 1 following error, 2 software limit switch) and tick.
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
    saturated: BoolArray
    drive_state: IntArray
    following_error: FloatArray
    monitor: FloatArray
    fine: FloatArray | None
    guard_events: IntArray
    alarm: IntArray
    monitor_held: IntArray
    error: DivergenceError | None = None

    def raise_error(self) -> None:
        """Raise the divergence that ended the run early, if one did."""
        if self.error is not None:
            raise self.error


class ServoLoop:
    """R closed loops of one servo axis (plant, rates, limits, monitor) with a gain set per row.

    Parameters
    ----------
    plant : BallScrewAxis
    law : CascadeParams
        R rows of the control law (the period T is the control period).
    substeps, h : int, float
        Plant steps per control period and the plant step [s].
    delay : int
        d [control periods]: command k acts over period k + d.
    d_sp, d_mon : int
        Control ticks per setpoint tick and per monitor tick (d_mon 0: no monitor).
    limits : LimitsParams or None
        The setpoint guard and contour monitoring; None: the paper's loop without them.
    tolerance : float
        The monitor's tunnel half-width [m].
    x_init : ndarray (13,) or (13, R), optional
        Initial state (default: the plant's).
    x_last : float
        The guard's starting position [m] (the slide's initial position).
    """

    def __init__(self, plant: BallScrewAxis, law: CascadeParams, substeps: int, h: float, delay: int = 0,
                 d_sp: int = 1, d_mon: int = 0, limits: LimitsParams | None = None, tolerance: float = math.inf,
                 x_init: FloatArray | None = None, x_last: float = 0.0) -> None:
        self.plant, self.law, self.sub, self.h = plant, law, int(substeps), float(h)
        self.delay, self.d_sp, self.d_mon = int(delay), int(d_sp), int(d_mon)
        self.limits, self.tolerance = limits, float(tolerance)
        R = self.R = law.rows
        x0 = plant.initial_state() if x_init is None else np.asarray(x_init, dtype=float)
        self.X = np.array(np.broadcast_to(x0.reshape(13, -1), (13, R)), dtype=np.float64, order="C")
        self.integ, self.applied, self.energy, self.e_period = (np.zeros(R) for _ in range(4))
        self.vbuf = np.zeros((self.delay + 1, R))
        self.sp_hold = np.zeros((3, R))
        lo = limits.travel_min if limits is not None else -math.inf
        hi = limits.travel_max if limits is not None else math.inf
        self.g_last = np.full(R, min(max(x_last, lo), hi))
        self.fe_state = np.zeros(R, dtype=np.int64)
        self.fe_xv = np.zeros((2, R))
        self.M = row_state(R)
        self.counts = np.zeros((6, R), dtype=np.int64)
        self.lim = (np.zeros(6) if limits is None else
                    np.array([limits.travel_min, limits.travel_max, limits.v_max, limits.following_error_limit,
                              limits.overtravel, limits.brake_deceleration]))
        self.pos = np.zeros(2, dtype=np.int64)
        self.done = np.zeros(R, dtype=np.int64)
        self.Vt, self.St = np.zeros(R), np.zeros(R, dtype=np.bool_)

    def run(self, setpoints: FloatArray, N: int, keep_states: bool = True, keep_fine: bool = False,
            chunk: int = 0, progress: Callable[[int, int], None] | None = None) -> ServoLoopResult:
        """N control ticks from the start.

        Parameters
        ----------
        setpoints : ndarray (N_sp, 3, R) or (N_sp, 3, 1)
            Position [m], velocity [m/s], acceleration [m/s^2] of each setpoint tick, per row or shared.
        N : int
            Control ticks.
        keep_states, keep_fine : bool
            Keep state k of every tick; keep slide and current at every plant step.
        chunk, progress :
            ``progress(k, N)`` after every ``chunk`` ticks (0: one call).
        """
        R, sub = self.R, self.sub
        SP = np.ascontiguousarray(setpoints, dtype=np.float64)
        if SP.shape[0] * self.d_sp < N:
            raise ValueError(f"{SP.shape[0]} setpoint samples do not cover {N} control ticks")
        Nm = (N + self.d_mon - 1) // self.d_mon if self.d_mon else 0
        out_X = np.zeros((N if keep_states else 0, 13, R))
        out_u, out_E, out_V, out_fe = (np.zeros((N, R)) for _ in range(4))
        out_sat = np.zeros((N, R), dtype=np.bool_)
        out_state = np.zeros((N, R), dtype=np.int64)
        out_mon = np.zeros((Nm, 8, R))
        fine = np.zeros((N * sub + 1 if keep_fine else 0, 2, R))
        if keep_fine:
            fine[0, 0], fine[0, 1] = self.X[5], self.X[12]
        info = np.zeros(2, dtype=np.int64)
        law, h, plant = self.law, self.h, self.plant

        def call(k1: int) -> int:
            t = plant.step_tables(h)
            status: int = _loop(k1, self.pos, self.done, info, law.table, law.T, self.delay,
                                self.d_sp, self.d_mon, plant.h_screw, plant.p.position_feedback !=
                                "linear_scale", self.limits is not None, self.lim, self.tolerance, SP,
                                h, sub, t.grid, t.lo, t.filled, t.Phi, t.g_u, t.G1, t.G2, t.kn,
                                t.consts, t.tab_w, t.tab_T, t.speed_limit, self.X, self.integ,
                                self.applied, self.energy, self.e_period, self.vbuf, self.sp_hold,
                                self.g_last, self.fe_state, self.fe_xv, self.M, self.counts, out_X,
                                out_u, out_E, out_V, out_sat, out_state, out_fe, out_mon, fine, self.Vt,
                                self.St)
            return status

        def fill() -> None:
            plant.discretisation(int(info[0]), h)

        def diverged() -> tuple[DivergenceError, int]:
            r = int(info[0])
            return DivergenceError(
                f"servo axis{f' (row {r})' if R > 1 else ''} diverged at motor speed {self.X[6, r]:.3g} "
                f"rad/s, current {self.X[12, r]:.3g} A: lower the velocity-loop gains (k_p, k_i) or kv, "
                "or shorten the plant step"), int(info[1])
        N, error = run_in_chunks(N, chunk, call, fill, diverged, progress)
        return ServoLoopResult(N, out_X if keep_states else None, out_u, out_E, self.energy.copy(), out_V, out_sat,
                               out_state, out_fe, out_mon, fine if keep_fine else None, self.counts[:4].copy(),
                               self.counts[4:6].copy(), self.M[ROW_STATE.index("held")].astype(np.int64), error)
