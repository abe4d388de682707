"""Stepper micro-stage plant (seed paper 001): analytic checks, driver, integrator accuracy."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from feed_axis_sim.control.stepper_driver import (PulseTrain, StepperDriver, StepperDriverParams,
                                                   ideal_position)
from feed_axis_sim.models.base import DivergenceError
from feed_axis_sim.models.friction import StribeckParams, stribeck, stribeck_slope
from feed_axis_sim.models.stepper_conventional import ConventionalStage
from feed_axis_sim.models.stepper_stage import (STATE_NAMES, TABLE_POSITION, StepperStage, StepperStageParams)
from feed_axis_sim.params import ParameterError, load_parameter_file

CONFIG = Path(__file__).resolve().parents[2] / "config" / "stepper_stage.yaml"
NO_FRICTION = {"screw_friction": {"T_cs": 0.0, "T_ss": 0.0},
               "nut_friction": {"f_cn": 0.0, "f_sn": 0.0}}


# --- parameters ---------------------------------------------------------------------------

def test_config_file_builds_the_defaults():
    ros = load_parameter_file(CONFIG)
    assert ros["machine"] == "stepper_stage"
    assert StepperStageParams.from_mapping(ros["plant"]) == StepperStageParams()
    assert StepperDriverParams.from_mapping(ros["driver"]) == StepperDriverParams()


def test_paper_tables_and_derived_values():
    p = StepperStageParams()
    # Table 1 / Table 2 of the paper
    assert (p.motor.T_hold, p.motor.I_rated, p.motor.R, p.motor.L) == (0.095, 1.5, 1.18, 0.96e-3)
    assert (p.coupling.k_c, p.screw.lead, p.nut.m_T, p.nut.k_n) == (44.0, 1e-3, 0.2, 1.5e4)
    assert p.motor.K_t == pytest.approx(0.095 / (math.sqrt(2) * 1.5))
    assert p.step_length == pytest.approx(5e-6)             # 5 µm per full step (sec. 3)
    assert p.J_m_eq == pytest.approx(1e-6 + 1.5e-7)
    assert p.J_s_eq == pytest.approx(3.36e-7 + 1.5e-7)


def test_unknown_or_bad_parameter_is_refused():
    with pytest.raises(ParameterError, match="plant.nut.k_nn"):
        StepperStageParams.from_mapping({"nut": {"k_nn": 1.0}})
    with pytest.raises(ParameterError, match="plant.motor.R"):
        StepperStageParams.from_mapping({"motor": {"R": -1.0}})
    with pytest.raises(ParameterError, match="driver.mode"):
        StepperDriverParams.from_mapping({"mode": "chop"})


# --- friction -----------------------------------------------------------------------------

def test_stribeck_curve():
    args = (0.01, 0.015, 1e-4, 2.0, 0.5, 1e-6)
    v = np.array([-1e-2, -1e-4, -1e-5, 0.0, 1e-5, 1e-4, 1e-2])
    F = stribeck(v, *args)
    assert F == pytest.approx(-F[::-1])                           # odd
    assert [stribeck(float(vi), *args) for vi in v] == pytest.approx(F)   # scalar fast path
    assert stribeck(1e-5, *args) == pytest.approx(0.01 + 0.005 * math.exp(-0.01) + 0.5e-5, rel=1e-6)
    assert stribeck(1e-2, *args) == pytest.approx(0.01 + 0.5e-2, rel=1e-9)  # Coulomb + viscous
    d = 1e-9
    for vi in (3e-7, 5e-5, 2e-4):
        num = (stribeck(vi + d, *args) - stribeck(vi - d, *args)) / (2 * d)
        assert stribeck_slope(vi, *args) == pytest.approx(num, rel=1e-4)
    sp = StribeckParams(F_c=0.01, F_s=0.015, v_s=1e-4, b_v=0.5, v_eps=1e-6)
    assert sp(1e-5) == pytest.approx(stribeck(1e-5, *args))


# --- analytic checks ----------------------------------------------------------------------

def _zero_crossing_frequency(t, y):
    s = np.nonzero(np.diff(np.sign(y)) != 0)[0]
    tz = t[s] - y[s] * (t[s + 1] - t[s]) / (y[s + 1] - y[s])
    return (len(tz) - 1) / 2.0 / (tz[-1] - tz[0])


def test_nut_on_contact_spring_oscillates_at_sqrt_k_over_m():
    # no friction, no nut damping: the powered motor's detent (1.9e8 N/m at the table,
    # 65 kg reflected) is a fixed base for the 0.2 kg nut on k_n
    p = StepperStageParams().replace(nut={"b_n": 0.0}, **NO_FRICTION)
    plant = StepperStage(p)
    x = plant.initial_state()
    x[TABLE_POSITION] += 1e-6
    u = np.array([1.77, 1.77])
    h, n = 1e-4, 2000
    v = np.empty(n)
    for k in range(n):
        x = plant.step(x, u, h)
        v[k] = x[7]
    f = _zero_crossing_frequency(np.arange(1, n + 1) * h, v)
    f_analytic = math.sqrt(1.5e4 / 0.2) / (2 * math.pi)       # 43.59 Hz
    assert f == pytest.approx(f_analytic, rel=2e-3)
    # undamped: amplitude kept (no numerical damping from the integrator)
    assert np.abs(v[-300:]).max() == pytest.approx(1e-6 * 2 * math.pi * f_analytic, rel=2e-3)


def test_one_pulse_settles_at_the_next_detent():
    p = StepperStageParams()
    plant, drv = StepperStage(p), StepperDriver()
    x = plant.initial_state()
    x_T0 = x[TABLE_POSITION]
    h = 1e-4
    for k in range(3000):                                    # 0.3 s after one pulse at t = 0
        x = plant.step(x, drv.update(1, k * h), h)
    step = math.radians(1.8)
    K_detent = p.motor.p * p.motor.T_hold                    # dT/dθ at the detent [N m/rad]
    band_T = p.screw_friction.T_ss + p.nut.k_n * 2e-6 * p.l  # friction + spring reaction
    assert abs(x[2] - step) <= band_T / K_detent + 1e-6
    assert abs(x[4] - step) <= band_T / K_detent + 1e-6
    x_i = p.l * x[4]
    e = plant.lead_error(x[4]) - plant.lead_error(0.0)
    band = p.nut_friction.f_sn / p.nut.k_n                    # static friction on k_n: 1.5 µm
    assert abs(x[TABLE_POSITION] - x_T0 - (x_i + e)) <= band
    assert x[TABLE_POSITION] - x_T0 == pytest.approx(5e-6, abs=band + p.lead_error.C)
    assert abs(x[3]) < 1e-3 and abs(x[7]) < 2e-5               # at rest (tanh creep only)


def test_home_is_an_equilibrium():
    plant = StepperStage()
    x = plant.initial_state()
    assert np.abs(plant.derivatives(x, np.array([1.77, 1.77]))).max() < 1e-9
    assert plant.electromagnetic_torque(x) == pytest.approx(0.0, abs=1e-15)


def test_power_balance_of_eq1():
    # u·i = R i² + d(L i²/2)/dt + T_em ω_m  (K_e = K_t: eq. (1) is energy-consistent)
    p = StepperStageParams()
    plant = StepperStage(p)
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.normal(size=8) * [1, 1, 0.1, 10, 0.1, 10, 1e-5, 1e-3]
        u = rng.normal(size=2)
        d = plant.derivatives(x, u)
        lhs = u @ x[:2]
        rhs = p.motor.R * (x[:2] @ x[:2]) + p.motor.L * (x[:2] @ d[:2]) \
            + plant.electromagnetic_torque(x) * x[3]
        assert lhs == pytest.approx(rhs, rel=1e-9, abs=1e-12)


def test_signals_and_protocol():
    plant = StepperStage()
    assert plant.state_names == STATE_NAMES and len(plant.initial_state()) == 8
    x = plant.initial_state()
    s = plant.signals(x, np.array([1.77, 1.77]))
    assert s.motor_current[0] == pytest.approx(1.5 * math.sqrt(2), rel=1e-3)
    assert s.electrical_power[0] == pytest.approx(2 * 1.77 * 1.5, rel=1e-3)
    with pytest.raises(DivergenceError):
        plant.step(np.full(8, np.nan), np.zeros(2), 1e-4)


# --- driver -------------------------------------------------------------------------------

def test_full_step_sequence_and_ideal_position():
    drv = StepperDriver()
    seq = [tuple(np.sign(drv.update(n, 0.0))) for n in range(5)]
    assert seq == [(1, 1), (-1, 1), (-1, -1), (1, -1), (1, 1)]
    assert np.abs(drv.update(1, 0.0)) == pytest.approx([1.77, 1.77])
    assert ideal_position(20) == pytest.approx(100e-6)             # 5 µm per pulse
    assert ideal_position(-8, microsteps=4) == pytest.approx(-10e-6)
    tr = PulseTrain(200.0, 4, direction=-1)
    assert [tr.count_at(t) for t in (0.0, 0.0049, 0.005, 0.0151, 1.0)] == [-1, -1, -2, -4, -4]
    assert tr.duration == pytest.approx(0.02)


def test_microstep_table_keeps_the_full_step_points():
    d1 = StepperDriver(StepperDriverParams(microsteps=1))
    d8 = StepperDriver(StepperDriverParams(microsteps=8))
    for n in range(-4, 5):
        assert d8.update(8 * n, 0.0) == pytest.approx(d1.update(n, 0.0))
    u = d8.update(4, 0.0)                          # half a full step: phase B aligned
    assert u == pytest.approx([0.0, math.sqrt(2) * 1.77], abs=1e-12)


def test_chopper_regulates_the_rated_current():
    plant = StepperStage()
    drv = StepperDriver(StepperDriverParams(mode="chopper"))
    x = plant.initial_state()
    h = 1e-4
    for k in range(300):
        x = plant.step(x, drv.update(1, k * h, x[:2]), h)
    assert x[:2] == pytest.approx([-1.5, 1.5], abs=0.02)
    assert x[2] == pytest.approx(math.radians(1.8), abs=2e-3 * math.radians(1.8) + 1e-4)
    with pytest.raises(ValueError):
        drv.update(2, 0.0)


# --- integrator ---------------------------------------------------------------------------

def _fixed(plant, n_pulses, T_end, h):
    drv, tr = StepperDriver(), PulseTrain(200.0, n_pulses)
    x = plant.initial_state()
    out = [x]
    for k in range(int(round(T_end / h))):
        x = plant.step(x, drv.update(tr.count_at(k * h), k * h), h)
        out.append(x)
    return np.array(out)


def _reference(plant, n_pulses, T_end, method="LSODA", rtol=1e-10, dt=1e-4):
    """solve_ivp between the pulse edges (the voltages are constant there), sampled at dt."""
    drv, tr = StepperDriver(), PulseTrain(200.0, n_pulses)
    edges = [k / 200.0 for k in range(n_pulses)] + [T_end]
    atol = rtol * np.array([1, 1, 1e-2, 1, 1e-2, 1, 1e-5, 1e-3])
    x, rows = plant.initial_state(), []
    for a, b in zip(edges[:-1], edges[1:]):
        u = drv.update(tr.count_at(a + 1e-9), a)
        te = np.clip(np.arange(round(a / dt), round(b / dt) + 1) * dt, a, b)
        sol = solve_ivp(lambda t, y: plant.derivatives(y, u), (a, b), x, method=method,
                        rtol=rtol, atol=atol, t_eval=te)
        assert sol.success
        x = sol.y[:, -1]
        rows.append(sol.y[:, :-1].T)
    rows.append(x[None])
    return np.vstack(rows)


@pytest.fixture(scope="module")
def reference_10um():
    plant = StepperStage()
    return plant, _reference(plant, 2, 0.03)


def test_step_matches_solve_ivp(reference_10um):
    plant, ref = reference_10um
    got = _fixed(plant, 2, 0.03, 1e-4)
    err = np.abs(got - ref).max(axis=0)
    assert err[7] < 2e-6            # v_T [m/s]: < 0.12 % of the 1.7 mm/s peak (measured 5.8e-7)
    assert err[6] < 1e-8            # x_T [m] (measured 1.8e-9)
    assert err[0] < 3e-3            # i_a [A]


def test_step_halving_converges(reference_10um):
    plant, ref = reference_10um
    errs = []
    for h in (1e-4, 5e-5, 2.5e-5):
        got = _fixed(plant, 2, 0.03, h)[:: int(round(1e-4 / h))]
        errs.append(np.abs(got[:, 7] - ref[:, 7]).max())
    # friction zero-crossings faster than h reduce the order from 4 to ~2.8 (ratio ~6-7)
    assert errs[0] / errs[1] > 4.0 and errs[1] / errs[2] > 4.0


def test_step_halving_fourth_order_without_friction():
    plant = StepperStage(StepperStageParams().replace(**NO_FRICTION))
    ref = _reference(plant, 2, 0.03, rtol=1e-12)
    errs = []
    for h in (1e-4, 5e-5, 2.5e-5):
        got = _fixed(plant, 2, 0.03, h)[:: int(round(1e-4 / h))]
        errs.append(np.abs(got[:, 7] - ref[:, 7]).max())
    # measured 8.0e-9, 4.3e-10, 3.7e-11 m/s: ratios 19, 12 (4th order: 16)
    assert errs[0] < 3e-8
    assert errs[0] / errs[1] > 12.0 and errs[1] / errs[2] > 8.0


def test_substeps_equal_small_steps():
    plant = StepperStage()
    x0 = plant.initial_state()
    u = np.array([-1.77, 1.77])
    a = plant.step(x0, u, 4e-4)
    b = x0
    for _ in range(4):
        b = plant.step(b, u, 1e-4)
    assert a == pytest.approx(b, rel=1e-12, abs=1e-15)


@pytest.mark.slow
def test_step_matches_radau():
    plant = StepperStage()
    ref = _reference(plant, 2, 0.03, method="Radau", rtol=1e-10)
    got = _fixed(plant, 2, 0.03, 1e-4)
    assert np.abs(got[:, 7] - ref[:, 7]).max() < 2e-6


# --- conventional model -------------------------------------------------------------------

def test_conventional_model_exact_step_and_sizing():
    p = StepperStageParams()
    c = ConventionalStage(p)
    assert c.m_eq == pytest.approx(0.2 + (1e-6 + 3e-7 + 3.36e-7) / p.l ** 2)
    S, D, h = 20e-6, 0.02, 1e-4
    x = c.initial_state()
    for k in range(int(round(D / h))):
        x = c.step(x, np.array([c.open_loop_torque(k * h, S, D)]), h)
    # the ZOH of the decreasing torque, against the continuous programme: O(h) close
    assert x[0] == pytest.approx(S, rel=1e-2)
    u = np.array([1e-3])
    sol = solve_ivp(lambda t, y: c.derivatives(y, u), (0, 0.05), [0.0, 1e-3], rtol=1e-12,
                    atol=1e-15)
    assert c.step(np.array([0.0, 1e-3]), u, 0.05) == pytest.approx(sol.y[:, -1], rel=1e-8)


# --- excitation: one phase on or two phases on (driver.excitation) -----------------------------

def _stroke_extrema(stroke_um: float, excitation: str, V_rated: float = 1.77) -> tuple[float, float]:
    """Velocity extrema [mm/s] of a stroke at 200 Hz on the shipped stage (config file), sampled
    at 0.1 ms as the paper measures, with the plant's origin at the excitation's home detent."""
    import dataclasses
    from feed_axis_sim.analysis.stepper_strokes import load_stepper_config
    params, driver = load_stepper_config(CONFIG)
    driver = dataclasses.replace(driver, excitation=excitation, V_rated=V_rated)
    train = PulseTrain(200.0, int(round(stroke_um * 1e-6 / params.step_length)), 1)
    plant, drv = StepperStage(params, excitation), StepperDriver(driver)
    x, dt, v = plant.initial_state(), 1e-4, []
    for k in range(int(round((train.t_last + 0.08) / dt)) + 1):
        v.append(x[7])
        x = plant.step(x, drv.update(train.count_at(k * dt), k * dt, x[:2]), dt)
    return 1e3 * max(v), 1e3 * min(v)


@pytest.mark.parametrize("excitation", ["two_phase", "one_phase"])
def test_excitation_phase_voltages_and_home_detent(excitation):
    d = StepperDriver(StepperDriverParams(excitation=excitation))
    V = 1.77
    seq = [d.update(n, 0.0) for n in range(5)]
    if excitation == "two_phase":
        # both phases at ±V_rated: (+,+), (-,+), (-,-), (+,-), (+,+)
        expected = [(V, V), (-V, V), (-V, -V), (V, -V), (V, V)]
    else:
        # one phase at a time at ±V_rated, the other off: A+, B+, A-, B-, A+ (wave drive)
        expected = [(V, 0.0), (0.0, V), (-V, 0.0), (0.0, -V), (V, 0.0)]
    np.testing.assert_allclose(seq, expected, rtol=0, atol=1e-15)
    # powered at rest in its home detent: the state of initial_state() is an equilibrium
    plant = StepperStage(StepperStageParams(), excitation)
    x = plant.initial_state()
    dx = plant.derivatives(x, seq[0])
    assert plant.electromagnetic_torque(x) == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(dx, 0.0, atol=1e-9)
    # holding torque at half a step off the detent (pθ = π/4): T_hold with two phases, T_hold/√2 with one
    x2 = x.copy()
    x2[2] = (math.pi / 4) / 50
    T = abs(plant.electromagnetic_torque(x2))
    T_two = StepperStageParams().motor.K_t * math.sqrt(2) * 1.5
    assert T == pytest.approx(T_two * math.sin(math.pi / 4) * (1.0 if excitation == "two_phase" else 1 / math.sqrt(2)),
                              rel=1e-12)


def test_unknown_excitation_is_refused():
    with pytest.raises(ParameterError, match="excitation"):
        StepperDriverParams.from_mapping({"excitation": "half_step"})
    with pytest.raises(ValueError, match="excitation"):
        StepperStage(StepperStageParams(), "half_step")


@pytest.mark.parametrize("excitation", ["two_phase", "one_phase"])
def test_both_excitations_reproduce_the_10_and_20_um_extrema(excitation):
    # seed 001, Fig. 5: 10 µm stroke max 1.69, min -0.7 mm/s; 20 µm max 1.77, min -0.3 mm/s
    # (measured with the shipped Stribeck / lead-error values, identified with two phases on):
    # two phases 1.681 / -0.738 and 1.725 / -0.247; one phase 1.727 / -0.747 and 1.752 / -0.271
    for stroke, (vmax, vmin) in ((10.0, (1.69, -0.7)), (20.0, (1.77, -0.3))):
        hi, lo = _stroke_extrema(stroke, excitation)
        assert hi == pytest.approx(vmax, abs=0.06) and lo == pytest.approx(vmin, abs=0.06)


def test_halving_the_phase_voltage_moves_the_10um_peak_the_opposite_ways():
    # the project's two-phase drive: the 10 µm peak rises (1.681 -> 1.751 mm/s); one phase on:
    # it falls (1.727 -> 1.721 mm/s), as an independent one-phase model does
    two = _stroke_extrema(10.0, "two_phase")[0], _stroke_extrema(10.0, "two_phase", 1.77 / 2)[0]
    one = _stroke_extrema(10.0, "one_phase")[0], _stroke_extrema(10.0, "one_phase", 1.77 / 2)[0]
    assert two[1] > two[0] + 0.03
    assert one[1] < one[0]


@pytest.mark.parametrize("excitation", ["two_phase", "one_phase"])
def test_the_machine_builds_its_plant_with_the_drivers_excitation_and_stands_at_its_detent(excitation):
    """The batch path and the nodes build the plant through the machine: its home detent is
    the driver's excitation's, so the stage stands still until the first pulse."""
    from feed_axis_sim.params import load_parameter_file, merge, parse_run_config
    from feed_axis_sim.sim.machines import build_machine
    from feed_axis_sim.sim.schedule import run_batch
    root = Path(__file__).resolve().parents[2]
    m = merge(load_parameter_file(root / "config" / "stepper_stage.yaml"),
              {"driver": {"excitation": excitation}, "setpoint": {"t_start": 0.05}, "duration": 0.04})
    states = run_batch(build_machine(parse_run_config(m, excitation))).records["state"]
    x = np.array([s.x[TABLE_POSITION] for s in states])
    assert np.max(np.abs(x - x[0])) < 1e-9
