"""The gantry plant of seed paper 002: derived equations, Table 2, integrator."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from feed_axis_sim.control.cascade import CascadeController
from feed_axis_sim.control.gantry_profiles import PaperSpeedProfile
from feed_axis_sim.analysis.gantry_modal import modal_damping, modes
from feed_axis_sim.models.gantry_dynamics import Q_NAMES, GantryStructure
from feed_axis_sim.models.gantry_params import BodyParams, GantryParams, GeometryParams
from feed_axis_sim.sim.gantry_config import GantryConfig
from feed_axis_sim.models.gantry_plant import GantryPlant, phi_functions
from feed_axis_sim.params import load_parameter_file

CFG = Path(__file__).resolve().parents[2] / "config" / "gantry.yaml"
I = {n: 3 + i for i, n in enumerate(Q_NAMES)}     # index of q in z = [g; q]


@pytest.fixture(scope="module")
def cfg() -> GantryConfig:
    return GantryConfig.from_mapping(load_parameter_file(CFG))


@pytest.fixture(scope="module")
def S(cfg) -> GantryStructure:
    return GantryStructure(cfg.plant)


def test_single_mass_spring_joint_reduces_to_standard_form():
    # only the beam, on joint 1: m1 v1'' + k v1 = -m1 y1g'' (base excitation)
    b = BodyParams(m1=1000.0, m2=1e-9, m3=1e-9, m4=0.0, J1x=1.0, J1y=1.0, J1z=1.0, J2x=0, J2y=0, J2z=0,
                   J3x=0, J3y=0, J3z=0)
    geo = GeometryParams(H1=0.0, H2=0.0, c1=0.0, c2=0.0)
    S = GantryStructure(GantryParams(bodies=b, geometry=geo))
    g = np.zeros(3)
    M = S.mass(g)
    v1 = I["v1"]
    assert M[v1, v1] == pytest.approx(1000.0)
    assert M[v1, 1] == pytest.approx(1000.0)          # coupling to y1g'': the inertial force
    K = S.joint_stiffness(g, np.zeros(3))
    assert K[v1 - 3, v1 - 3] == pytest.approx(2 * S.ks.k_y)   # the two Y screws in parallel
    assert np.allclose(S.coriolis(g, np.array([0.3, 0.3, 0.3]))[v1], 0.0, atol=1e-6)


def test_mass_matrix_terms_of_the_appendix(S, cfg):
    b, geo = cfg.plant.bodies, cfg.plant.geometry
    m1, m2, m3, m4 = b.m1, b.m2, b.m3, b.m4
    x, z = 0.3, 0.2
    g = np.array([x, 0.0, z])
    M = S.mass(g)
    # A.1: (m1+m2+m3+m4) u1'' + (m2+m3+m4) u2'' + (m3+m4) u3''
    assert M[I["u1"], I["u1"]] == pytest.approx(m1 + m2 + m3 + m4)
    assert M[I["u1"], I["u2"]] == pytest.approx(m2 + m3 + m4)
    assert M[I["u1"], I["u3"]] == pytest.approx(m3 + m4)
    # A.1 forcing: (m2+m3+m4) x2g''
    assert M[I["u1"], 0] == pytest.approx(m2 + m3 + m4)
    # A.1: m3 h3 + m4 (h3 + h4) - (m3 + m4) z3g on φ2y'' (sign: the paper's φy is left-handed)
    lever = m3 * geo.h3 + m4 * (geo.h3 + geo.h4) - (m3 + m4) * z
    assert -M[I["u1"], I["phi2y"]] == pytest.approx(lever)
    # A.4 forcing: (m2+m3+m4) x2g φ1z'' and A.12 (m2+m3+m4) y1g'' x2g
    assert M[I["v1"], I["phi1z"]] == pytest.approx((m2 + m3 + m4) * x)
    assert M[I["phi1z"], 1] == pytest.approx((m2 + m3 + m4) * x)
    # A.14: (J2y + J3y) φ1y'' in the φ2y row; plus the lever products, which vanish in the
    # paper because its joint-1 rotation centre lies at the height of joint 2 (H2 = 0)
    l3, l4 = z - geo.h3, z - geo.h3 - geo.h4
    assert M[I["phi1y"], I["phi2y"]] - (b.J2y + b.J3y) == pytest.approx(
        m3 * l3 * (geo.H2 + l3) + m4 * l4 * (geo.H2 + l4), rel=1e-9)
    assert np.allclose(M, M.T, atol=1e-9)


def test_coriolis_and_acceleration_terms_of_the_appendix(S, cfg):
    b = cfg.plant.bodies
    m2, m3, m4 = b.m2, b.m3, b.m4
    g = np.array([0.3, 0.0, 0.2])
    gd = np.array([0.25, 0.0, 0.15])
    a = np.array([2.0, 0.0, 3.0])
    C = S.coriolis(g, gd)
    K = S.k_inertial(g, a, gravity=False)
    q = lambda n: I[n] - 3
    # A.1: -2 (m3+m4) z3g' φ2y'  and  -(m3+m4) z3g'' φ2y  (paper's φy sign: + here)
    assert C[I["u1"], q("phi2y")] == pytest.approx(2 * (m3 + m4) * gd[2])
    assert K[I["u1"], q("phi2y")] == pytest.approx((m3 + m4) * a[2])
    # A.4: 2 (m2+m3+m4) x2g' φ1z'  and  (m2+m3+m4) x2g'' φ1z
    assert C[I["v1"], q("phi1z")] == pytest.approx(2 * (m2 + m3 + m4) * gd[0])
    assert K[I["v1"], q("phi1z")] == pytest.approx((m2 + m3 + m4) * a[0])
    # A.12: 2 (m2+m3+m4) x2g x2g' φ1z'  and  (m2+m3+m4) x2g x2g'' in the φ1z stiffness
    assert C[I["phi1z"], q("phi1z")] == pytest.approx(2 * (m2 + m3 + m4) * g[0] * gd[0])
    assert K[I["phi1z"], q("phi1z")] == pytest.approx((m2 + m3 + m4) * g[0] * a[0])


@pytest.fixture(scope="module")
def table2(cfg):
    from feed_axis_sim.analysis.gantry_table2 import table2_residuals
    return {(r["z_mm"], r["order"]): r for r in table2_residuals(cfg.plant)}


_KNEE = ("the shipped joint set is the knee of the Pareto front between Table 2 and the coupling criterion "
         "(docs/gantry.md, 'One parameter set'): tracked by MAC its order 1 is +10.8 / +6.5 % (z = 0 / 275 mm), "
         "order 2 -13.7 / -9.6 / -7.5 %, order 3 -8.2 / -10.0 / -7.5 %, order 5 -6.8 % at 550 mm; the Table-2 end "
         "of the front meets all 13 entries (test_table2_end_of_the_front_meets_table2_not_the_coupling)")


def _t2(z, o):
    met = {(550.0, 1), (275.0, 4), (0.0, 5), (275.0, 5)}
    return (z, o) if (z, o) in met else pytest.param(z, o, marks=pytest.mark.xfail(strict=True, reason=_KNEE))


@pytest.mark.parametrize("z_mm,order", [_t2(z, o) for z in (0.0, 275.0, 550.0) for o in (1, 2, 3, 4, 5)
                                        if not (o == 4 and z != 275.0)])
def test_table2_order_met_by_its_tracked_branch(table2, z_mm, order):
    # Table 2 "Test" column, 13 entries; order 1 Y translation with nodding, 2 TCP X, 3 beam yaw, 4 beam
    # carriers in Z (Section 3, Fig. 6), each one mode branch tracked by MAC over the three positions, within
    # 5.5 % (the paper's own model errs up to 5.14 %, Table 2's "Simulation" column at order 2, z = 550 mm)
    assert abs(table2[(z_mm, order)]["residual_pct"]) < 5.5, table2[(z_mm, order)]


def test_frequencies_shift_with_position_as_table2(cfg):
    # Fig. 8c: no change along Y (heavy beam); Fig. 8b/9a: change along X below ~10-15 %
    S = GantryStructure(cfg.plant)
    f0, _ = modes(cfg.plant, (0, 0, 0), structure=S)
    fy, _ = modes(cfg.plant, (0, 0.9, 0), structure=S)
    fx, _ = modes(cfg.plant, (0.425, 0, 0), structure=S)
    np.testing.assert_allclose(fy[:6], f0[:6], rtol=1e-9)
    assert 0.0 < np.max(np.abs(fx[:5] / f0[:5] - 1)) < 0.15


def test_order2_highest_at_mid_stroke(table2):
    # Table 2: 134.54 / 151.25 / 135.08 Hz (z = 0 / 275 / 550 mm), 12 % higher at mid-stroke; the knee's
    # tracked branch 116.2 / 136.8 / 124.9 Hz (docs/gantry.md)
    f = {z: table2[(z, 2)]["model_hz"] for z in (0.0, 275.0, 550.0)}
    assert f[275.0] > 1.05 * f[0.0] and f[275.0] > 1.05 * f[550.0]


@pytest.mark.xfail(strict=True, reason="order 5 (Table 2: 288.0 / 280.9 / 293.5 Hz, lowest at mid-stroke) comes "
                   "out 297.6 / 276.5 / 273.7 Hz on the knee set (ram X translation u2 with the beam's phi1y and the "
                   "ram yaw phi2z), falling along the stroke, docs/gantry.md")
def test_order5_lowest_at_mid_stroke(table2):
    f = {z: table2[(z, 5)]["model_hz"] for z in (0.0, 275.0, 550.0)}
    assert f[275.0] < f[0.0] and f[275.0] < f[550.0]


def _run(plant, x0, u_fn, h, T):
    x = x0.copy()
    for k in range(int(round(T / h))):
        x = plant.step(x, u_fn(k * h), h)
    return x


def test_integrator_against_solve_ivp_and_step_halving(cfg):
    plant = GantryPlant(cfg.plant, cfg.drives)
    x0 = plant.initial_state()
    # piecewise-constant voltages (held over 2 ms, a multiple of every step below)
    def u_fn(t):
        k = int(t / 2e-3 + 1e-9)
        return np.array([20.0 * math.sin(0.3 * k), 30.0 * math.cos(0.2 * k), 15.0]) if k < 20 else np.zeros(3)
    T = 0.06
    tcp = lambda x: plant.S.A(3, x[0:3]) @ x[3:21]
    ref = [x0.copy()]
    for k in range(int(round(T / 2e-3))):
        u = u_fn(k * 2e-3)
        sol = solve_ivp(lambda t, x: plant.derivatives(x, u), (0, 2e-3), ref[-1], method="DOP853",
                        rtol=1e-10, atol=1e-13)
        ref.append(sol.y[:, -1])
    # the TCP structural deviation error over the run (every 2 ms) relative to the run's peak deviation
    # (41.7 µm; the bench's measure, bench/gantry_plant.py): the end state alone rings at 4.9 µm with the
    # stiff X joint, where the tabulated carriages' floor of ~0.1 µm, the same at h = 1, 0.5, 0.25 ms, is 2 %
    scale = max(np.max(np.abs(tcp(x))) for x in ref)

    def run_error(h: float) -> tuple[float, np.ndarray]:
        pl, x, n, err = GantryPlant(cfg.plant, cfg.drives), x0.copy(), int(round(2e-3 / h)), 0.0
        for k in range(int(round(T / h))):
            x = pl.step(x, u_fn(k * h), h)
            if (k + 1) % n == 0:
                err = max(err, float(np.max(np.abs(tcp(x) - tcp(ref[(k + 1) // n])))))
        return err / scale, x
    e1, x1 = run_error(1e-3)
    e2, _ = run_error(5e-4)
    assert e1 < 0.01 and e2 < 0.01
    assert np.max(np.abs(x1[0:3] - ref[-1][0:3])) < 1e-3 * np.max(np.abs(ref[-1][0:3]))
    # the error does not grow when the step is halved (the linear part is exact)
    assert e2 <= 1.5 * e1 + 1e-4


def test_signals_and_layout(cfg):
    plant = GantryPlant(cfg.plant, cfg.drives)
    assert len(plant.state_names) == 45 and plant.input_names == ("V_x", "V_y", "V_z")
    x = plant.initial_state()
    s = plant.signals(x, np.zeros(3))
    assert s.axis_position.shape == (3,) and s.load_position.shape == (3,)
    d = plant.tcp_deviation(x, np.array([1e-6, 0.0, 0.0]))
    np.testing.assert_allclose(d["following"], [-1e-6, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(d["total"], d["following"] + d["structural"])


def test_phi_functions_match_the_augmented_exponential(cfg):
    import scipy.linalg
    plant = GantryPlant(cfg.plant, cfg.drives)
    A, _, _ = plant.linear_part(plant._node(plant.initial_state()))
    n, h = 45, 1e-3
    C = np.zeros((3 * n, 3 * n))
    C[0:n, 0:n] = A * h
    C[0:n, n:2 * n] = np.eye(n)
    C[n:2 * n, 2 * n:] = np.eye(n)
    E = scipy.linalg.expm(C)
    for P, ref in zip(phi_functions(A * h), (E[:n, :n], E[:n, n:2 * n], E[:n, 2 * n:])):
        assert np.max(np.abs(P - ref)) < 1e-10 * np.max(np.abs(ref))


def test_tabulated_joint_stiffness_matches_newton(cfg, S):
    St = GantryStructure(cfg.plant, tabulated=True)
    for g, a in (((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), ((0.4, 0.0, 0.3), (4.5, -4.5, 3.0)),
                 ((-0.8, 0.0, 0.55), (-6.0, 6.0, -6.0))):
        K, Kt = S.joint1_stiffness(np.array(g), np.array(a)), St.joint1_stiffness(np.array(g), np.array(a))
        assert np.max(np.abs(Kt - K)) < 5e-3 * np.max(np.abs(K))
        # joints 2 and 3 (ram and headstock guides) from their own tables
        for K, Kt in zip(S.joint_blocks(np.array(g), np.array(a))[1:], St.joint_blocks(np.array(g), np.array(a))[1:]):
            assert np.max(np.abs(Kt - K)) < 5e-3 * np.max(np.abs(K))


def test_guide_loads_of_joints_2_and_3_balance_the_wrench(cfg, S):
    # eqs. (8)-(10) applied to the ram (joint 2) and headstock (joint 3) guides: the carriage
    # loads plus the screw force balance the weight and inertial forces of the bodies they carry
    b, geo = cfg.plant.bodies, cfg.plant.geometry
    g, a = np.array([0.4, 0.0, 0.3]), np.array([4.5, -3.0, 2.0])
    (T2, R2), (T3, R3) = S._joint_loads_direct(g, a)[1:]
    G = 9.81
    m34 = b.m3 + b.m4
    # joint 2: lateral Z carries weight + Z inertia of ram, headstock, tool; normal Y the Y inertia
    assert np.sum(T2) == pytest.approx(-(b.m2 * G + m34 * (G + a[2])))
    assert -np.sum(R2) == pytest.approx(-(b.m2 + m34) * a[1])
    # the headstock's weight hangs c2 in front of the ram guides: top carriages pulled, bottom pressed
    Rw = S._joint_loads_direct(g, np.zeros(3))[1][1]
    top = S.car2[:, 2] > 0
    assert np.allclose(Rw[top], -Rw[~top]) and np.all(Rw[~top] * Rw[top] < 0)
    assert np.sum(np.abs(Rw)) * 0.5 * geo.a2 == pytest.approx(m34 * G * geo.c2, rel=1e-9)
    # joint 3: lateral X carries the X inertia of headstock and tool, its Z force goes to the screw
    assert np.sum(T3) == pytest.approx(-m34 * a[0])
    assert -np.sum(R3) == pytest.approx(-m34 * a[1])
    # the fast bilinear form equals the statics
    L = S.all_carriage_loads(g, a)
    for i, (T, R) in enumerate(S._joint_loads_direct(g, a)):
        np.testing.assert_allclose(L[i, 0], T, atol=1e-6)
        np.testing.assert_allclose(L[i, 1], R, atol=1e-6)


def test_remainder_reproduces_the_full_model_inside_a_bin(cfg):
    # the per-bin linearisation plus the remainder equals f(x) to second order in the bin size
    plant = GantryPlant(cfg.plant, cfg.drives)
    rng = np.random.default_rng(3)
    x = plant.initial_state()
    x[0], x[2] = 0.307, 0.214
    x[21:24] = (0.2, -0.1, 0.3)
    x[3:21] = rng.normal(size=18) * 1e-6
    x[24:42] = rng.normal(size=18) * 1e-4
    x[42:45] = (12.0, -20.0, 8.0)
    u = np.array([20.0, -10.0, 5.0])
    node = plant._node(x)
    A, B, c = plant.linear_part(node)
    approx = A @ x + B @ u + c
    approx[21:42] += plant._remainder(x, plant.bin_operator(node))
    f = plant.derivatives(x, u)
    assert np.max(np.abs(approx - f)[21:42]) < 1e-3 * np.max(np.abs(f[21:42]))


def test_closed_loop_cascade_follows_the_paper_profile(cfg):
    # X move of Section 5 (accelerate 0.5-0.6 s, cruise) under the cascade P/PI controllers at
    # 1 kHz, plant stepped at 1 ms: the commanded axis follows, the others hold, and the
    # bins of the exact discretisation stay few (the speed of the plant rests on that)
    p = dataclasses.replace(cfg.plant, x_initial=0.4)
    plant = GantryPlant(p, cfg.drives)
    T = 1e-3
    ctrl = [CascadeController(cfg.drives.axis(j).controller, cfg.drives.axis(j).h, T, R=cfg.drives.axis(j).R,
                              k_e=cfg.drives.axis(j).k_e, i_max=cfg.drives.axis(j).i_max) for j in range(3)]
    prof = PaperSpeedProfile(start=0.4)
    x = plant.initial_state()
    fe, tcp = [], []
    for k in range(int(0.75 / T)):
        t = k * T
        ref = [prof.sample(t)[0:2], (0.0, 0.0), (0.0, 0.0)]
        u = np.array([ctrl[j].update(ref[j][0], ref[j][1], float(x[j]), float(x[21 + j] / plant.h_s[j])).voltage
                      for j in range(3)])
        x = plant.step(x, u, T)
        fe.append(prof.sample(t + T)[0] - x[0])
        tcp.append(plant.tcp_deviation(x, np.array([prof.sample(t + T)[0], 0.0, 0.0]))["structural"])
    fe, tcp = np.array(fe), np.array(tcp)
    assert abs(x[21] - 0.3) < 0.01                       # cruising at 18 m/min
    # following error (kv = 2000 1/min, k_FF = 1, PI velocity loop): mm in the ramp, decaying in cruise
    assert np.max(np.abs(fe)) < 5e-3 and abs(fe[-1]) < 0.2 * np.max(np.abs(fe))
    assert np.max(np.abs(x[[1, 2]])) < 5e-6              # Y and Z held by their loops
    assert 1e-6 < np.max(np.abs(tcp[:, 0])) < 1e-3       # X acceleration deflects the TCP in X
    assert len(plant._ops) < 30


def _quasi_static_sum(S, g, j, offset: bool) -> np.ndarray:
    """TCP deflection [µm] under +4.5 and -4.5 m/s² along axis j, summed (the part in g̈²)."""
    M = S.mass(g)
    out = np.zeros(3)
    for a_j in (4.5, -4.5):
        a = np.zeros(3)
        a[j] = a_j
        K = S.joint_stiffness(g, a) + S.k_inertial(g, a, False)[3:]
        f = -M[3:, j] * a_j - (S.joint_offset(g, a, False) if offset else 0.0)
        out += S.A(3, g) @ np.linalg.solve(K, f) * 1e6
    return out


def _fully_exact_sum(S, g, j) -> np.ndarray:
    """The same from the nonlinear static equilibrium of all twelve carriages' Hertz forces."""
    M = S.mass(g)
    qw = S.gravity_sag(g)
    fw = S.gravity_force(g)[3:]
    out = np.zeros(3)
    for a_j in (4.5, -4.5):
        a = np.zeros(3)
        a[j] = a_j
        Kin = S.k_inertial(g, a, False)[3:]
        q = qw.copy()
        for _ in range(30):
            F, Kt = S.exact_joint_force(q)
            dq = np.linalg.solve(Kt + Kin, fw - M[3:, j] * a_j - F - Kin @ (q - qw))
            q += dq
            if np.max(np.abs(dq)) < 1e-12 * np.max(np.abs(q)):
                break
        out += S.A(3, g) @ (q - qw) * 1e6
    return out


def test_guide_contact_by_the_exact_hertz_force(S):
    # eqs. (6)-(10): each carriage carries its load by its Hertz force, δ = K_n Q^(2/3) inverted per
    # carriage (joint_offset), not by the loaded-state stiffness times the whole deflection, which
    # doubles the part of the deviation in g̈² (the sum of +4.5 and -4.5 m/s², peak of Section 5)
    g = np.array([0.4, 0.0, 0.0])
    for j in range(3):
        exact = _fully_exact_sum(S, g, j)
        model = _quasi_static_sum(S, g, j, offset=True)
        tangent = _quasi_static_sum(S, g, j, offset=False)
        for c in range(3):
            if abs(exact[c]) < 0.5:
                # µm: a small g̈² part (the X acceleration's 0.35 / 0.31 µm in Y / Z with the stiff X joint
                # of the knee set) is met absolutely: the rigid-plate sharing of the loads differs from the
                # stiffness sharing of the indeterminate equilibrium by a few hundredths of a µm
                assert abs(model[c] - exact[c]) < 0.05, (j, c, model, exact)
                continue
            # the model (Hertz force at the quasi-static loads of eqs. 8-10, rigid-plate sharing)
            # against the statically indeterminate equilibrium of the twelve carriages
            assert model[c] == pytest.approx(exact[c], rel=0.08), (j, c, model, exact)
            # the tangent formulation overshoots (doubles the guide part; the inertial K(g̈) part is alike)
            assert abs(tangent[c]) - abs(exact[c]) > 0.1 * abs(exact[c]), (j, c, tangent, exact)


def test_tangent_stiffness_is_the_derivative_of_the_exact_force(S):
    # the closed-form stiffness of eq. (7) stays the derivative of the exact force: the modal
    # analysis uses it; at the weight-loaded state it is the tangent of the exact joint force
    g = np.array([0.4, 0.0, 0.275])
    qw = S.gravity_sag(g)
    F0, K = S.exact_joint_force(qw)
    h = 1e-9
    Kfd = np.empty_like(K)
    for i in range(18):
        e = np.zeros(18)
        e[i] = h
        Kfd[:, i] = (S.exact_joint_force(qw + e)[0] - S.exact_joint_force(qw - e)[0]) / (2 * h)
    assert np.max(np.abs(Kfd - K)) < 1e-5 * np.max(np.abs(K))
    # and the plant's stiffness at the loads of eqs. (8)-(10) is that tangent to a few per cent
    # (the loads are shared as by a rigid plate; the exact equilibrium shares them by stiffness)
    Kl = S.joint_stiffness(g, np.zeros(3))
    for c in S.cols:
        blk = np.ix_(c, c)
        assert np.max(np.abs(Kl[blk] - K[blk])) < 0.1 * np.max(np.abs(K[blk]))


def test_gravity_sag_is_the_static_solution_at_the_configuration(S):
    # Section 5.2, "the static deformation error of the system": the static solution with the
    # exact Hertz forces at the current configuration, position-dependent
    sag = {}
    for z in (0.0, 0.12, 0.275):
        g = np.array([0.4, 0.0, z])
        qw = S.gravity_sag(g)
        F, _ = S.exact_joint_force(qw)
        np.testing.assert_allclose(F, S.gravity_force(g)[3:], atol=1e-6 * np.max(np.abs(F)))
        sag[z] = S.A(3, g) @ qw * 1e6
    assert sag[0.0][2] < -10.0                       # the TCP sinks under the weight (µm)
    assert abs(sag[0.12][1] - sag[0.0][1]) > 1.0     # and its Y sag changes along the Z stroke


def test_modal_damping_is_the_papers_light_damping(cfg):
    # Section 5.1/5.2: after acceleration and braking "a period of vibration ... will continue for some
    # seconds": the first modes' damping ratio 0.002-0.005 (decay to 5 % in 1.5-3.8 s at 50 Hz)
    for z in (0.0, 0.275, 0.55):
        f, zeta = modal_damping(cfg.plant, (0.0, 0.0, z))
        first = slice(0, 3)                         # the three lowest modes (45-62 Hz)
        assert np.all((zeta[first] >= 0.002) & (zeta[first] <= 0.005)), (z, f[first], zeta[first])


#: the Table-2 end of the Pareto front (docs/gantry.md, "One parameter set for Table 2 and the coupling"):
#: identify_gantry(coupling_weight=0.0, seed=1) from the shipped file, Table 2 alone by tracked branch
TABLE2_END_SET = {
    "drive_stiffness.k_y": 6.52975e8, "drive_stiffness.k_x": 2.39526e9, "drive_stiffness.k_z": 1.09847e8,
    "geometry.a2": 0.268427, "geometry.s2": 0.826571, "geometry.a3": 0.248798, "geometry.s3": 0.867839,
    "geometry.H1": 0.303431, "guides.joint1.preload_ratio": 0.0648637, "guides.joint2.preload_ratio": 0.0834136,
    "guides.joint3.preload_ratio": 0.0582954, "geometry.H2": 0.338434, "geometry.zY": -0.0530917,
    "geometry.z3c": 0.236227,
}


def test_table2_end_of_the_front_meets_table2_not_the_coupling(cfg):
    # all 13 entries of Table 2 ("Test") within 5.5 % by tracked branch, order 2 highest at mid-stroke
    # (134.54 / 151.25 / 135.08 Hz) ...
    from feed_axis_sim.analysis.gantry_identify import coupling_estimate, with_values
    from feed_axis_sim.analysis.gantry_table2 import table2_residuals
    p = with_values(cfg.plant, TABLE2_END_SET)
    t2 = {(r["z_mm"], r["order"]): r for r in table2_residuals(p)}
    assert len(t2) == 13 and all(abs(r["residual_pct"]) < 5.5 for r in t2.values()), t2
    f2 = [t2[(z, 2)]["model_hz"] for z in (0.0, 275.0, 550.0)]
    assert f2[1] > 1.05 * f2[0] and f2[1] > 1.05 * f2[2]
    # ... and its order 1 is the ram nodding on joint 2 with the headstock on the Z screw, which leaves the
    # Y move's nodding deviation at a tenth of the paper's 38 µm (Section 5.1) and Z -> Y above 1.5 x 25 µm
    est = coupling_estimate(p)
    assert est["Y -> Z"] < 38.0 / 5.0 and est["Z -> Y"] > 1.5 * 25.0


#: the knee of the Pareto front (docs/gantry.md, "One parameter set"): identify_gantry(coupling_weight=1.0, seed=2)
#: from the shipped file, the best of `feed-axis-sim identify gantry --restarts 2 --seed 1`
KNEE_SET = {
    "drive_stiffness.k_y": 4.97163e8, "drive_stiffness.k_x": 2.20662e9, "drive_stiffness.k_z": 2.35481e8,
    "geometry.a2": 0.59577, "geometry.s2": 0.762474, "geometry.a3": 0.350881, "geometry.s3": 0.817433,
    "geometry.H1": 0.453792, "guides.joint1.preload_ratio": 0.0448025, "guides.joint2.preload_ratio": 0.0338485,
    "guides.joint3.preload_ratio": 0.107027, "geometry.H2": 0.223009, "geometry.zY": -0.0991275,
    "geometry.z3c": 0.200367,
}


def test_knee_of_the_front_trades_table2_for_the_coupling(cfg):
    # the knee's figures on both: Table 2 by tracked branch within 13.7 % (order 2 at z = 0, -13.66 %), order 2
    # still highest at mid-stroke; its coupling estimates (quasi-static x dynamic ratio) near the paper's
    # 38 / 25 / 2.8 µm, where the full study at the corners then finds Y -> Z 23.3-25.9 µm (docs/gantry.md)
    from feed_axis_sim.analysis.gantry_identify import coupling_estimate, with_values
    from feed_axis_sim.analysis.gantry_table2 import table2_residuals
    p = with_values(cfg.plant, KNEE_SET)
    t2 = {(r["z_mm"], r["order"]): r for r in table2_residuals(p)}
    err = [abs(r["residual_pct"]) for r in t2.values()]
    assert len(t2) == 13 and 5.5 < max(err) < 13.7 and sum(e < 5.5 for e in err) == 4, t2
    f2 = [t2[(z, 2)]["model_hz"] for z in (0.0, 275.0, 550.0)]
    assert f2[1] > 1.05 * f2[0] and f2[1] > 1.05 * f2[2]
    est = coupling_estimate(p)
    assert 30.0 < est["Y -> Z"] < 38.0 and 25.0 < est["Z -> Y"] < 32.0 and 1.5 < est["Y -> X"] < 2.8
