"""Setpoint policy and contour monitoring (feed_axis_sim/control/guard.py), in the batch
path: bad setpoints never reach the plant as NaN, a following-error alarm brakes the axis."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from feed_axis_sim.control.guard import (DRIVE_BRAKING, DRIVE_FOLLOWING, DRIVE_HALTED,
                                         FollowingErrorMonitor, LimitsParams, SetpointGuard)
from feed_axis_sim.params import ParameterError, parse_run_config, set_by_name
from feed_axis_sim.sim.machines import build_machine
from feed_axis_sim.sim.schedule import run_batch

LIM = LimitsParams(travel_min=0.0, travel_max=0.8, v_max=0.6, following_error_limit=2e-3,
                   brake_deceleration=4.0)


@pytest.mark.parametrize("x, v, a, expect_x, event", [
    (math.nan, 0.0, 0.0, 0.4, "not finite"),
    (0.4, math.inf, 0.0, 0.4, "not finite"),
    (0.9, 0.0, 0.0, 0.4 + 0.6e-3, "outside the travel"),
    (0.41, 0.0, 0.0, 0.4 + 0.6e-3, "beyond the axis speed"),
    (0.4002, 0.2, 0.0, 0.4002, ""),
], ids=["nan", "inf", "outside", "step", "valid"])
def test_setpoint_policy(x, v, a, expect_x, event):
    g = SetpointGuard(LIM, 1e-3, 0.4)
    out = g.filter(x, v, a)
    assert out.x == pytest.approx(expect_x) and math.isfinite(out.v) and math.isfinite(out.a)
    assert event in out.event if event else out.event == ""


def test_a_setpoint_two_ticks_on_at_full_speed_is_no_step_when_a_state_was_skipped():
    """Realtime: the plant caught a period up and never published its state; the controller
    sees the setpoint two periods on. At v_max that is the motion, not a step to ramp."""
    g = SetpointGuard(LIM, 1e-3, 0.4)
    x2 = 0.4 + 2 * 0.6e-3
    assert g.filter(x2, 0.6, 0.0, ticks=2).x == x2 and g.events == {}
    assert g.filter(x2 + 2 * 0.6e-3, 0.6, 0.0).x == pytest.approx(x2 + 0.6e-3)


def test_reversed_travel_limits_are_refused():
    with pytest.raises(ParameterError, match="travel limits reversed"):
        LimitsParams(travel_min=0.8, travel_max=0.0, v_max=0.6, following_error_limit=2e-3,
                     brake_deceleration=4.0)


def test_following_error_alarm_brakes_on_a_ramp_to_standstill():
    m = FollowingErrorMonitor(LIM, 1e-3)
    m.check(0.4, 0.4 - 1e-3, 0.5)
    assert m.state == DRIVE_FOLLOWING
    m.check(0.4, 0.4 - 3e-3, 0.5)
    assert m.state == DRIVE_BRAKING and "following error" in m.alarm
    v = [m.braking_setpoint()[1] for _ in range(200)]
    assert m.state == DRIVE_HALTED and v[-1] == 0.0
    assert np.all(np.diff(v[:120]) <= 0) and abs(np.diff(v[:100])).max() == pytest.approx(4e-3)


def test_a_reset_acknowledges_the_alarm_only_once_the_axis_stands():
    m = FollowingErrorMonitor(LIM, 1e-3)
    m.check(0.4, 0.4 - 3e-3, 0.5)
    assert m.reset() == "the axis is still braking" and m.state == DRIVE_BRAKING
    while m.state == DRIVE_BRAKING:
        m.braking_setpoint()
    assert m.reset() == "" and m.state == DRIVE_FOLLOWING and m.alarm == ""
    m.check(0.4, 0.4 - 3e-3, 0.0)                       # and it watches again
    assert m.state == DRIVE_BRAKING


def test_the_servo_controller_takes_a_reset_at_a_setpoint_near_the_standing_axis(servo_cfg):
    """A batch loop trips contour monitoring (current limit 1 A), halts; a reset request is
    taken only while the setpoint is within the contour limit of the standing axis, and only
    within RESET_WINDOW_S; then the drive follows again (drive_state 0, the alarm gone)."""
    from feed_axis_sim.basics.records import SetpointSample
    cfg = _servo(servo_cfg, plant__motor__i_max=1.0, duration=1.5)
    m = build_machine(cfg)
    plant, ctrl = m.plant_stage(), m.controller_stage()
    hz = m.cfg.rates.control_hz
    x, u = plant.initial_state(), np.zeros(plant.n_inputs)

    def tick(k, x_set, v_set=0.0):
        nonlocal x, u
        st = plant.observe(x, u, k, hz)
        cmd = ctrl.update(SetpointSample(st.stamp_ns, k, ("x",), (x_set,), (v_set,), (0.0,)), st)
        x, u = plant.advance(x, cmd), np.asarray(cmd.voltage)
        return st, cmd
    k = 0
    while ctrl.fe.state != DRIVE_HALTED:                 # a 0.5 m/s ramp the motor cannot follow
        st, cmd = tick(k, 0.4 + 0.5 * k / hz, 0.5)
        k += 1
        assert k < 3000
    x_stop = float(plant.observe(x, u, k, hz).axis_position[0])
    ctrl.request_reset()
    for _ in range(100):                                 # the setpoint still far away: refused
        st, cmd = tick(k, x_stop + 0.1)
        k += 1
    assert cmd.drive_state == DRIVE_HALTED and ctrl.fe.alarm
    for _ in range(int(ctrl.RESET_WINDOW_S * hz)):       # the window runs out
        tick(k, x_stop + 0.1)
        k += 1
    st, cmd = tick(k, x_stop)
    assert cmd.drive_state == DRIVE_HALTED
    ctrl.request_reset()                                 # now at the actual position: taken
    st, cmd = tick(k + 1, x_stop)
    assert cmd.drive_state == DRIVE_FOLLOWING and ctrl.fe.alarm == "" and ctrl.report()["alarm_resets"] == 1


def _servo(servo_cfg, **values):
    s = servo_cfg.sections
    for k, v in values.items():
        s = set_by_name(s, k.replace("__", "."), v)
    return parse_run_config(s, servo_cfg.source)


def test_a_stalled_axis_trips_the_alarm_and_the_plant_stays_finite(servo_cfg):
    # a motor that cannot follow (current limit 1 A) trips contour monitoring during the move
    cfg = _servo(servo_cfg, plant__motor__i_max=1.0, duration=1.5)
    run = run_batch(build_machine(cfg))
    states = [c.drive_state for c in run.records["command"]]
    assert max(states) >= DRIVE_BRAKING and states[-1] == DRIVE_HALTED
    assert np.all(np.isfinite(run.states()))


def test_unstable_gains_diverge_with_a_message_naming_what_to_change(servo_config_path, tmp_path):
    # voltage and current limits lifted (with them the loop only limit-cycles), velocity gain
    # far beyond stability: the state grows exponentially and is stopped before it overflows
    out = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "simulate", str(servo_config_path),
                          "--set", "controller.k_p=2000.0", "--set", "controller.V_max=1.0e9",
                          "--set", "plant.motor.i_max=1.0e9", "--record", str(tmp_path), "--name", "div"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 4
    assert "diverged" in out.stderr and "k_p" in out.stderr and "Traceback" not in out.stderr
    # what was recorded up to the divergence stays readable and finite
    from feed_axis_sim.bag.reader import read_run
    run = read_run(tmp_path / "div")
    x = np.array([m.x for m in run.messages["state"]])
    assert len(x) > 0 and np.all(np.isfinite(x))


def test_extrapolate_continues_the_setpoints_motion_and_stops_on_request():
    from feed_axis_sim.control.guard import extrapolate
    from feed_axis_sim.basics.records import SetpointSample
    sp = SetpointSample(0, 0, ("x", "y"), (0.1, 0.2), (0.05, -0.1), (2.0, 0.0))
    ahead = extrapolate(sp, 0.02)
    assert ahead.position == pytest.approx((0.1 + 0.05 * 0.02 + 0.5 * 2.0 * 0.02**2, 0.2 - 0.1 * 0.02))
    assert ahead.velocity == pytest.approx((0.05 + 2.0 * 0.02, -0.1)) and ahead.acceleration == sp.acceleration
    stopped = extrapolate(sp, 0.02, stop=True)
    assert stopped.position == ahead.position and stopped.velocity == (0.0, 0.0) and stopped.acceleration == (0.0, 0.0)
    assert extrapolate(sp, 0.0) == sp
