"""The servo axis's sampled-data loop, linearised: its frequency response and its stability
with the command applied d periods late, and the warning a realtime launch gives.

The plant's own step matrices (at the grid node of the nut), the cascade unsaturated, no
friction: what the launch checks before a realtime run (the launch path imports this, not
the studies) and what the FRF study draws beside its measured response.
"""
from __future__ import annotations

import numpy as np

from feed_axis_sim.params import KV_PER_MIN_TO_PER_S, RunConfig
from feed_axis_sim.sim.servo_axis import ServoAxisMachine

__all__ = ["analytic_closed_loop_frf", "loop_spectral_radius", "delay_margin_warning"]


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


def delay_margin_warning(cfg: RunConfig, remedy: str) -> str | None:
    """Realtime: the warning when the servo axis's velocity loop is unstable with its command
    applied in its slot d (``rates.command_delay_ticks``) or one period later (a missed slot
    holds the last command), docs/ros_cell.md; ``remedy`` says how to set gains with a
    margin. None: no warning."""
    if cfg.machine != "servo_axis" or cfg.rates.velocity_periods:
        return None     # the drive closes the velocity loop, on its own period, without the transport delay
    from feed_axis_sim.sim.machines import build_machine
    machine, d = build_machine(cfg), cfg.rates.command_delay_ticks
    assert isinstance(machine, ServoAxisMachine)
    rho = max(loop_spectral_radius(machine, d), loop_spectral_radius(machine, d + 1))
    if rho < 1.0:
        return None
    g = cfg.sections["controller"]
    return (f"controller.k_p {g['k_p']:g}, k_i {g['k_i']:g}: the velocity loop is unstable with its command "
            f"{d} or {d + 1} periods late (rates.command_delay_ticks {d}; spectral radius {rho:.3f}): expect "
            f"hunting; gains with a margin: {remedy} (docs/ros_cell.md)")
