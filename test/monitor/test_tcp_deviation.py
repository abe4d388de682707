"""monitor/tcp.py: the deviation series of a plant, its peak-to-peak / peak / RMS, and the
tolerance tunnel, against series with known statistics."""
from __future__ import annotations

import math

import numpy as np
import pytest

from feed_axis_sim.monitor.tcp import peaks, tcp_deviation_series, tunnel_check
from feed_axis_sim.typing import FloatArray


class _LinearPlant:
    """Kinematics with a known answer: following = x[0:3] - g_cmd, structural = 0.5 x[3:6]."""

    def tcp_deviation(self, x: FloatArray, g_cmd: FloatArray) -> dict[str, FloatArray]:
        fol = x[0:3] - g_cmd
        st = 0.5 * x[3:6]
        return {"following": fol, "structural": st, "total": fol + st}


def test_series_pairs_states_with_commands_row_by_row():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(5, 45))
    G = rng.normal(size=(5, 3))
    d = tcp_deviation_series(_LinearPlant(), X, G)
    np.testing.assert_allclose(d.following, X[:, 0:3] - G, rtol=0, atol=1e-15)
    np.testing.assert_allclose(d.structural, 0.5 * X[:, 3:6], rtol=0, atol=1e-15)
    np.testing.assert_allclose(d.total, d.following + d.structural, rtol=0, atol=0)
    one = tcp_deviation_series(_LinearPlant(), X[2], G[2])
    assert one.total.shape == (1, 3)
    np.testing.assert_allclose(one.total[0], d.total[2], rtol=0, atol=0)


def test_peaks_of_a_known_series():
    N = 200
    k = np.arange(N)
    A = 12e-6
    dev = np.column_stack([A * np.sin(2.0 * np.pi * k / N),      # whole periods: RMS A / sqrt 2
                           np.where(k < N // 2, 3e-6, -1e-6),    # two levels
                           np.full(N, -4e-6)])                   # constant
    p = peaks(dev)
    np.testing.assert_allclose(p["peak_to_peak"], [2.0 * A, 4e-6, 0.0], rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(p["max_abs"], [A, 3e-6, 4e-6], rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(p["rms"], [A / math.sqrt(2.0), math.sqrt(5.0) * 1e-6, 4e-6], rtol=1e-9)


def test_peaks_of_a_series_with_a_hole_are_nan_in_that_direction_only():
    dev = np.array([[1e-6, 2e-6, 3e-6], [math.nan, -2e-6, 0.0], [-1e-6, 0.0, 1e-6]])
    p = peaks(dev)
    for name in ("peak_to_peak", "max_abs", "rms"):
        assert math.isnan(p[name][0]), name
        assert np.all(np.isfinite(p[name][1:])), name
    np.testing.assert_allclose(p["peak_to_peak"][1:], [4e-6, 3e-6], rtol=1e-12)


def test_tunnel_per_direction_half_widths():
    tol = np.array([10e-6, 20e-6, 5e-6])
    inside = np.array([[0.0, 0.0, 0.0], [10e-6, -20e-6, 5e-6], [-9e-6, 19e-6, -4e-6]])   # boundary inside
    r = tunnel_check(inside, tol)
    assert r["ok"] and r["first_violation"] == -1
    assert r["worst_ratio"] == pytest.approx(1.0)
    out = np.vstack([inside, [[0.0, 0.0, 6e-6]], [[15e-6, 0.0, 0.0]]])
    r = tunnel_check(out, tol)
    assert not r["ok"] and r["first_violation"] == 3
    assert r["worst_ratio"] == pytest.approx(1.5)


def test_tunnel_spherical_radius():
    d = np.array([[3e-6, 4e-6, 0.0], [0.0, 0.0, 0.0]])          # |d| = 5 µm: on the sphere
    r = tunnel_check(d, 5e-6)
    assert r["ok"] and r["worst_ratio"] == pytest.approx(1.0)
    # inside every per-direction half width of 4 µm but outside the 5 µm sphere
    r = tunnel_check(np.array([[0.0, 0.0, 0.0], [4e-6, 4e-6, 0.0]]), 5e-6)
    assert not r["ok"] and r["first_violation"] == 1
    assert r["worst_ratio"] == pytest.approx(math.sqrt(32.0) / 5.0)


def test_tunnel_counts_a_non_finite_sample_as_a_violation():
    d = np.array([[1e-6, 0.0, 0.0], [math.nan, 0.0, 0.0], [2e-6, 0.0, 0.0]])
    for tol in (5e-6, np.full(3, 5e-6)):
        r = tunnel_check(d, tol)
        assert not r["ok"] and r["first_violation"] == 1
        assert math.isnan(r["worst_ratio"])


def test_tunnel_of_an_empty_series():
    r = tunnel_check(np.zeros((0, 3)), np.full(3, 1e-6))
    assert r == {"ok": True, "first_violation": -1, "worst_ratio": 0.0}
