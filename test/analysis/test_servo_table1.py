"""Table 1 of seed paper 000 (Section 7, Fig. 11, eq. 22) against the identified reference cycle
and feed-forward (config/servo_axis_table1.yaml, `feed-axis-sim identify servo-table1`).

The full identification takes minutes; these tests evaluate the shipped file (one batch of the
19 rows) and check the identification's machinery on a short run.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from feed_axis_sim.analysis import servo_studies as S
from feed_axis_sim.analysis import servo_table1 as T
from feed_axis_sim.analysis import studies
from feed_axis_sim.params import load_parameter_file, load_run_config

ROOT = Path(__file__).resolve().parents[2]
TABLE1_FILE = ROOT / "config" / "servo_axis_table1.yaml"

#: RMS of the scaled residuals of the shipped file, measured when identify wrote it
RMS_FIT, RMS_VALIDATION = 0.0912, 0.0946
#: Table 1's trends (the paper's columns): τ 1.548 -> 1.319 s, energy 2.948 -> 4.558 kJ
PAPER_TAU_DROP = (1.548 - 1.319) / 1.548          # 14.8 %
PAPER_ENERGY_RISE = 4.558 / 2.948 - 1.0           # 54.6 %


@pytest.fixture(scope="module")
def table1_cfg():
    return load_run_config(TABLE1_FILE)


@pytest.fixture(scope="module")
def shipped(table1_cfg):
    """The shipped file's residuals against Table 1, both halves (one evaluation)."""
    return T.table1_fit_at(table1_cfg, T.unknowns_of(table1_cfg))


@pytest.fixture(scope="module")
def sweep(table1_cfg):
    return S.study_kv_sweep(table1_cfg)


def _col(res, key):
    return np.array([r[key] for r in res["rows"]])


# --- the rows and their halves -----------------------------------------------------------------

def test_rows_halves_and_the_misprinted_row():
    # Table 1 has 20 rows; kv = 2500 repeats τ and energy of 2725 (1.334 s, 4.427 kJ) and is
    # left out of both halves
    assert len(S.TABLE1) == 20 and len(T.ROWS) == 19
    assert T.MISPRINTED_KV not in T.FIT_KV + T.VALIDATION_KV
    assert set(T.FIT_KV) | set(T.VALIDATION_KV) == set(T.KV) and not set(T.FIT_KV) & set(T.VALIDATION_KV)
    assert T.FIT_KV[:3] == (625.0, 1225.0, 1825.0) and T.VALIDATION_KV[:3] == (925.0, 1525.0, 2125.0)
    # the paper's optimum row validates, it is not fitted
    assert 2725.0 in T.VALIDATION_KV


def test_signed_error_reading_of_table1():
    # |e| of Table 1 with the sign its zero crossing implies: + to 2425 (41 µm), - from 2725
    # (5 µm), the peak -65 µm at 3925
    e = np.array(T.PAPER_SIGNED_ERROR_UM)
    assert np.array_equal(np.abs(e), [r[1] for r in T.ROWS])
    assert np.count_nonzero(np.diff(np.sign(e))) == 1
    assert e[T.KV.index(2425.0)] == 41.0 and e[T.KV.index(2725.0)] == -5.0
    assert e.min() == -65.0 and T.KV[int(np.argmin(e))] == 3925.0
    # second differences smooth with -5 µm at 2725 (-71, -61, -46, -31, -19 µm per 300 1/min)
    i = T.KV.index(1825.0)
    np.testing.assert_array_equal(np.diff(e[i:i + 6]), [-71.0, -61.0, -46.0, -31.0, -19.0])


# --- the definitions (one implementation, servo_studies) ----------------------------------------

def test_definitions_on_a_synthetic_run():
    # τ: first crossing of x_from + 99 % of the travel, interpolated; error at an instant;
    # energy: motoring intervals only (two readings)
    N, sub, h = 4, 2, 0.5e-3
    x3 = np.array([[0.0], [0.25], [0.5], [0.75], [0.995], [1.0], [1.0], [1.0], [1.0]])
    i = np.array([[1.0], [1.0], [1.0], [-1.0], [-1.0], [1.0], [1.0], [1.0], [1.0]])
    V = np.array([[2.0], [2.0], [2.0], [-1.0]])
    x = np.zeros((N, 1, 13))
    x[:, 0, 6] = [1.0, 1.0, -1.0, 1.0]          # motor speed per tick
    # the plant's energy integral (electrical reading): trapezoidal on max(V i, 0) at both ends of each step
    steps = np.repeat(V[:, 0], sub) * i[:, 0][:-1], np.repeat(V[:, 0], sub) * i[:, 0][1:]
    dE = (0.5 * h * (np.clip(steps[0], 0, None) + np.clip(steps[1], 0, None))).reshape(N, sub).sum(axis=1)
    E = np.concatenate([[0.0], np.cumsum(dE)])[:, None]
    run = S.ClosedLoopRun(1e-3, h, x, V, x, x, x, np.zeros((N, 1), bool), x3, i, 0.0, 0.0, 0.0, E[:-1], E[-1])
    tau = run.response_time(0.0, 0.0, 1.0)
    assert tau[0] == pytest.approx(3 * h + h * (0.99 - 0.75) / (0.995 - 0.75), rel=1e-12)
    assert run.slide_error_at(1.25 * h, 1.0)[0] == pytest.approx(1.0 - 0.3125, rel=1e-12)
    e = run.motoring_energy()
    assert e[0] == pytest.approx(0.5 * h * (np.clip(steps[0], 0, None) + np.clip(steps[1], 0, None)).sum())
    # mechanical: V i summed where i ω > 0 (ω of the tick held over its steps)
    w = np.repeat(x[:, 0, 6], sub)
    p = np.repeat(V[:, 0], sub) * i[:-1, 0]
    assert run.motoring_energy(reading="mechanical")[0] == pytest.approx(h * p[i[:-1, 0] * w > 0].sum())
    # per-row cycle length
    assert run.motoring_energy(n_ticks=[1])[0] == pytest.approx(0.5 * h * (2 + 2 + 2 + 2))
    with pytest.raises(ValueError):
        run.motoring_energy(reading="regenerative")


# --- the shipped file ---------------------------------------------------------------------------

def test_shipped_file_states_every_identified_value_and_its_source():
    text = TABLE1_FILE.read_text()
    for key in ("waypoints:", "a_max:", "initial_dwell:", "k_FF:", "k_p:"):
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(key))
        assert "identified against Table 1" in line, line
    # the plant is the everyday file's: catalogue and paper values, k_S_A identified against f1
    a = load_parameter_file(ROOT / "config" / "servo_axis.yaml")
    b = load_parameter_file(TABLE1_FILE)
    assert a["plant"] == b["plant"] and a["rates"] == b["rates"] and a["limits"] == b["limits"]
    fitted = ("k_FF", "k_p", "k_i")
    assert {k: v for k, v in a["controller"].items() if k not in fitted} == \
        {k: v for k, v in b["controller"].items() if k not in fitted}
    # k_i follows k_p at the everyday file's integral time (15 ms), it is not fitted
    assert b["controller"]["k_p"] / b["controller"]["k_i"] == pytest.approx(
        a["controller"]["k_p"] / a["controller"]["k_i"], rel=1e-5)
    # the everyday file keeps its own controller and says why
    assert "servo_axis_table1.yaml" in (ROOT / "config" / "servo_axis.yaml").read_text()
    # Table 1's move is a rapid positioning move (jerk-free acceleration) at the everyday file's
    # rapid traverse, which the short move never reaches: the feed and the jerk are not fitted
    sa, sb = a["setpoint"], b["setpoint"]
    assert sb["profile"] == T.PROFILE == "trapezoid"
    assert sb["v_max"] == sa["v_max"] and sb["j_max"] == sa["j_max"]
    travel = sb["waypoints"][0] - sb["start"]
    assert (sb["a_max"] * travel) ** 0.5 < sb["v_max"]


def test_shipped_file_residuals_both_halves(shipped):
    # measured when the file was written (identify servo-table1 from START): RMS of the scaled
    # residuals (1 = a column's span in Table 1) of the fit and the validation rows; these pin
    # the file against Table 1
    assert shipped.rms_fit == pytest.approx(RMS_FIT, abs=2e-3)
    assert shipped.rms_validation == pytest.approx(RMS_VALIDATION, abs=2e-3)
    # the validation half is as good as the fit half: the fit does not over-fit its rows
    assert shipped.rms_validation <= 1.2 * shipped.rms_fit
    # the energy level this plant does not reach on the fitted cycle: the paper's axis draws
    # ~75x (Table 1: 2.9-4.6 kJ per cycle)
    assert 60.0 < shipped.energy_scale < 90.0


def test_fitted_loop_is_stable_over_the_sweep(table1_cfg):
    m = S.servo_machine(table1_cfg)
    for kv in (625.0, 6025.0):                     # Table 1's range
        assert S.loop_spectral_radius(m, 0, kv_per_min=kv) < 0.999


def test_tau_falls_within_25pct_of_the_papers_drop(sweep):
    # Table 1: τ 1.548 -> 1.319 s, -14.8 %, falling to 5725 1/min, then equal (1.319, 1.319 s
    # as printed, to 1 ms). The model's falls to 5725 1/min (1.31323 s) and rises by 26 µs at
    # 6025: flat at the table's printing, as the paper's
    tau = _col(sweep, "tau_s")
    assert np.all(np.diff(tau[:-1]) < 0)
    assert np.all(np.diff(np.round(tau, 3)) <= 0)
    assert abs((tau[0] - tau[-1]) / tau[0] / PAPER_TAU_DROP - 1.0) <= 0.25


def test_energy_rises_with_kv(sweep):
    # Fig. 11: "better performance in terms of axis precision and time response involves higher
    # energy consumption per cycle" (Table 1: 2.948 -> 4.558 kJ, rising throughout)
    E = _col(sweep, "energy_kj")
    assert np.all(np.diff(E[:-2]) > 0) and E[-1] > 1.3 * E[0]


def test_energy_rise_within_25pct_of_the_paper(sweep):
    # Table 1: 2.948 -> 4.558 kJ, +54.6 %; the fitted file: +55.4 %
    E = _col(sweep, "energy_kj")
    assert abs((E[-1] / E[0] - 1.0) / PAPER_ENERGY_RISE - 1.0) <= 0.25


def test_error_crosses_zero_once(sweep):
    # Table 1: 41 µm at 2425, 5 at 2725, 36 at 3025: a signed error through zero (≈ 2690 1/min)
    s = _col(sweep, "error_signed_um")
    ok = [r["kv_per_min"] != T.MISPRINTED_KV for r in sweep["rows"]]
    s = s[ok]
    assert s[0] > 0 > s[-1]
    assert np.count_nonzero(np.diff(np.sign(s))) == 1
    kv = np.array(T.KV)
    i = int(np.argmax(s < 0))
    crossing = kv[i - 1] + (kv[i] - kv[i - 1]) * s[i - 1] / (s[i - 1] - s[i])
    assert abs(crossing - 2690.0) <= 300.0


def test_optimum_interior_and_within_300_of_2725(sweep):
    # Table 1: the lowest C of eq. (22), -1.648, at kv = 2725 1/min
    kv = [r["kv_per_min"] for r in sweep["rows"]]
    assert kv[0] < sweep["optimal_kv_per_min"] < kv[-1]
    assert abs(sweep["optimal_kv_per_min"] - 2725.0) <= 300.0


def test_cost_within_01_in_most_rows(sweep):
    # Table 1's C column (eq. 22); the fitted file: within 0.1 in 17 of the 19 rows
    c = _col(sweep, "cost")
    ok = [abs(ci - r["cost_printed"]) <= 0.1 for ci, r in zip(c, sweep["paper_rows"]) if r["kv_per_min"] != 2500]
    assert sum(ok) > len(ok) / 2


# --- the identification's machinery -------------------------------------------------------------

def test_batch_of_candidates_equals_one_candidate_at_a_time(table1_cfg):
    # rows of other candidates (longer cycles, other k_FF) in the same batch leave a row's result alone
    u = T.unknowns_of(table1_cfg)
    other = T.Unknowns(0.03, 0.4, 10.0, 500.0, 0.92)
    kv = (625.0, 6025.0)
    alone = T.evaluate(table1_cfg, [u], kv)[0]
    both = T.evaluate(table1_cfg, [other, u], kv)[1]
    np.testing.assert_allclose(both.tau_s, alone.tau_s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(both.error_um, alone.error_um, rtol=0, atol=1e-6)
    np.testing.assert_allclose(both.energy_kj, alone.energy_kj, rtol=1e-9)


def test_evaluation_equals_the_kv_sweep_study(table1_cfg, sweep):
    # one implementation of the definitions: the identification's columns are the study's
    m = T.evaluate(table1_cfg, [T.unknowns_of(table1_cfg)], (625.0, 2725.0, 6025.0))[0]
    rows = {r["kv_per_min"]: r for r in sweep["rows"]}
    for i, kv in enumerate(m.kv_per_min):
        assert m.tau_s[i] == pytest.approx(rows[kv]["tau_s"], abs=1e-9)
        assert m.error_um[i] == pytest.approx(rows[kv]["error_signed_um"], abs=1e-6)
        assert m.energy_kj[i] == pytest.approx(rows[kv]["energy_kj"], rel=1e-12)


def test_fit_improves_on_its_start_in_a_short_run(table1_cfg, tmp_path):
    # the cycle and k_FF only (the file's standstill and velocity loop), k_FF off its value
    import dataclasses
    cfg = table1_cfg
    start = dataclasses.replace(T.unknowns_of(cfg), initial_dwell=None, k_p=None, k_FF=0.7)
    r0 = T.table1_fit_at(cfg, start)
    fit = T.fit_table1(cfg, start, max_nfev=2)
    assert fit.rms_fit < r0.rms_fit
    assert set(fit.fit_residuals) == {"tau_s", "error_um", "energy_kj"}
    assert len(fit.fit_residuals["tau_s"]) == 10 and len(fit.validation_residuals["tau_s"]) == 9
    # the written file loads and holds the fitted values
    path = T.write_table1_file(cfg, fit, tmp_path / "servo_axis_table1.yaml")
    u = T.unknowns_of(load_run_config(path))
    for n in T.Unknowns.NAMES:
        if getattr(fit.unknowns, n) is not None:       # the waypoint is written to 1 µm
            assert getattr(u, n) == pytest.approx(getattr(fit.unknowns, n), rel=1e-5, abs=1e-6)


def test_identify_registry_knows_servo_table1(table1_cfg):
    from feed_axis_sim.params import ParameterError
    with pytest.raises(ParameterError, match="servo-table1"):
        studies.identify("servo-table-one", table1_cfg)
