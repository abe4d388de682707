"""Micro-stroke study of the stepper stage against the numbers published in seed paper 001."""
from __future__ import annotations

import numpy as np
import pytest

from feed_axis_sim.analysis.stepper_strokes import (PAPER_TARGETS, identify_unknowns,
                                                     peak_trough_sets, plot_stepper_strokes,
                                                     simulate_stroke, stepper_strokes)
from feed_axis_sim.models.stepper_stage import StepperStageParams


@pytest.fixture(scope="module")
def study():
    return stepper_strokes()


def test_rows_layout(study):
    keys = {"model", "stroke_um", "v_max_mm_s", "v_min_mm_s", "peaks", "troughs", "v_mean_mm_s"}
    assert [(r["model"], r["stroke_um"]) for r in study.rows] == [
        (m, s) for m in ("refined", "conventional") for s in (10.0, 20.0, 50.0, 100.0)]
    assert all(set(r) == keys for r in study.rows)
    s = study.get("refined", 10.0)
    assert s.t[1] - s.t[0] == pytest.approx(1e-4)          # 0.1 ms sampling (paper sec. 4)


def test_10um_extrema_fig5a(study):
    # paper sec. 4 / Fig. 5(a): simulated max 1.69 mm/s, min -0.7 mm/s
    r = study.row("refined", 10.0)
    assert r["v_max_mm_s"] == pytest.approx(1.69, rel=0.10)
    assert -0.9 <= r["v_min_mm_s"] <= -0.5


def test_20um_extrema_and_double_peak_fig5b(study):
    # paper sec. 4 / Fig. 5(b): max 1.77 mm/s, min -0.3 mm/s, "double peaks, the second
    # peak higher than the first"
    r = study.row("refined", 20.0)
    assert r["v_max_mm_s"] == pytest.approx(1.77, rel=0.10)
    assert -0.5 <= r["v_min_mm_s"] <= -0.1
    s = study.get("refined", 20.0)
    v = s.v[s.t < 0.02]
    k = np.nonzero((v[1:-1] > v[:-2]) & (v[1:-1] >= v[2:]) & (v[1:-1] > 1e-3))[0] + 1
    assert len(k) >= 2 and v[k[1]] > v[k[0]]
    assert r["v_max_mm_s"] > study.row("refined", 10.0)["v_max_mm_s"]


def test_100um_converges_with_5_peaks_4_troughs_fig6b(study):
    # paper sec. 4 / Fig. 6(b): converges to the mean 1 mm/s (200 Hz x 5 µm); five sets of
    # local peaks, four sets of local troughs, alternating
    r = study.row("refined", 100.0)
    assert r["v_mean_mm_s"] == pytest.approx(1.0, rel=0.05)
    assert (r["peaks"], r["troughs"]) == (5, 4)
    s = study.get("refined", 100.0)
    pk, tr, vs = peak_trough_sets(s)
    assert np.all(pk[:-1] < tr) and np.all(tr < pk[1:])      # alternating
    # converging: the swing of the smoothed velocity about the mean shrinks
    early = (s.t > 0.005) & (s.t < 0.03)
    late = (s.t > 0.07) & (s.t < 0.095)
    assert np.ptp(vs[late]) < 0.5 * np.ptp(vs[early])
    assert abs(vs[late].mean() - 1e-3) < 0.1e-3


def test_final_position_is_steps_times_5um(study):
    p = StepperStageParams()
    for S in (10.0, 20.0, 50.0, 100.0):
        s = study.get("refined", S)
        assert s.x_ideal[-1] == pytest.approx(S * 1e-6)
        assert abs(s.x[-1] - S * 1e-6) <= p.lead_error.C       # within the lead-error amplitude


def test_conventional_model_does_not_converge_fig12(study):
    # Fig. 12: "the velocity does not converge, nor does it exhibit the oscillatory behaviour
    # with multiple local peaks and troughs"; "the velocity increases significantly"
    for S in (10.0, 20.0, 50.0, 100.0):
        r = study.row("conventional", S)
        s = study.get("conventional", S)
        assert (r["peaks"], r["troughs"]) == (1, 0)
        assert r["v_min_mm_s"] >= 0.0                          # no reversal
        rising = s.t < 0.5 * s.train.duration
        assert np.all(np.diff(s.v[rising]) > 0.0)              # rises, one smooth maximum
        assert abs(r["v_mean_mm_s"] - 1.0) > 0.2               # no convergence to 1 mm/s
        assert s.x[int(round(s.train.duration / 1e-4))] == pytest.approx(S * 1e-6, rel=0.02)
        assert r["v_max_mm_s"] > 1.25
    for S in (10.0, 20.0):
        assert abs(study.row("refined", S)["v_mean_mm_s"] - 1.0) > 0.2   # micro: none converge


def test_plots(study, tmp_path):
    paths = plot_stepper_strokes(study, tmp_path)
    assert [p.name for p in paths] == ["fig5_refined_10_20um.png", "fig6_refined_50_100um.png",
                                       "fig12_conventional.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_reverse_direction_mirrors():
    a = simulate_stroke(10.0, settle=0.03)
    b = simulate_stroke(10.0, settle=0.03, direction=-1)
    # mirror up to the lead error (phase 0: e is odd in x) and the friction (odd)
    assert b.v == pytest.approx(-a.v, abs=2e-6)


@pytest.mark.slow
def test_identification_recovers_the_configured_values():
    p = StepperStageParams()
    res = identify_unknowns(p, start={"nut.b_n": 8.0, "nut_friction.f_cn": 0.02})
    assert res.success
    assert res.values["nut.b_n"] == pytest.approx(p.nut.b_n, rel=0.03)
    assert res.values["nut_friction.f_cn"] == pytest.approx(p.nut_friction.f_cn, rel=0.03)
    assert res.params.nut_friction.f_sn / res.params.nut_friction.f_cn == pytest.approx(1.5)
    for k, target in PAPER_TARGETS.items():
        assert res.achieved[k] == pytest.approx(target, abs=0.07)


@pytest.mark.parametrize("mode", ["voltage", "chopper"])
def test_the_strokes_equal_the_driver_and_plant_stepped_tick_by_tick(mode):
    """simulate_strokes runs its strokes as rows of the batch's compiled loop: each equals the
    driver stage's law and the plant's step called per sample, the way the nodes call them."""
    from feed_axis_sim.control.stepper_driver import PulseTrain, StepperDriver, StepperDriverParams
    from feed_axis_sim.models.stepper_stage import StepperStage
    from feed_axis_sim.analysis.stepper_strokes import simulate_strokes
    driver = StepperDriverParams(mode=mode)
    rows = simulate_strokes([10.0, 25.0], driver=driver, settle=[0.02, 0.01])
    for s, (pulses, settle) in zip(rows, ((2, 0.02), (5, 0.01))):
        plant, drv, train = StepperStage(), StepperDriver(driver), PulseTrain(200.0, pulses)
        x = plant.initial_state()
        n = int(round((train.t_last + settle) / 1e-4)) + 1
        v = np.empty(n)
        for k in range(n):
            v[k] = x[7]
            x = plant.step(x, drv.update(train.count_at(k * 1e-4), k * 1e-4, x[:2]), 1e-4)
        assert s.t.size == n and np.array_equal(s.v, v)
