"""The cascade controller of Fig. 3: units, saturation and anti-windup."""
from __future__ import annotations

import pytest

from feed_axis_sim.control.cascade import CascadeController, CascadeGains


def _gains(**kw):
    base = dict(kv_per_min=1000.0, k_FF=1.0, k_p=6.0, k_i=400.0, V_max=220.0)
    base.update(kw)
    return CascadeGains(**base)


def test_kv_in_per_minute_converts_as_the_cnc_shows_it():
    # 1000 1/min = 1 (m/min)/mm = 16.67 1/s
    assert _gains().kv == pytest.approx(1000.0 / 60.0)


def test_position_error_and_feed_forward_make_the_speed_reference():
    h = 0.01 / (2 * 3.141592653589793)
    c = CascadeController(_gains(k_i=0.0), h, 1e-3)
    out = c.update(x_ref=1e-4, v_set=0.01, x_meas=0.0, omega=0.0)
    omega_ref = (1000.0 / 60.0 * 1e-4 + 0.01) / h
    assert out.voltage == pytest.approx(6.0 * omega_ref)
    assert out.following_error == 1e-4 and not out.saturated


def test_integrator_holds_while_the_output_is_saturated():
    c = CascadeController(_gains(), 0.0016, 1e-3)
    for _ in range(100):
        out = c.update(x_ref=1.0, v_set=0.0, x_meas=0.0, omega=0.0)
    assert out.saturated and out.voltage == 220.0
    assert c.integral == 0.0


def test_current_limit_is_a_voltage_window_around_the_back_emf():
    c = CascadeController(_gains(), 0.0016, 1e-3, R=0.9, k_e=0.5, i_max=10.0)
    out = c.update(x_ref=1.0, v_set=0.0, x_meas=0.0, omega=100.0)
    assert out.voltage == pytest.approx(0.5 * 100.0 + 0.9 * 10.0) and out.saturated


def test_a_new_controller_has_loaded_its_compiled_loops():
    # a realtime node builds its controller before tick 0; the first call of a compiled loop
    # in a process loads numba's cache (a fraction of a second), which must not fall into the
    # first control period. A fresh process: nothing is loaded before the construction.
    import subprocess
    import sys
    code = ("from feed_axis_sim.control import cascade as C\n"
            "loops = (C._speed_reference, C._velocity_loop, C._cascade)\n"
            "assert not any(f.signatures for f in loops)\n"
            "C.CascadeController(C.CascadeGains(kv_per_min=2725.0, k_FF=1.0, k_p=6.0, k_i=400.0, V_max=300.0),"
            " h=0.005 / 6.283185307179586, T=1e-3)\n"
            "assert all(f.signatures for f in loops)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
