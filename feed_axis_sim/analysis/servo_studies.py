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


import math
import os
import time
from typing import Any, Callable, Sequence

import numpy as np
import numpy.typing as npt
import scipy.linalg
import scipy.signal

from feed_axis_sim.analysis.frf import WelchH1
from feed_axis_sim.analysis.servo_cost import TABLE1, TABLE1_KV_PER_MIN, cost_function
from feed_axis_sim.analysis.servo_modal import (LUMPED_SPRINGS, STIFFNESS_PARAMETERS, modal_analysis,
                                                stiffness_sensitivity)
from feed_axis_sim.analysis.servo_plots import plot_frf, plot_kv_sweep, plot_modal, plot_support_stiffness
from feed_axis_sim.analysis.servo_runs import ClosedLoopRun, cycle_setpoints, run_closed_loop_many, servo_machine
from feed_axis_sim.models.ballscrew_axis import DOF_NAMES, BallScrewAxis, BallScrewAxisParams, stiffness_matrix
from feed_axis_sim.params import RunConfig
from feed_axis_sim.sim.servo_axis import ServoAxisMachine
from feed_axis_sim.sim.servo_margin import analytic_closed_loop_frf, loop_spectral_radius
from feed_axis_sim.typing import FloatArray

__all__ = [
    "STUDIES", "TABLE1", "TABLE1_KV_PER_MIN", "LUMPED_SPRINGS", "cost_function",
    "ClosedLoopRun", "run_closed_loop_many", "cycle_setpoints", "analytic_closed_loop_frf",
    "loop_spectral_radius", "servo_machine",
    "study_modal", "study_support_stiffness", "study_frf", "study_kv_sweep",
    "kv_sweep", "lumped_spring_sweep",
    "plot_modal", "plot_support_stiffness", "plot_frf", "plot_kv_sweep",
]


#: position-setpoint amplitude of the CNC's measuring routine, paper Section 6 (0.01 mm)
FRF_AMPLITUDE_M = 1.0e-5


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
    machine = servo_machine(cfg)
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
    machine = servo_machine(cfg)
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
    machine = servo_machine(cfg)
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
    machine = servo_machine(cfg)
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


STUDIES: dict[str, Callable[[RunConfig, str | None], dict[str, Any]]] = {
    "servo-modal": study_modal,
    "servo-support-stiffness": study_support_stiffness,
    "servo-frf": study_frf,
    "servo-kv-sweep": study_kv_sweep,
}
