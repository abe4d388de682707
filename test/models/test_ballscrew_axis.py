"""The 6-DOF ball-screw axis of seed paper 000: structure, identification and integrator accuracy."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from feed_axis_sim.analysis.servo_modal import F1_PAPER_HZ, identify_support_stiffness, modal_analysis
from feed_axis_sim.models.ballscrew_axis import BallScrewAxis, BallScrewAxisParams, stiffness_matrix
from feed_axis_sim.sim.machines import build_machine


@pytest.fixture(scope="module")
def params(servo_cfg) -> BallScrewAxisParams:
    return build_machine(servo_cfg).params.plant


def _without_losses(p: BallScrewAxisParams) -> BallScrewAxisParams:
    return dataclasses.replace(p, friction=dataclasses.replace(p.friction, model="none"), zeta=1e-12)


def test_first_natural_frequency_is_152_hz_at_mid_stroke(params):
    # paper Section 5: "The first nonnull frequency of the system ω found was 152 Hz", nut at mid-stroke
    f1 = modal_analysis(params).first_hz
    assert f1 == pytest.approx(F1_PAPER_HZ, rel=0.01)


def test_identification_reproduces_the_shipped_support_stiffness(params):
    k, f1 = identify_support_stiffness(params)
    assert f1 == pytest.approx(F1_PAPER_HZ, abs=1e-6)
    assert k == pytest.approx(params.screw.k_S_A, rel=1e-3)


def test_support_deformation_dominates_the_first_mode(params):
    # paper Fig. 9: the support's modal deformation "at least doubles the others"
    d = modal_analysis(params).modal_deformation
    assert d["d0A"] == 1.0
    assert all(v <= 0.5 for k, v in d.items() if k != "d0A")


def test_stiffness_matrix_is_symmetric_with_one_rigid_body_mode(params):
    plant = BallScrewAxis(params)
    K = plant.K(0.4)
    assert np.allclose(K, K.T)
    f, _ = plant.natural_frequencies(0.4)
    assert f[0] < 1e-3 * f[1]


def test_screw_stiffness_follows_the_nut(params):
    # the load path grows with the nut's distance from the fixed bearing: f1 falls along the stroke
    plant = BallScrewAxis(params)
    f = [plant.first_natural_frequency_rad(x) for x in (0.0, 0.4, 0.8)]
    assert f[0] > f[1] > f[2]


def test_two_mass_special_case_matches_the_closed_form():
    # nut and slide on the flange spring alone: ω = sqrt(k (m1 + m2) / (m1 m2))
    k = {"k12T": 0.0, "k23T": 0.0, "k0A": 0.0, "k12A": 0.0, "k23A": 2.0e9}
    K = stiffness_matrix(k, 0.0)[4:, 4:]
    m1, m2 = 3.0, 150.0
    w2 = np.linalg.eigvals(np.linalg.solve(np.diag([m1, m2]), K))
    assert math.sqrt(max(w2.real)) == pytest.approx(math.sqrt(2.0e9 * (m1 + m2) / (m1 * m2)), rel=1e-12)


def _free_vibration(plant: BallScrewAxis) -> np.ndarray:
    x = plant.initial_state()
    x[5] += 20e-6            # slide pushed 20 um against the chain, released
    return x


def _energy_drift(plant: BallScrewAxis, h: float, t_end: float = 0.2) -> float:
    x = _free_vibration(plant)
    e0 = plant.mechanical_energy(x)
    u = np.zeros(1)
    drift = 0.0
    for _ in range(int(round(t_end / h))):
        x = plant.step(x, u, h)
        drift = max(drift, abs(plant.mechanical_energy(x) - e0))
    return drift / e0


def test_undamped_free_vibration_conserves_mechanical_energy(params):
    # friction off, ζ -> 0, motor decoupled (k_T, k_e -> 0): the mechanical energy of a free
    # vibration stays constant up to the integrator's error, which falls with the step
    p = _without_losses(params)
    p = dataclasses.replace(p, motor=dataclasses.replace(p.motor, k_T=1e-12, k_e=1e-12))
    plant = BallScrewAxis(p)
    d_coarse, d_fine = _energy_drift(plant, 2e-4), _energy_drift(plant, 1e-4)
    assert d_fine < 2e-6            # 0.2 s = 30 periods of the first mode, 1000 of the highest
    assert d_fine < d_coarse / 1.8


def _reference(plant: BallScrewAxis, x0: np.ndarray, u_of_t, t_end: float) -> np.ndarray:
    sol = solve_ivp(lambda t, x: plant.derivatives(x, u_of_t(t)), (0.0, t_end), x0, method="LSODA",
                    rtol=1e-10, atol=1e-13, jac=lambda t, x: plant.jacobian(x, u_of_t(t)))
    assert sol.success
    return sol.y[:, -1]


def _step_run(plant: BallScrewAxis, x0, u_of_t, t_end, h) -> np.ndarray:
    x = x0.copy()
    n = int(round(t_end / h))
    for i in range(n):
        x = plant.step(x, u_of_t(i * h), h)
    return x


def _voltage_profile(t: float) -> np.ndarray:
    # a piecewise-constant drive voltage (held as the controller holds it): accelerate, coast, brake
    return np.array([60.0 if t < 0.01 else (0.0 if t < 0.02 else -60.0)])


def test_integrator_matches_the_solve_ivp_reference(params):
    # full nonlinear model (Stribeck friction through zero speed, nut-dependent stiffness),
    # 30 ms of accelerate / coast / brake at the shipped plant step of 0.1 ms
    plant = BallScrewAxis(params)
    x0 = plant.initial_state()
    ref = _reference(plant, x0, _voltage_profile, 0.03)
    got = _step_run(plant, x0, _voltage_profile, 0.03, 1e-4)
    assert abs(got[5] - ref[5]) < 5e-9                     # slide position [m]
    assert abs(got[6] - ref[6]) < 1e-4 * abs(ref[6])       # motor speed
    assert abs(got[12] - ref[12]) < 1e-3                   # armature current [A]


@pytest.mark.parametrize("friction", ["none", "stribeck"])
def test_integrator_error_falls_with_the_step(params, friction):
    # linear part exact, remainder second order: without friction the error falls 4x per
    # halving; the friction's steep zero crossing lowers the observed order locally
    p = dataclasses.replace(params, friction=dataclasses.replace(params.friction, model=friction))
    plant = BallScrewAxis(p)
    x0 = plant.initial_state()
    ref = _reference(plant, x0, _voltage_profile, 0.03)
    err = {h: abs(_step_run(plant, x0, _voltage_profile, 0.03, h)[6] - ref[6]) for h in (4e-4, 2e-4, 1e-4)}
    assert err[1e-4] < err[4e-4] / 6
    if friction == "none":
        assert err[2e-4] < err[4e-4] / 3.5 and err[1e-4] < err[2e-4] / 3.5


def test_tabulated_friction_from_csv_matches_the_curve_it_samples(params, tmp_path):
    # a measured curve (Fig. 6 style) given as CSV: here sampled from the shipped Stribeck curve
    plant = BallScrewAxis(params)
    f = params.friction
    w = np.linspace(0.0, 400.0, 4001)
    level = f.T_c + (f.T_s - f.T_c) * np.exp(-(w / f.omega_s) ** f.delta)   # torque at constant speed
    csv = tmp_path / "friction.csv"
    np.savetxt(csv, np.column_stack([w, level]), delimiter=",", header="speed_rad_s, torque_Nm")
    tab = dataclasses.replace(params, friction=dataclasses.replace(params.friction, model="table",
                                                                   table_csv=str(csv)))
    pt = BallScrewAxis(tab)
    for v in (-50.0, -1.0, -0.05, 0.0, 0.05, 1.0, 50.0):
        assert pt.friction_torque(v) == pytest.approx(plant.friction_torque(v), abs=2e-3)
    x0 = plant.initial_state()
    a = _step_run(plant, x0, _voltage_profile, 0.03, 1e-4)
    b = _step_run(pt, x0, _voltage_profile, 0.03, 1e-4)
    assert abs(a[5] - b[5]) < 1e-8


def test_friction_is_smooth_through_zero_speed_and_independent_of_the_step(params):
    # a slow reversal under a small voltage: the screw passes through zero speed without
    # chatter (speed changes sign once) and the result converges when the step halves
    plant = BallScrewAxis(params)
    x0 = plant.initial_state()
    x0[6:9] = 2.0
    x0[10:12] = 2.0 * plant.h_screw

    def run(h):
        x, speeds = x0.copy(), []
        for i in range(int(round(0.2 / h))):
            x = plant.step(x, np.array([-1.0]), h)
            speeds.append(x[8])
        return x, np.array(speeds)

    xa, sa = run(1e-4)
    xb, _ = run(5e-5)
    crossings = np.count_nonzero(np.diff(np.sign(sa[np.abs(sa) > 1e-3])))
    assert crossings <= 1
    assert abs(xa[5] - xb[5]) < 1e-8


def test_rows_advance_as_the_one_axis_does(params):
    # R states in one call, on different grid nodes, one crossing a node within the period,
    # the friction near its steep zero crossing in another, each with its own voltage
    plant = BallScrewAxis(params)
    X = np.zeros((13, 4))
    X[4] = X[5] = 0.4 + np.array([0.0, 0.0024, 0.0026, -0.013])
    X[0:3] = X[4] / plant.h_screw                        # at rest in its springs
    X[6:9] = np.array([50.0, 400.0, 50.0, 0.05])        # 400 rad/s: 0.1 mm to the next node, 0.64 mm/ms
    X[10:12] = X[6] * plant.h_screw
    U = np.array([[10.0, -20.0, 50.0, 0.0]])
    got, energy, samples = plant.advance_traced(X, U, 1e-4, 10, (4, 12))
    assert got.shape == (13, 4) and energy.shape == (1, 4) and samples.shape == (10, 2, 4)
    assert int(round(got[4, 1] / plant.grid_step)) != int(round(X[4, 1] / plant.grid_step))
    for r in range(4):
        x_r, e_r = BallScrewAxis(params).advance(X[:, r], U[:, r], 1e-4, 10)
        # each column runs the one axis's compiled arithmetic in its order: equal, not close
        np.testing.assert_array_equal(got[:, r], x_r)
        np.testing.assert_array_equal(energy[:, r], e_r)
        assert samples[-1, 0, r] == x_r[4] and samples[-1, 1, r] == x_r[12]
