"""Studies of the servo axis of seed paper 000: modes (Fig. 9), support stiffness (Fig. 10),
FRF (Fig. 7), kv sweep and cost function (Fig. 11, Table 1, eq. 22)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from feed_axis_sim.analysis import servo_studies as S
from feed_axis_sim.models.ballscrew_axis import SPRING_NAMES
from feed_axis_sim.params import parse_run_config, set_by_name
from feed_axis_sim.sim.machines import build_machine
from feed_axis_sim.sim.schedule import run_batch


def _with(cfg, **sets):
    m = cfg.sections
    for k, v in sets.items():
        m = set_by_name(m, k.replace("__", "."), v)
    return parse_run_config(m, cfg.source)


@pytest.fixture(scope="module")
def sweep(servo_cfg):
    return S.study_kv_sweep(servo_cfg)


@pytest.fixture(scope="module")
def sweep_ff097(servo_cfg):
    # a velocity feed-forward slightly below 1: the shape of Table 1 (docs/servo_axis.md)
    return S.study_kv_sweep(_with(servo_cfg, controller__k_FF=0.97))


@pytest.fixture(scope="module")
def frf(servo_cfg):
    return S.study_frf(servo_cfg)


# --- eq. (22) and Table 1 ---------------------------------------------------------------------

def _rounding_bound(tab: np.ndarray) -> np.ndarray:
    """First-order bound on |ΔC| per row from the table's printing (err 1 µm, τ 1 ms, energy 1 J)."""
    half = {1: 0.5, 2: 0.0005, 3: 0.0005}
    c0 = S.cost_function(tab[:, 1], tab[:, 3], tab[:, 2])
    bound = np.zeros(len(tab))
    for col, d in half.items():
        for i in range(len(tab)):
            t = tab.copy()
            t[i, col] += d
            bound += np.abs(S.cost_function(t[:, 1], t[:, 3], t[:, 2]) - c0)
    return bound


ROWS_OK = [r for r in S.TABLE1 if r[0] != 2500]


def test_cost_function_is_eq22_on_the_tables_own_columns():
    tab = np.array(S.TABLE1)
    c = S.cost_function(tab[:, 1], tab[:, 3], tab[:, 2])
    # the paper's optimum and its printed value
    assert S.TABLE1[int(np.argmin(c))][0] == 2725
    assert round(float(c[8]), 3) == -1.648
    # the extremes of eq. (22): the worst row (625: largest error, least energy) gives
    # 1 - 1 - τ_min/τ, exactly
    assert c[0] == pytest.approx(1.0 - 1.0 - 1.319 / 1.548, abs=1e-15)
    # every printed C within the propagated printing precision of its inputs (+ its own half unit)
    bound = _rounding_bound(tab) + 0.0005
    ok = np.array([r[0] != 2500 for r in S.TABLE1])
    assert np.all(np.abs(c - tab[:, 4])[ok] <= bound[ok])
    # and seven rows to the last printed digit
    assert sum(round(float(ci), 3) == r[4] for ci, r in zip(c, S.TABLE1)) >= 7


@pytest.mark.xfail(strict=True, reason="Table 1 row kv = 2500 repeats τ and energy of the 2725 row "
                   "(misprint): its printed C needs τ ≈ 1.336 s, E ≈ 4.41 kJ")
def test_table1_row_2500_is_consistent():
    tab = np.array(S.TABLE1)
    c = S.cost_function(tab[:, 1], tab[:, 3], tab[:, 2])
    i = S.TABLE1_KV_PER_MIN.index(2500)
    assert abs(c[i] - tab[i, 4]) <= _rounding_bound(tab)[i] + 0.0005


def test_paper_rows_carry_the_recomputed_cost(sweep):
    pr = sweep["paper_rows"]
    assert [r["kv_per_min"] for r in pr] == list(S.TABLE1_KV_PER_MIN)
    assert sweep["paper_optimal_kv_per_min"] == 2725.0
    assert all(abs(r["cost"] - r["cost_printed"]) < 0.0025 for r in pr)


# --- kv sweep ---------------------------------------------------------------------------------

def _col(res, key):
    return np.array([r[key] for r in res["rows"]])


def test_kv_sweep_json_and_definitions(sweep):
    assert set(sweep) >= {"rows", "optimal_kv_per_min", "paper_rows", "definitions", "sweep_wall_time_s"}
    assert [r["kv_per_min"] for r in sweep["rows"]] == list(S.TABLE1_KV_PER_MIN)
    for r in sweep["rows"]:
        assert set(r) >= {"kv_per_min", "error_um", "tau_s", "energy_kj", "cost"}
    json.dumps(sweep)
    # the cost column is eq. (22) of the sweep's own columns
    c = S.cost_function(_col(sweep, "error_um"), _col(sweep, "energy_kj"), _col(sweep, "tau_s"))
    np.testing.assert_allclose(_col(sweep, "cost"), c, rtol=0, atol=1e-12)
    assert sweep["optimal_kv_per_min"] == sweep["rows"][int(np.argmin(c))]["kv_per_min"]


def test_energy_rises_and_tau_falls_with_kv(sweep_ff097):
    # Fig. 11: "better performance in terms of axis precision and time response involves
    # higher energy consumption per cycle"
    # (k_FF = 0.97: energy up 0.5 % from 625 to 5125 1/min, then flat: it falls by < 0.002 %)
    E, tau = _col(sweep_ff097, "energy_kj"), _col(sweep_ff097, "tau_s")
    assert E[-1] > 1.003 * E[0] and np.all(np.diff(E) > -2e-5 * E[0])
    assert np.all(np.diff(E[:17]) > 0)
    assert np.all(np.diff(tau) <= 1e-6) and tau[0] - tau[-1] > 2e-3


@pytest.mark.slow
def test_energy_rises_and_tau_falls_with_kv_without_feedforward(servo_cfg):
    res = S.study_kv_sweep(_with(servo_cfg, controller__k_FF=0.0))
    E, tau = _col(res, "energy_kj"), _col(res, "tau_s")
    assert np.all(np.diff(E) > 0) and E[-1] / E[0] > 1.1
    assert np.all(np.diff(tau) < 0) and tau[0] - tau[-1] > 0.15


def test_full_feedforward_makes_energy_and_tau_nearly_independent_of_kv(sweep):
    # the shipped k_FF = 1: kv corrects only a residual, the motion is the setpoint's
    E, tau, err = _col(sweep, "energy_kj"), _col(sweep, "tau_s"), _col(sweep, "error_um")
    assert np.ptp(E) / E.mean() < 0.01 and np.ptp(tau) < 3e-3
    assert np.all(np.diff(err) < 0)                       # the error falls with kv throughout
    assert sweep["optimal_kv_per_min"] == S.TABLE1_KV_PER_MIN[-1]   # so C's minimum is at the edge


def test_cost_minimum_is_interior(sweep_ff097):
    c = _col(sweep_ff097, "cost")
    i = int(np.argmin(c))
    assert 0 < i < len(c) - 1
    assert c[i] < c[0] - 0.5 and c[i] < c[-1] - 0.01
    # where the signed error crosses zero, as in Table 1 (5 µm at the optimum)
    s = _col(sweep_ff097, "error_signed_um")
    assert s[0] > 0 > s[-1] and abs(s[i]) < 10.0


@pytest.mark.xfail(strict=True, reason="shipped k_FF = 1: error falls monotonically with kv, "
                   "C is smallest at the largest kv (docs/servo_axis.md)")
def test_cost_minimum_is_interior_with_the_shipped_controller(sweep):
    c = _col(sweep, "cost")
    assert 0 < int(np.argmin(c)) < len(c) - 1


#: gain sets of the R-row check: kv [1/min] and k_FF [-] per row
ROWS_KV_FF = ((625.0, 1.0), (1825.0, 0.97), (6025.0, 0.77))


def test_each_row_of_the_r_row_loop_equals_a_scalar_batch_run(servo_cfg, sweep):
    # the dwell, the start of the move and its arrival at the end of stroke (1.145 s)
    short = _with(servo_cfg, duration=1.2)
    base = S.servo_machine(short)
    N = int(round(base.duration * base.cfg.rates.control_hz))
    xs, vs = S.cycle_setpoints(base, N)
    kv, k_ff = (np.array(c) for c in zip(*ROWS_KV_FF))
    run = S.run_closed_loop_many(base, kv, xs, vs, k_FF=k_ff)
    for r, (kv_r, ff_r) in enumerate(ROWS_KV_FF):
        ref = run_batch(build_machine(_with(short, controller__kv_per_min=kv_r, controller__k_FF=ff_r)))
        X = ref.states()
        V = np.array([c.voltage[0] for c in ref.records["command"]])
        E = ref.records["state"][-1].energy_motoring[0]
        # each row runs the R = 1 kernels' arithmetic in their order: 1e-12 of a signal's range
        # is last-bit round-off only (one ulp in the initial angles moves dx0/dt by 2e-9 of it)
        span = np.ptp(X, axis=0)
        assert np.all(np.abs(run.x[:, r, :] - X) <= 1e-12 * span)
        assert np.all(np.abs(run.V[:, r] - V) <= 1e-12 * np.ptp(V))
        # the energy of the first N - 1 periods, the batch run's last state record
        assert run.motoring_energy(N - 1)[r] == pytest.approx(E, rel=1e-12)
    # the sweep's own row for a kv is the same run
    row = next(r for r in sweep["rows"] if r["kv_per_min"] == 6025.0)
    X = run_batch(build_machine(_with(short, controller__kv_per_min=6025.0))).states()
    t0, dur, _, x_end = base.cycle.moves()[0]
    k_arr = int(round((t0 + dur) * base.cfg.rates.control_hz))
    assert row["error_signed_um"] == pytest.approx((x_end - X[k_arr, 5]) * 1e6, abs=1e-6)


# --- modes and stiffness ----------------------------------------------------------------------

def test_modal_json(servo_cfg):
    res = S.study_modal(servo_cfg)
    assert set(res) >= {"frequencies_hz", "first_hz", "modal_deformation"}
    assert res["first_hz"] == pytest.approx(152.0, rel=0.01)
    assert len(res["frequencies_hz"]) == 5 and res["frequencies_hz"][0] == res["first_hz"]
    assert set(res["modal_deformation"]) == set(SPRING_NAMES)
    d = res["modal_deformation"]
    assert max(d, key=d.get) == "d0A" and all(v <= 0.5 for k, v in d.items() if k != "d0A")
    json.dumps(res)


def test_f1_rises_with_k0A_and_k0A_is_the_most_sensitive(servo_cfg):
    res = S.study_support_stiffness(servo_cfg)
    assert set(res) >= {"rows", "span_hz"}
    assert all(set(r) >= {"parameter", "scale", "first_hz"} for r in res["rows"])
    for name in ("k0A", "screw.k_S_A"):
        f = [r["first_hz"] for r in res["rows"] if r["parameter"] == name]
        assert len(f) == 11 and np.all(np.diff(f) > 0)
        assert f[5] == pytest.approx(152.0, rel=0.01)
    assert res["most_sensitive_spring"] == "k0A"
    assert res["most_sensitive_parameter"] == "screw.k_S_A"
    span = res["span_hz"]
    # Fig. 9/10: the support's deformation at least doubles the others, so does its effect
    assert span["k0A"] > 2 * max(span[n] for n in S.LUMPED_SPRINGS if n != "k0A")
    json.dumps(res)


# --- FRF --------------------------------------------------------------------------------------

FRF_KEYS = {"freq_hz", "magnitude_db", "phase_deg", "analytic_magnitude_db", "coherence", "analytic_phase_deg"}


def test_frf_json_shape(frf):
    assert set(frf) >= FRF_KEYS
    n = len(frf["freq_hz"])
    assert all(len(frf[k]) == n for k in FRF_KEYS)
    assert frf["freq_hz"][0] > 0 and frf["freq_hz"][-1] == pytest.approx(500.0)
    assert frf["saturated_fraction"] == 0.0               # the measurement stays linear in the drive
    json.dumps(frf)


def test_frf_agrees_with_the_analytic_frf_below_the_first_resonance(frf):
    # full plant (Stribeck friction, which the analytic model leaves out): below f1 / 2 where
    # γ² > 0.9, within 2 dB and 10 deg (measured: 1.5 dB, 7.4 deg; friction damps the loop)
    f = np.array(frf["freq_hz"])
    coh = np.array(frf["coherence"])
    sel = (f < 0.5 * frf["first_hz"]) & (coh > 0.9)
    assert sel.sum() > 0.9 * (f < 0.5 * frf["first_hz"]).sum()
    dm = np.abs(np.array(frf["magnitude_db"]) - np.array(frf["analytic_magnitude_db"]))[sel]
    dp = np.abs(np.array(frf["phase_deg"]) - np.array(frf["analytic_phase_deg"]))[sel]
    assert dm.max() < 2.0 and dp.max() < 10.0
    # the closed loop passes the setpoint at low frequency
    assert abs(frf["magnitude_db"][0]) < 0.5


def test_frictionless_frf_equals_the_analytic_frf_to_the_nyquist_frequency(servo_cfg):
    # without friction the plant is linear: estimator and sampled-data model must coincide
    res = S.study_frf(_with(servo_cfg, plant__friction__model="none"))
    f = np.array(res["freq_hz"])
    sel = (np.array(res["coherence"]) > 0.99) & (f < 450.0)
    assert sel.sum() > 0.95 * (f < 450.0).sum()
    dm = np.abs(np.array(res["magnitude_db"]) - np.array(res["analytic_magnitude_db"]))[sel]
    dp = np.abs(np.array(res["phase_deg"]) - np.array(res["analytic_phase_deg"]))[sel]
    assert dm.max() < 0.3 and dp.max() < 2.0
    # and the resonance of the first mode shows in the slide's response near f1
    f3 = f[int(np.argmax(res["analytic_slide_magnitude_db"]))]
    assert abs(f3 - res["first_hz"]) < 10.0


# --- plots ------------------------------------------------------------------------------------

def _image_stats(fig_path):
    from matplotlib import image
    img = image.imread(fig_path)
    return img.shape, float(np.std(img[..., :3]))


def test_plots_are_written_with_their_data(servo_cfg, sweep, frf, tmp_path, monkeypatch):
    import matplotlib.figure
    saved = []
    real_savefig = matplotlib.figure.Figure.savefig

    def spy(self, path, *a, **kw):
        saved.append((str(path), self))
        return real_savefig(self, path, *a, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    paths = [S.plot_modal(S.study_modal(servo_cfg), str(tmp_path / "modal.png")),
             S.plot_support_stiffness(S.study_support_stiffness(servo_cfg), str(tmp_path / "k.png")),
             S.plot_frf(frf, str(tmp_path / "frf.png")),
             S.plot_kv_sweep(sweep, str(tmp_path / "kv.png"))]
    assert [p for p, _ in saved] == paths
    for p in paths:
        shape, spread = _image_stats(p)
        assert shape[0] > 300 and spread > 0.05          # an image with content, not a blank canvas
    figs = {p: f for p, f in saved}
    # modal: the five bars of Fig. 9 with the deformations, and the six-DOF mode shape
    ax0, ax1 = figs[paths[0]].axes
    heights = [b.get_height() for b in ax0.patches]
    assert len(heights) == 5 and max(heights) == 1.0
    assert len(ax1.lines[0].get_ydata()) == 6
    # stiffness: f1 vs k0A rising, 11 points
    y = figs[paths[1]].axes[0].lines[0].get_ydata()
    assert len(y) == 11 and np.all(np.diff(y) > 0)
    # FRF: measured and analytic magnitude over the frequency grid
    a = figs[paths[2]].axes[0]
    np.testing.assert_allclose(a.lines[0].get_ydata(), frf["magnitude_db"])
    np.testing.assert_allclose(a.lines[1].get_ydata(), frf["analytic_magnitude_db"])
    # kv sweep: the cost column of the model on the cost axes
    cost_ax = [ax for ax in figs[paths[3]].axes if "cost" in ax.get_ylabel()][0]
    np.testing.assert_allclose(cost_ax.lines[0].get_ydata(), [r["cost"] for r in sweep["rows"]])


def test_studies_registry_writes_plots_into_plot_dir(servo_cfg, tmp_path):
    assert set(S.STUDIES) == {"servo-modal", "servo-support-stiffness", "servo-frf", "servo-kv-sweep"}
    for name in ("servo-modal", "servo-support-stiffness"):
        res = S.STUDIES[name](servo_cfg, str(tmp_path))
        assert res["plots"] and all((tmp_path / p.split("/")[-1]).stat().st_size > 10_000 for p in res["plots"])


# --- the loop under transport delay (realtime) ------------------------------------------------

def _hunting_um(machine, delay: int, k_p: float, k_i: float, seconds: float = 3.0) -> float:
    """Peak |x - x_set| [um] over the last second of a 10 um position step at standstill,
    the full nonlinear plant (friction included), with command k applied over period k + delay."""
    import dataclasses
    from feed_axis_sim.basics.records import SetpointSample
    plant, ctrl = machine.plant_stage(), machine.controller_stage()
    ctrl.set_gains(dataclasses.replace(ctrl.ctrl.gains, k_p=k_p, k_i=k_i))
    hz = machine.cfg.rates.control_hz
    x, u = plant.initial_state(), np.zeros(plant.n_inputs)
    x0 = float(plant.observe(x, u, 0, hz).axis_position[0])
    cmds, err = [], []
    for k in range(int(seconds * hz)):
        st = plant.observe(x, u, k, hz)
        x_set = x0 + 10e-6
        cmds.append(ctrl.update(SetpointSample(st.stamp_ns, k, ("x",), (x_set,), (0.0,), (0.0,)), st))
        cmd = cmds[k - delay] if k >= delay else dataclasses.replace(cmds[k], voltage=(0.0,))
        x = plant.advance(x, cmd)
        u = np.asarray(cmd.voltage)
        err.append(float(st.axis_position[0]) - x_set)
    return float(np.max(np.abs(err[-hz:]))) * 1e6


def test_the_shipped_velocity_loop_has_no_margin_for_a_period_of_transport_delay(servo_cfg):
    """Lockstep and batch apply command k over period k: the shipped cascade (k_p 6 V s/rad,
    k_i 400 V/rad) is stable there for every kv of Table 1. One period later, as a realtime
    suite's round trip across processes often is, the motor-side torsional mode goes
    unstable: the linearised loop's spectral radius exceeds 1, and the nonlinear plant hunts
    at standstill (a limit cycle that friction bounds). k_p 1.5, k_i 100 (the same 15 ms
    integral time) keep a margin for delays of 0 to 4 periods: the gains of the realtime cell
    tests (test/nodes/test_cell_interfaces.py)."""
    m = build_machine(servo_cfg)
    for kv in S.TABLE1_KV_PER_MIN:
        assert S.loop_spectral_radius(m, 0, kv_per_min=kv) < 0.99
    assert S.loop_spectral_radius(m, 1) > 1.1
    assert all(S.loop_spectral_radius(m, d, k_p=1.5, k_i=100.0) < 0.98 for d in range(5))
    assert _hunting_um(m, 0, 6.0, 400.0) < 0.1           # settled on the step
    assert _hunting_um(m, 1, 6.0, 400.0) > 30.0          # hunts (73 um), bounded by friction
    assert _hunting_um(m, 1, 1.5, 100.0) < 0.1
    assert _hunting_um(m, 3, 1.5, 100.0) < 0.1
