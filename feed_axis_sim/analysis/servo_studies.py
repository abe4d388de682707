"""Studies of the ball-screw servo axis of seed paper 000 (Sections 6-7, Figs. 7, 9-11, Table 1).

Each study is a function ``(cfg, plot_dir) -> dict`` (a JSON-able dict) in :data:`STUDIES`;
``feed-axis-sim study NAME config/servo_axis.yaml [--json] [--plot DIR]`` dispatches to it.
Computing and plotting are separate (``plot_*`` functions, matplotlib Agg).

* ``servo-modal``: undamped natural frequencies and mode shapes of eq. (20), the first
  modal deformations of the five springs (Fig. 9).
* ``servo-support-stiffness``: f1 as k0A goes from 0.5 to 1.5 x nominal (Fig. 10), and the
  same sweep for every other lumped spring and every stiffness parameter of the file.
* ``servo-frf``: the position-loop reference frequency response as the CNC's measuring
  routine takes it (Fig. 7): a PRBS position-setpoint excitation of ±0.01 mm around
  mid-stroke on the closed-loop axis (full nonlinear plant, same cascade controller), H1
  estimate with Welch averaging and coherence, over the analytic FRF of the sampled-data
  loop linearised at mid-stroke without friction.
* ``servo-kv-sweep``: static error, response time τ and motoring energy on the reference
  cycle for the 20 kv of Table 1, the cost C(kv) of eq. (22) and the optimal kv; Table 1
  itself with its C recomputed by the same function.

The kv sweep and the FRF run many closed loops at once: :func:`run_closed_loop_many` runs R
rows through the batch's compiled closed loop (:class:`feed_axis_sim.sim.servo_loop.ServoLoop`,
the cascade's and the plant's row kernels), without the guard and the transport delay.
"""
from __future__ import annotations

import dataclasses

import math
import os
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import numpy.typing as npt
import scipy.linalg
import scipy.signal

from feed_axis_sim.analysis.frf import WelchH1
from feed_axis_sim.analysis.servo_modal import (STIFFNESS_PARAMETERS, modal_analysis,
                                                stiffness_sensitivity)
from feed_axis_sim.control.cascade import CascadeParams
from feed_axis_sim.models.ballscrew_axis import (DOF_NAMES, SPRING_NAMES, BallScrewAxis, BallScrewAxisParams,
                                                 stiffness_matrix)
from feed_axis_sim.params import KV_PER_MIN_TO_PER_S, ParameterError, RunConfig
from feed_axis_sim.sim.machines import build_machine
from feed_axis_sim.sim.servo_axis import ServoAxisMachine
from feed_axis_sim.sim.servo_loop import ServoLoop
from feed_axis_sim.typing import FloatArray

__all__ = [
    "STUDIES", "TABLE1", "TABLE1_KV_PER_MIN", "LUMPED_SPRINGS", "cost_function",
    "ClosedLoopRun", "run_closed_loop_many", "cycle_setpoints", "analytic_closed_loop_frf",
    "loop_spectral_radius",
    "study_modal", "study_support_stiffness", "study_frf", "study_kv_sweep",
    "kv_sweep", "lumped_spring_sweep",
    "plot_modal", "plot_support_stiffness", "plot_frf", "plot_kv_sweep",
]

#: Table 1 of the paper: kv [1/min], error [µm], τ [s], energy [kJ/cycle], C [-] (as printed)
TABLE1: tuple[tuple[float, float, float, float, float], ...] = (
    (625, 758, 1.548, 2.948, -0.852),
    (925, 479, 1.434, 3.508, -1.127),
    (1225, 337, 1.386, 3.850, -1.272),
    (1525, 246, 1.363, 4.068, -1.366),
    (1825, 173, 1.351, 4.211, -1.448),
    (2125, 102, 1.343, 4.309, -1.531),
    (2425, 41, 1.338, 4.378, -1.604),
    (2500, 28, 1.334, 4.427, -1.620),
    (2725, 5, 1.334, 4.427, -1.648),
    (3025, 36, 1.331, 4.462, -1.603),
    (3325, 55, 1.329, 4.488, -1.577),
    (3625, 64, 1.327, 4.507, -1.563),
    (3925, 65, 1.325, 4.521, -1.561),
    (4225, 59, 1.324, 4.531, -1.569),
    (4525, 51, 1.323, 4.540, -1.579),
    (4825, 44, 1.322, 4.545, -1.588),
    (5125, 38, 1.321, 4.550, -1.595),
    (5425, 33, 1.320, 4.553, -1.602),
    (5725, 29, 1.319, 4.556, -1.608),
    (6025, 25, 1.319, 4.558, -1.613),
)
TABLE1_KV_PER_MIN: tuple[float, ...] = tuple(r[0] for r in TABLE1)

#: a column of a results table: a sequence or an array of floats
Column = Sequence[float] | np.ndarray

#: the five lumped springs of eqs. (3), (5), (9), (12), (14) (Fig. 9 order)
LUMPED_SPRINGS = ("k12T", "k23T", "k0A", "k12A", "k23A")

#: position-setpoint amplitude of the CNC's measuring routine, paper Section 6 (0.01 mm)
FRF_AMPLITUDE_M = 1.0e-5


# --- eq. (22) --------------------------------------------------------------------------------

def cost_function(err: Column, ener: Column, tau: Column) -> FloatArray:
    """Cost C(kv) of eq. (22) over one table of results.

    C = err / err_max - ener_min / ener - τ_min / τ, with the extremes taken over the
    table's own columns (so C lies in [-2, 1]).

    Parameters
    ----------
    err : sequence of float
        Static position error per kv (any unit, > 0 somewhere).
    ener : sequence of float
        Energy per cycle per kv (any unit, > 0).
    tau : sequence of float
        Response time per kv [s] (> 0).

    Returns
    -------
    ndarray
        C per row [-].
    """
    e, E, t = (np.asarray(v, dtype=float) for v in (err, ener, tau))
    c: FloatArray = e / e.max() - E.min() / E - t.min() / t
    return c


# --- R closed loops (the batch schedule's order, the one plant and controller) ---------------------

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
    gen = machine.setpoint_stage()
    samples = [gen.sample(j) for j in range((N + d_sp - 1) // d_sp)]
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


def _servo_machine(cfg: RunConfig) -> ServoAxisMachine:
    """The machine of a servo-* study: the paper's loop has no transport delay, so the studies
    run with d = 0 whatever ``rates.command_delay_ticks`` says (their R-row loop applies command
    k over period k)."""
    if cfg.machine != "servo_axis":
        raise ParameterError("machine", f"the servo-* studies are for a servo_axis file, this one is {cfg.machine}")
    machine = build_machine(dataclasses.replace(cfg, rates=dataclasses.replace(cfg.rates, command_delay_ticks=0)))
    assert isinstance(machine, ServoAxisMachine)        # the registry's servo_axis
    return machine


# --- servo-modal ----------------------------------------------------------------------------------

def study_modal(cfg: RunConfig, plot_dir: str | None = None) -> dict[str, Any]:
    """Eq. (20) with the nut at mid-stroke: frequencies, first mode shape, Fig. 9 deformations.

    Returns
    -------
    dict
        ``x2_m``, ``frequencies_hz`` (rigid-body mode excluded), ``first_hz``,
        ``modal_deformation`` {d12T, d23T, d0A, d12A, d23A} (largest = 1, torsional springs
        expressed at the slide as h Δθ), ``mode_shape`` {DOF: amplitude} of the first mode
        (rotations as h θ [m-equivalent], largest = 1).
    """
    machine = _servo_machine(cfg)
    p = machine.params.plant
    res = modal_analysis(p)
    phi = res.mode_shapes[:, 0] * np.array([p.h, p.h, p.h, 1.0, 1.0, 1.0])
    phi = phi / phi[np.argmax(np.abs(phi))]
    out = {
        "x2_m": res.x2,
        "frequencies_hz": list(res.frequencies_hz),
        "first_hz": res.first_hz,
        "modal_deformation": dict(res.modal_deformation),
        "mode_shape": {n: float(v) for n, v in zip(DOF_NAMES, phi)},
    }
    if plot_dir:
        out["plots"] = [plot_modal(out, os.path.join(plot_dir, "servo_modal.png"))]
    return out


# --- servo-support-stiffness ----------------------------------------------------------------------

def lumped_spring_sweep(params: BallScrewAxisParams, scales: np.ndarray, x2: float | None = None
                        ) -> list[dict[str, Any]]:
    """f1 [Hz] as each lumped spring of eq. (18) alone is scaled (Fig. 10 for k0A).

    The paper varies k0A itself (the series spring of eq. 9), not one of its parts; the
    lumped springs are scaled in K directly at the nut position ``x2`` (default mid-stroke).
    """
    plant = BallScrewAxis(params)
    x2 = plant.x2_mid if x2 is None else x2
    k_nom = params.stiffnesses(x2)
    rows = []
    for name in LUMPED_SPRINGS:
        for s in scales:
            k = dict(k_nom)
            k[name] = k_nom[name] * float(s)
            w2 = scipy.linalg.eigh(stiffness_matrix(k, params.h), np.diag(plant.M), eigvals_only=True)
            rows.append({"parameter": name, "scale": float(s), "value": k[name],
                         "first_hz": float(math.sqrt(max(w2[1], 0.0)) / (2 * math.pi))})
    return rows


def study_support_stiffness(cfg: RunConfig, plot_dir: str | None = None) -> dict[str, Any]:
    """Fig. 10: f1 vs k0A over 0.5-1.5 x nominal, and the same sweep for the other stiffnesses.

    Returns
    -------
    dict
        ``rows`` [{parameter, scale, first_hz}]: the five lumped springs (``k0A`` ... as in
        eq. 18) and each stiffness parameter of the file (``screw.k_S_A`` ...; a parameter
        enters its lumped spring in series, eqs. 3, 5, 9); ``nominal`` {name: value [N/m or
        N m/rad or Pa]}; ``span_hz`` {name: f1(1.5) - f1(0.5)}; ``most_sensitive_spring``,
        ``most_sensitive_parameter``.
    """
    machine = _servo_machine(cfg)
    p = machine.params.plant
    scales = np.linspace(0.5, 1.5, 11)
    lumped = lumped_spring_sweep(p, scales)
    params_rows = stiffness_sensitivity(p, scales, STIFFNESS_PARAMETERS)
    rows = [{"parameter": r["parameter"], "scale": r["scale"], "first_hz": r["first_hz"]}
            for r in lumped + params_rows]
    span: dict[str, float] = {}
    for name in LUMPED_SPRINGS + STIFFNESS_PARAMETERS:
        f = [r["first_hz"] for r in rows if r["parameter"] == name]
        span[name] = f[-1] - f[0]
    nominal = dict(p.stiffnesses(0.5 * p.screw.stroke))
    for name in STIFFNESS_PARAMETERS:
        group, field = name.split(".")
        nominal[name] = getattr(getattr(p, group), field)
    out = {
        "x2_m": 0.5 * p.screw.stroke,
        "rows": rows,
        "nominal": nominal,
        "span_hz": span,
        "most_sensitive_spring": max(LUMPED_SPRINGS, key=lambda n: span[n]),
        "most_sensitive_parameter": max(STIFFNESS_PARAMETERS, key=lambda n: span[n]),
    }
    if plot_dir:
        out["plots"] = [plot_support_stiffness(out, os.path.join(plot_dir, "servo_support_stiffness.png"))]
    return out


# --- servo-frf ------------------------------------------------------------------------------------

def _loop_matrices(machine: ServoAxisMachine, x2: float) -> tuple[np.ndarray, ...]:
    """Φ_T, Γ_T of the frictionless plant over one control period (V held), at the grid node of x2.

    Built from the plant's own step matrices: Φ_T = Φ_h^n, Γ_T = Σ Φ_h^s g_u.
    """
    plant = machine.plant_model
    rates = machine.cfg.rates
    node = int(round(x2 / plant.grid_step))
    Phi_h, g_u, *_ = plant.discretisation(node, rates.plant_step)
    Phi, Gam = np.eye(13), np.zeros(13)
    for _ in range(rates.plant_substeps):
        Gam = Phi_h @ Gam + g_u
        Phi = Phi_h @ Phi
    return Phi, Gam


def _error_loop(machine: ServoAxisMachine, x2: float, kv: float) -> tuple[np.ndarray, ...]:
    """Φ_T, Γ_T at ``x2`` and the rows of the position feedback and of the velocity error:
    y = c_y·x (h θ1, or x3 with a linear scale) and e = a_x·x + (kv/h) r + (k_FF/h) v."""
    plant = machine.plant_model
    hs = plant.h_screw
    Phi, Gam = _loop_matrices(machine, x2)
    c_y = np.zeros(13)
    if plant.p.position_feedback == "linear_scale":
        c_y[5] = 1.0
    else:
        c_y[0] = hs
    c_w = np.zeros(13)
    c_w[6] = 1.0
    return Phi, Gam, c_y, -(kv / hs) * c_y - c_w


def analytic_closed_loop_frf(machine: ServoAxisMachine, freq_hz: np.ndarray, x2: float | None = None,
                             kv_per_min: float | None = None, velocity: str = "difference"
                             ) -> dict[str, np.ndarray]:
    """FRF of the sampled-data closed loop, linearised at ``x2`` without friction.

    Plant: ZOH over the control period T of the linear part (electrics, M, B = bK, K at the
    grid node), exact. Controller: :class:`CascadeController` unsaturated,
    V_k = k_p e_k + k_i I_k, I_k+1 = I_k + T e_k, e_k = (kv (r_k - y_k) + k_FF v_k) / h - ω1_k.
    The velocity setpoint is the backward difference v_k = (r_k - r_k-1) / T
    (``velocity="difference"``, the PRBS excitation) or the exact derivative jω r
    (``"derivative"``). Evaluated at z = exp(jωT).

    Returns
    -------
    dict
        ``measured`` (r -> position feedback, h θ1 or x3 per ``position_feedback``),
        ``slide`` (r -> x3), complex arrays over ``freq_hz``.
    """
    plant = machine.plant_model
    x2 = plant.x2_mid if x2 is None else x2
    g = machine.params.controller
    T = machine.cfg.rates.control_period
    kv = (g.kv_per_min if kv_per_min is None else kv_per_min) * KV_PER_MIN_TO_PER_S
    hs = plant.h_screw
    Phi, Gam, c_y, a_x = _error_loop(machine, x2, kv)
    n = 14
    A = np.zeros((n, n))
    A[:13, :13] = Phi + g.k_p * np.outer(Gam, a_x)
    A[:13, 13] = g.k_i * Gam
    A[13, :13] = T * a_x
    A[13, 13] = 1.0
    b_e = np.zeros(n)          # how e enters the augmented state
    b_e[:13] = g.k_p * Gam
    b_e[13] = T
    z = np.exp(1j * 2 * np.pi * np.asarray(freq_hz) * T)
    v_over_r: np.ndarray
    if velocity == "difference":
        v_over_r = (1.0 - 1.0 / z) / T
    else:
        v_over_r = 1j * 2 * np.pi * np.asarray(freq_hz)
    meas, slide = np.zeros(len(z), complex), np.zeros(len(z), complex)
    for i, zi in enumerate(z):
        rhs = b_e * (kv / hs + g.k_FF / hs * v_over_r[i])
        xi = np.linalg.solve(zi * np.eye(n) - A, rhs)
        meas[i] = c_y @ xi[:13]
        slide[i] = xi[5]
    return {"measured": meas, "slide": slide}


def loop_spectral_radius(machine: ServoAxisMachine, delay_periods: int, *, kv_per_min: float | None = None,
                         k_p: float | None = None, k_i: float | None = None, x2: float | None = None) -> float:
    """Spectral radius of the sampled-data cascade loop when the voltage computed from the
    sample at tick k is applied over period k + d (d = ``delay_periods``): < 1 is stable.

    d = 0 is the paper's loop (command k over period k, the plant and controller of
    :func:`analytic_closed_loop_frf`); ``rates.command_delay_ticks`` sets d in every mode,
    and a missed command slot holds the last command, one period more. The loop is
    linearised at ``x2`` without friction, unsaturated; gains default to the machine's.
    The state is the plant's 13, the velocity-loop integral and the d voltages on their way.
    """
    plant = machine.plant_model
    g = machine.params.controller
    x2 = plant.x2_mid if x2 is None else x2
    T = machine.cfg.rates.control_period
    kv = (g.kv_per_min if kv_per_min is None else kv_per_min) * KV_PER_MIN_TO_PER_S
    k_p = g.k_p if k_p is None else k_p
    k_i = g.k_i if k_i is None else k_i
    Phi, Gam, _, a_x = _error_loop(machine, x2, kv)     # e = a_x x (r = 0)
    d = int(delay_periods)
    n = 14 + d
    V_row = np.zeros(n)                        # V_k = k_p e_k + k_i I_k
    V_row[:13], V_row[13] = k_p * a_x, k_i
    A = np.zeros((n, n))
    A[:13, :13] = Phi
    if d == 0:
        A[:13] += np.outer(Gam, V_row)
    else:
        A[:13, 14] = Gam                       # the voltage computed d ticks ago
        for j in range(d - 1):
            A[14 + j, 15 + j] = 1.0
        A[13 + d] = V_row
    A[13, :13] += T * a_x
    A[13, 13] += 1.0
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def _h1_over_realisations(u: np.ndarray, y: np.ndarray, fs: float, nperseg: int
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """H1 and coherence of :mod:`feed_axis_sim.analysis.frf` over independent realisations:
    the Welch sums of every column's own segments (Hann, 50 % overlap) added, no segment
    across two realisations.

    Parameters
    ----------
    u, y : ndarray (N, R)
        Input and output, one realisation per column, the transient already cut off.
    fs : float
        Sample rate [Hz].
    nperseg : int
        Segment length (frequency resolution fs / nperseg).

    Returns
    -------
    f : ndarray (nperseg // 2 + 1,)
        Frequencies [Hz].
    H : complex ndarray
        H1 = S_uy / S_uu [unit of y / unit of u].
    coherence : ndarray
        |S_uy|² / (S_uu S_yy) [-].
    """
    total = WelchH1(fs, nperseg)
    for r in range(u.shape[1]):
        one = WelchH1(fs, nperseg)
        one.feed(u[:, r], y[:, r])
        total.s_uy += one.s_uy
        total.s_uu += one.s_uu
        total.s_yy += one.s_yy
        total.segments += one.segments
    return total.result()


def study_frf(cfg: RunConfig, plot_dir: str | None = None, *, realisations: int = 8,
              nperseg: int = 1024, segments: int = 3, settle_s: float = 0.3, seed: int = 0,
              bandwidth_hz: float = 200.0) -> dict[str, Any]:
    """Position-loop reference FRF of the axis, measured as the CNC's routine does (Fig. 7).

    The slide stands at mid-stroke under closed-loop control; the position setpoint is
    mid-stroke ± 0.01 mm as a pseudo-random binary sequence clocked at the control rate
    (white up to the Nyquist frequency), the velocity setpoint (feed-forward) its backward
    difference, as an interpolator hands a sampled setpoint to the drive. ``realisations``
    independent PRBS runs are stepped together on the full nonlinear plant (friction,
    nut-dependent stiffness), the first ``settle_s`` cut off; H1 and the coherence are
    Welch-averaged over all segments. The FRF shown is setpoint -> position actual value
    (the motor encoder, h θ1, what the CNC records); setpoint -> slide x3 is given too.

    Returns
    -------
    dict
        ``freq_hz``, ``magnitude_db``, ``phase_deg``, ``coherence``, ``analytic_magnitude_db``,
        ``analytic_phase_deg`` (position feedback), ``slide_magnitude_db``,
        ``analytic_slide_magnitude_db``, ``first_hz`` (modal f1 at mid-stroke),
        ``bandwidth_hz`` (analytic -3 dB), ``averages``, ``amplitude_m``, ``output``,
        ``wall_time_s``.
    """
    t_start = time.perf_counter()
    machine = _servo_machine(cfg)
    plant = machine.plant_model
    rates = machine.cfg.rates
    fs = float(rates.control_hz)
    n_settle = int(round(settle_s * fs))
    N = n_settle + (segments + 1) * nperseg // 2
    x_mid = plant.x2_mid
    rng = np.random.default_rng(seed)
    prbs = np.where(rng.random((N, realisations)) < 0.5, -1.0, 1.0)
    # band-limited as the routine's "bandwidth" setting does: a ±0.01 mm PRBS clocked at the
    # control rate asks for ~60 m/s² and drives the amplifier into its current limit
    bb, aa = scipy.signal.butter(2, bandwidth_hz / (0.5 * fs))
    prbs = scipy.signal.lfilter(bb, aa, prbs, axis=0)
    r = x_mid + FRF_AMPLITUDE_M * prbs / np.abs(prbs).max()
    v = np.diff(r, axis=0, prepend=x_mid) * fs          # backward difference, from standstill
    x0 = plant.initial_state()
    x0[0:3] = x_mid / plant.h_screw
    x0[4] = x0[5] = x_mid
    g = machine.params.controller
    run = run_closed_loop_many(machine, np.full(realisations, g.kv_per_min), r, v, x_init=x0)
    u = r[n_settle:] - x_mid
    y = run.measured_position[n_settle:] - x_mid
    y3 = run.x[n_settle:, :, 5] - x_mid
    f, H, coh = _h1_over_realisations(u, y, fs, nperseg)
    _, H3, coh3 = _h1_over_realisations(u, y3, fs, nperseg)
    sel = f > 0
    f, H, coh, H3, coh3 = f[sel], H[sel], coh[sel], H3[sel], coh3[sel]
    an = analytic_closed_loop_frf(machine, f, x_mid)
    Ha, Ha3 = an["measured"], an["slide"]
    def db(c: npt.NDArray[np.complex128]) -> FloatArray:
        out: FloatArray = 20.0 * np.log10(np.abs(c))
        return out

    def ph(c: npt.NDArray[np.complex128]) -> FloatArray:
        out: FloatArray = np.degrees(np.unwrap(np.angle(c)))
        return out
    mag_a = db(Ha)
    below = np.nonzero(mag_a < -3.0)[0]
    f1 = modal_analysis(machine.params.plant).first_hz
    out = {
        "output": "position setpoint -> position actual value (motor encoder h*theta1)"
                  if plant.p.position_feedback != "linear_scale" else "position setpoint -> slide (linear scale)",
        "excitation": "PRBS +-0.01 mm around mid-stroke at the control rate, v_set its backward difference",
        "amplitude_m": FRF_AMPLITUDE_M,
        "kv_per_min": g.kv_per_min,
        "averages": int(realisations * (2 * (u.shape[0] - nperseg) // nperseg + 1)),
        "resolution_hz": fs / nperseg,
        "freq_hz": f.tolist(),
        "magnitude_db": db(H).tolist(),
        "phase_deg": ph(H).tolist(),
        "coherence": coh.tolist(),
        "analytic_magnitude_db": mag_a.tolist(),
        "analytic_phase_deg": ph(Ha).tolist(),
        "slide_magnitude_db": db(H3).tolist(),
        "slide_phase_deg": ph(H3).tolist(),
        "slide_coherence": coh3.tolist(),
        "analytic_slide_magnitude_db": db(Ha3).tolist(),
        "analytic_slide_phase_deg": ph(Ha3).tolist(),
        "first_hz": f1,
        "bandwidth_hz": float(f[below[0]]) if below.size else None,
        "excitation_bandwidth_hz": bandwidth_hz,
        "saturated_fraction": float(run.saturated[n_settle:].mean()),
        "wall_time_s": 0.0,
    }
    if plot_dir:
        out["plots"] = [plot_frf(out, os.path.join(plot_dir, "servo_frf.png"))]
    out["wall_time_s"] = time.perf_counter() - t_start
    return out


# --- servo-kv-sweep --------------------------------------------------------------------------------

def kv_sweep(machine: ServoAxisMachine, kv_per_min: Sequence[float] = TABLE1_KV_PER_MIN
             ) -> tuple[list[dict[str, Any]], ClosedLoopRun, dict[str, Any]]:
    """Error, τ and motoring energy on the reference cycle for each kv (Section 7, Fig. 11).

    Definitions (the paper's are terse; these are the ones computed):

    * ``error_um``: the static position error, |x_set - x3| of the slide (the TCP) at the
      instant the setpoint arrives at the end of stroke (end of the first move, setpoint
      velocity back to zero; x3 interpolated between plant steps): how far the axis is from
      its target when the interpolator says it is there. ``error_signed_um`` keeps the sign (> 0: lagging),
      ``error_dwell_end_um`` is the same at the end of the following dwell.
    * ``tau_s``: response time, "the time the axis needs to travel from middle stroke to 99 %
      of its end": from the start of the cycle (t = 0, the axis standing at mid-stroke; the
      initial dwell counts) until the slide first reaches mid-stroke + 99 % of the travel of
      the first move, linearly interpolated between plant steps (docs/servo_table1.md: the
      reading, and the alternative from the start of the move, ``tau_move_s``).
    * ``energy_kj``: ∫ max(V_a i_a, 0) dt over the whole cycle (motoring intervals only,
      regenerated energy not counted, as the paper says), trapezoidal on the plant steps.
    * ``cost``: eq. (22) from these columns (:func:`cost_function`).
    """
    N = int(round(machine.duration * machine.cfg.rates.control_hz))
    xs, vs = cycle_setpoints(machine, N)
    run = run_closed_loop_many(machine, kv_per_min, xs, vs)
    t_move, dur, x_from, x_to = machine.cycle.moves()[0]
    fs = machine.cfg.rates.control_hz
    dwell = machine.params.setpoint.dwell
    k_dwell_end = min(int(round((t_move + dur + dwell) * fs)) - 1, N - 1)
    err = run.slide_error_at(t_move + dur, x_to)
    err_dwell = run.slide_error(k_dwell_end, x_to)
    tau = run.response_time(0.0, x_from, x_to)
    tau_move = tau - t_move
    energy = run.motoring_energy()
    cost = cost_function(np.abs(err), energy, tau)
    rows = [{"kv_per_min": float(kv), "error_um": float(abs(e) * 1e6), "error_signed_um": float(e * 1e6),
             "error_dwell_end_um": float(abs(ed) * 1e6), "tau_s": float(t), "energy_kj": float(E * 1e-3),
             "cost": float(c), "tau_move_s": float(tm)}
            for kv, e, ed, t, E, c, tm in zip(kv_per_min, err, err_dwell, tau, energy, cost, tau_move)]
    info = {"t_move_s": t_move, "t_arrival_s": t_move + dur, "x_from_m": x_from, "x_to_m": x_to,
            "t_dwell_end_s": k_dwell_end / fs}
    return rows, run, info


def study_kv_sweep(cfg: RunConfig, plot_dir: str | None = None) -> dict[str, Any]:
    """Table 1 / Fig. 11 on this model: the 20 kv of Table 1 on the reference cycle.

    Returns
    -------
    dict
        ``rows`` [{kv_per_min, error_um, tau_s, energy_kj, cost, error_signed_um,
        error_dwell_end_um}], ``optimal_kv_per_min``, ``paper_rows`` (Table 1 with
        ``cost_printed`` and ``cost`` recomputed by :func:`cost_function`),
        ``paper_optimal_kv_per_min``, ``definitions``, ``sweep_wall_time_s`` and
        ``sweep_cpu_time_s`` (the 20 closed loops stepped together), ``node_matrices_s`` (the
        plant's e^{Ah} at the grid nodes of the stroke, before the stepping), ``wall_time_s``
        (the whole study).
    """
    t0 = time.perf_counter()
    machine = _servo_machine(cfg)
    rows, run, info = kv_sweep(machine)
    tab = np.array(TABLE1)
    c_paper = cost_function(tab[:, 1], tab[:, 3], tab[:, 2])
    paper_rows = [{"kv_per_min": float(r[0]), "error_um": float(r[1]), "tau_s": float(r[2]),
                   "energy_kj": float(r[3]), "cost_printed": float(r[4]), "cost": float(c)}
                  for r, c in zip(TABLE1, c_paper)]
    best = min(rows, key=lambda r: r["cost"])
    out = {
        "rows": rows,
        "optimal_kv_per_min": best["kv_per_min"],
        "paper_rows": paper_rows,
        "paper_optimal_kv_per_min": float(TABLE1[int(np.argmin(c_paper))][0]),
        "cycle": info,
        "definitions": {
            "error_um": "|x_set - x3| (slide) at the instant the setpoint arrives at the end of stroke",
            "tau_s": "start of the cycle (axis at mid-stroke) until the slide reaches 99 % of the first move's travel",
            "energy_kj": "integral of max(V_a * i_a, 0) over the cycle (motoring only)",
            "cost": "eq. (22): err/err_max - ener_min/ener - tau_min/tau over this table",
        },
        "sweep_wall_time_s": run.wall_time_s,
        "sweep_cpu_time_s": run.cpu_time_s,
        "node_matrices_s": run.setup_time_s,
        "wall_time_s": 0.0,
    }
    if plot_dir:
        out["plots"] = [plot_kv_sweep(out, os.path.join(plot_dir, "servo_kv_sweep.png"))]
    out["wall_time_s"] = time.perf_counter() - t0
    return out


# --- plots (matplotlib Agg) -------------------------------------------------------------------------

def _figure(nrows: int = 1, ncols: int = 1, **kw: Any) -> Any:
    """(figure, axes) of a matplotlib Agg grid."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt.subplots(nrows, ncols, **kw)


def _save(fig: Any, path: str) -> str:
    import matplotlib.pyplot as plt
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_modal(res: dict[str, Any], path: str) -> str:
    """Fig. 9 (bar chart of the first modal deformations) beside the first mode shape."""
    fig, (a, b) = _figure(1, 2, figsize=(10, 4))
    labels = [r"$\Delta^T_{12}$", r"$\Delta^T_{23}$", r"$\Delta^A_0$", r"$\Delta^A_{12}$", r"$\Delta^A_{23}$"]
    a.bar(labels, [res["modal_deformation"][n] for n in SPRING_NAMES], color="tab:blue")
    a.set_ylabel("modal deformation, normalised [-]\n(torsional as h·Δθ)")
    a.set_title(f"first mode {res['first_hz']:.1f} Hz, nut at x2 = {res['x2_m']:.2f} m (Fig. 9)")
    dof_labels = [r"$h\theta_1$", r"$h\theta_2$", r"$h\theta_3$", "$x_0$", "$x_2$", "$x_3$"]
    b.plot(range(6), [res["mode_shape"][n] for n in DOF_NAMES], "o-", color="tab:red")
    b.axhline(0.0, color="0.6", lw=0.8)
    b.set_xticks(range(6))
    b.set_xticklabels(dof_labels)
    b.set_ylabel("mode shape amplitude, normalised [-]")
    b.set_xlabel("degree of freedom (rotations as h·θ, m-equivalent)")
    b.set_title("first mode shape, eq. (20)")
    return _save(fig, path)


def plot_support_stiffness(res: dict[str, Any], path: str) -> str:
    """Fig. 10 (f1 vs k0A) and the same sweep for the other springs and parameters."""
    fig, (a, b, c) = _figure(1, 3, figsize=(15, 4.2))
    k0 = [r for r in res["rows"] if r["parameter"] == "k0A"]
    k_nom = res["nominal"]["k0A"]
    a.plot([r["scale"] * k_nom for r in k0], [r["first_hz"] for r in k0], "o-", color="tab:blue")
    a.set_xlabel(r"$k^A_0$ [N/m]")
    a.set_ylabel("first natural frequency [Hz]")
    a.set_title(r"f1 vs $k^A_0$, 0.5-1.5 x nominal (Fig. 10)")
    _plot_sweeps(b, res["rows"], LUMPED_SPRINGS, "stiffness / nominal [-]", "lumped springs of eq. (18)", 8)
    _plot_sweeps(c, res["rows"], STIFFNESS_PARAMETERS, "parameter / nominal [-]",
                 "stiffness parameters of config/servo_axis.yaml", 7)
    return _save(fig, path)


def _plot_sweeps(ax: Any, rows: list[dict[str, Any]], names: Sequence[str], xlabel: str, title: str,
                 legend_size: int) -> None:
    """f1 over the scale of each parameter in ``names``, one line each."""
    for name in names:
        rr = [r for r in rows if r["parameter"] == name]
        ax.plot([r["scale"] for r in rr], [r["first_hz"] for r in rr], "o-", ms=3, label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("first natural frequency [Hz]")
    ax.set_title(title)
    ax.legend(fontsize=legend_size)


def plot_frf(res: dict[str, Any], path: str) -> str:
    """Fig. 7: magnitude and phase of the measured-in-simulation FRF over the analytic one,
    and the coherence."""
    fig, (a, b, c) = _figure(3, 1, figsize=(8, 9), sharex=True)
    f = res["freq_hz"]
    a.semilogx(f, res["magnitude_db"], color="tab:blue", lw=1.0, label="simulated measurement (H1)")
    a.semilogx(f, res["analytic_magnitude_db"], "k--", lw=1.2, label="analytic, linearised, no friction")
    a.semilogx(f, res["slide_magnitude_db"], color="tab:orange", lw=0.8, alpha=0.8, label="slide x3 (H1)")
    a.axvline(res["first_hz"], color="tab:red", lw=0.8, ls=":", label=f"f1 = {res['first_hz']:.0f} Hz")
    a.set_ylabel("magnitude [dB]")
    a.set_title("position-loop reference FRF, ±0.01 mm PRBS at mid-stroke (Fig. 7)")
    a.legend(fontsize=8)
    b.semilogx(f, res["phase_deg"], color="tab:blue", lw=1.0)
    b.semilogx(f, res["analytic_phase_deg"], "k--", lw=1.2)
    b.set_ylabel("phase [deg]")
    c.semilogx(f, res["coherence"], color="tab:green", lw=1.0)
    c.set_ylabel("coherence [-]")
    c.set_xlabel("frequency [Hz]")
    c.set_ylim(0, 1.05)
    c.set_xlim(f[0], 0.9 * f[-1])
    return _save(fig, path)


def plot_kv_sweep(res: dict[str, Any], path: str) -> str:
    """Fig. 11 (energy, error, τ vs kv) and C(kv), this model beside Table 1."""
    fig, axes = _figure(2, 2, figsize=(11, 7), sharex=True)
    kv = [r["kv_per_min"] for r in res["rows"]]
    kvp = [r["kv_per_min"] for r in res["paper_rows"]]
    for ax, key, ylabel in ((axes[0, 0], "energy_kj", "energy per cycle [kJ]"),
                            (axes[0, 1], "error_um", "static position error [µm]"),
                            (axes[1, 0], "tau_s", "response time τ [s]"),
                            (axes[1, 1], "cost", "cost C, eq. (22) [-]")):
        ax.plot(kv, [r[key] for r in res["rows"]], "o-", color="tab:blue", label="this model")
        # energy and τ of the paper's (unknown, longer) cycle on their own axis, so that the
        # model's variation stays visible
        twin = ax.twinx() if key in ("energy_kj", "tau_s") else ax
        twin.plot(kvp, [r[key] for r in res["paper_rows"]], "s--", color="0.5", ms=4, label="paper, Table 1")
        ax.set_ylabel(ylabel + (" (model)" if twin is not ax else ""), color="tab:blue" if twin is not ax else "k")
        if twin is not ax:
            twin.set_ylabel(ylabel + " (Table 1)", color="0.4")
        ax.grid(alpha=0.3)
    axes[1, 1].axvline(res["optimal_kv_per_min"], color="tab:blue", lw=0.8, ls=":")
    axes[1, 1].axvline(res["paper_optimal_kv_per_min"], color="0.5", lw=0.8, ls=":")
    axes[0, 1].legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel(r"$k_v$ [1/min]")
    fig.suptitle("kv sweep on the reference cycle (Fig. 11, Table 1)")
    return _save(fig, path)


#: name -> study(cfg, plot_dir) -> JSON-able dict
STUDIES: dict[str, Callable[[RunConfig, str | None], dict[str, Any]]] = {
    "servo-modal": study_modal,
    "servo-support-stiffness": study_support_stiffness,
    "servo-frf": study_frf,
    "servo-kv-sweep": study_kv_sweep,
}
