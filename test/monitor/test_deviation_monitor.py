"""DeviationMonitor (monitor/deviation.py): running peak, RMS, tolerance breach and held inputs,
against deviation signals whose statistics are known in closed form."""
from __future__ import annotations

import math

import numpy as np
import pytest

from feed_axis_sim.monitor.deviation import PLAUSIBLE_M, DeviationMonitor, MonitorParams
from feed_axis_sim.params import ParameterError

NOMINAL = (0.4, 0.1, 0.275)       # [m] a TCP position; the deviations ride on it


def _monitor(tolerance: float = 50e-6) -> DeviationMonitor:
    return DeviationMonitor(MonitorParams(tolerance=tolerance))


def _feed(mon: DeviationMonitor, dev: tuple[float, float, float], fol: tuple[float, float, float] = (0.0, 0.0, 0.0)):
    return mon.update(NOMINAL, tuple(n + d for n, d in zip(NOMINAL, dev)), fol)


def test_sine_and_offset_give_their_peak_and_rms():
    # X: A sin over whole periods (discrete mean of sin² is exactly 1/2), Y: constant c, Z: none
    A, c, N = 80e-6, -20e-6, 400
    mon = _monitor()
    for k in range(N):
        r = _feed(mon, (A * math.sin(2.0 * math.pi * k / N), c, 0.0))
    assert r.peak == pytest.approx((A, abs(c), 0.0), rel=1e-6, abs=1e-15)
    assert r.rms == pytest.approx((A / math.sqrt(2.0), abs(c), 0.0), rel=1e-6, abs=1e-15)
    assert r.tolerance == 50e-6


def test_deviation_splits_into_following_and_structural_parts():
    mon = _monitor()
    r = _feed(mon, (30e-6, -10e-6, 5e-6), fol=(20e-6, -10e-6, 0.0))
    assert r.nominal == NOMINAL
    assert r.deviation == pytest.approx((30e-6, -10e-6, 5e-6), abs=1e-12)
    assert r.following_part == (20e-6, -10e-6, 0.0)
    assert r.structural_part == pytest.approx((10e-6, 0.0, 5e-6), abs=1e-12)
    assert r.actual == pytest.approx(tuple(n + d for n, d in zip(NOMINAL, r.deviation)), abs=1e-15)


def test_breach_is_strictly_outside_the_tolerance_band_in_any_direction():
    tol = 50e-6
    mon = _monitor(tol)
    series = [(0.0, 0.0, 0.0), (tol, 0.0, 0.0), (0.0, -tol, 0.0),    # on the band: inside
              (tol * 1.001, 0.0, 0.0), (0.0, 0.0, -70e-6), (10e-6, 60e-6, 0.0),
              (-tol, tol, -tol), (49e-6, 0.0, 0.0)]
    breaches = [_feed(mon, d).breach for d in series]
    assert breaches == [False, False, False, True, True, True, False, False]
    assert sum(breaches) == 3


def test_tolerance_comes_from_the_monitor_section_and_is_validated():
    assert MonitorParams.from_mapping({"tolerance": 2e-5}).tolerance == 2e-5
    assert MonitorParams.from_mapping({}).tolerance == 50e-6
    with pytest.raises(ParameterError):
        MonitorParams.from_mapping({"tolerance": -1e-6})
    mon = DeviationMonitor(MonitorParams.from_mapping({"tolerance": 2e-5}))
    assert _feed(mon, (25e-6, 0.0, 0.0)).breach


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 2.0 * PLAUSIBLE_M])
def test_unusable_input_holds_the_last_usable_one(bad):
    mon = _monitor()
    _feed(mon, (10e-6, 0.0, 0.0))
    r = mon.update((bad, NOMINAL[1], NOMINAL[2]), NOMINAL, (0.0, 0.0, 0.0))
    assert mon.held == 1
    assert r.nominal == NOMINAL
    assert r.deviation == pytest.approx((10e-6, 0.0, 0.0), abs=1e-12)
    # the held update counts in the statistics with the held deviation: never NaN or huge
    assert r.peak == pytest.approx((10e-6, 0.0, 0.0), abs=1e-12)
    assert r.rms == pytest.approx((10e-6, 0.0, 0.0), abs=1e-12)
    assert all(math.isfinite(v) for v in r.peak + r.rms)


def test_unusable_first_input_reads_zero_deviation_at_the_actual_position():
    mon = _monitor()
    r = mon.update((math.nan, 0.0, 0.0), NOMINAL, (1e-6, 0.0, 0.0))
    assert mon.held == 1
    assert r.nominal == NOMINAL and r.actual == NOMINAL
    assert r.deviation == (0.0, 0.0, 0.0) and r.following_part == (0.0, 0.0, 0.0)
    assert not r.breach


def test_unusable_first_input_without_a_usable_actual_reads_the_origin():
    mon = _monitor()
    r = mon.update(NOMINAL, (0.0, math.nan, 0.0), (0.0, 0.0, 0.0))
    assert r.nominal == (0.0, 0.0, 0.0) and r.actual == (0.0, 0.0, 0.0)
    assert r.peak == (0.0, 0.0, 0.0) and r.rms == (0.0, 0.0, 0.0)


def test_a_non_finite_following_part_also_holds():
    mon = _monitor()
    _feed(mon, (5e-6, 0.0, 0.0), fol=(5e-6, 0.0, 0.0))
    r = _feed(mon, (40e-6, 0.0, 0.0), fol=(math.nan, 0.0, 0.0))
    assert mon.held == 1
    assert r.deviation == pytest.approx((5e-6, 0.0, 0.0), abs=1e-12)
    assert r.structural_part == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_reset_starts_the_statistics_afresh():
    mon = _monitor()
    _feed(mon, (90e-6, 0.0, 0.0))
    mon.update((math.nan,) * 3, NOMINAL, (0.0, 0.0, 0.0))
    mon.reset()
    assert mon.held == 0
    r = _feed(mon, (0.0, 3e-6, 0.0))
    assert r.peak == pytest.approx((0.0, 3e-6, 0.0), abs=1e-12)
    assert r.rms == pytest.approx((0.0, 3e-6, 0.0), abs=1e-12)


def test_accepts_numpy_inputs():
    mon = _monitor()
    r = mon.update(np.array(NOMINAL), np.array(NOMINAL) + np.array([0.0, 0.0, -2e-6]), np.zeros(3))
    assert r.deviation == pytest.approx((0.0, 0.0, -2e-6), abs=1e-12)
    assert all(type(v) is float for v in r.deviation + r.nominal + r.actual)
