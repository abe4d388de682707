"""FollowingErrorPeak (monitor/run_peaks.py): the running peak of |setpoint - feedback| per axis."""
from __future__ import annotations

import math

import numpy as np
import pytest

from feed_axis_sim.monitor.run_peaks import FollowingErrorPeak
from feed_axis_sim.basics.records import PulseTrainSample, SetpointSample, StateSample


def _state(axis_position: list[float]) -> StateSample:
    n = len(axis_position)
    z = np.zeros(n)
    return StateSample(stamp_ns=0, seq=0, machine="test", x=np.zeros(2 * n), axis_position=np.array(axis_position),
                       axis_velocity=z, motor_speed=z, motor_current=z, motor_torque=z, load_position=z,
                       electrical_power=z, energy_motoring=z)


def _setpoint(position: list[float]) -> SetpointSample:
    n = len(position)
    return SetpointSample(stamp_ns=0, seq=0, axis_names=("x", "y", "z")[:n], position=tuple(position),
                          velocity=(0.0,) * n, acceleration=(0.0,) * n)


def test_no_pairs_no_peak():
    assert FollowingErrorPeak().result() == []


def test_peak_of_the_magnitude_per_axis():
    pk = FollowingErrorPeak()
    errors = [(1e-6, -2e-6, 0.0), (-5e-6, 1e-6, 0.0), (3e-6, 4e-6, -1e-7), (0.0, 0.0, 0.0)]
    for e in errors:
        fb = [0.1, 0.2, 0.3]
        pk.feed(_setpoint([f + d for f, d in zip(fb, e)]), _state(fb))
    assert pk.result() == pytest.approx([5e-6, 4e-6, 1e-7], rel=1e-9)


def test_stepper_ideal_position_against_the_first_axis():
    pk = FollowingErrorPeak()
    for ideal, fb in ((1.0e-3, 1.0e-3), (2.0e-3, 1.9975e-3), (3.0e-3, 3.001e-3)):
        pk.feed(PulseTrainSample(stamp_ns=0, seq=0, pulse_frequency_hz=0.0, pulse_count=0, direction=1,
                                 microsteps=16, ideal_position=ideal), _state([fb]))
    assert pk.result() == pytest.approx([2.5e-6], rel=1e-6)


def test_only_the_axes_both_sides_have_count():
    pk = FollowingErrorPeak()
    pk.feed(_setpoint([1e-6, 1.0]), _state([0.0]))       # the second setpoint axis has no feedback
    assert pk.result() == pytest.approx([1e-6])


def test_a_non_finite_error_makes_that_axis_peak_nan_for_the_rest_of_the_run():
    pk = FollowingErrorPeak()
    pk.feed(_setpoint([1e-6, 1e-6]), _state([0.0, 0.0]))
    pk.feed(_setpoint([math.nan, 2e-6]), _state([0.0, 0.0]))
    pk.feed(_setpoint([9e-6, 0.0]), _state([0.0, 0.0]))
    x, y = pk.result()
    assert math.isnan(x)
    assert y == pytest.approx(2e-6)
