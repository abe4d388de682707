"""The live scene of a running suite: robot_description latched for a late subscriber, and
joint_states.effort the force at the slide (the state's motor torque through the screw)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from harness import Probe, launch_suite, stop

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]


def test_robot_description_is_latched_and_joint_states_effort_is_the_slide_force():
    pytest.importorskip("xacro")
    from feed_axis_sim.msg import PlantState
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from feed_axis_sim.description import render
    from feed_axis_sim.nodes.scene import DESCRIPTION_QOS
    from feed_axis_sim.params import load_run_config
    config = ROOT / "config" / "servo_axis.yaml"
    proc = launch_suite(config, "--mode", "realtime", "--container", "--duration", "30")
    try:
        with Probe("scene_probe") as probe:
            states: dict[int, float] = {}
            joints: list = []
            probe.wait_running(proc)
            # subscribed after the run started: the latched description still arrives
            got: list = []
            probe.subscribe(String, "robot_description", got.append, DESCRIPTION_QOS)
            probe.subscribe(PlantState, "state", lambda m: states.__setitem__(
                m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, float(m.motor_torque[0])),
                qos_profile_sensor_data)
            probe.subscribe(JointState, "joint_states", joints.append, 10)
            assert probe.spin_until(lambda: bool(got) and len(joints) > 20, 60.0, proc)
    finally:
        stop(proc)
    cfg = load_run_config(config, [ROOT / "config" / "realtime" / "servo_axis.yaml"])
    assert got[0].data == render(cfg)
    lead = 0.010           # [m] plant.screw.p of servo_axis.yaml
    matched = 0
    for js in joints:
        t = js.header.stamp.sec * 10**9 + js.header.stamp.nanosec
        if t in states:        # the state of the same tick (best effort: a few are lost)
            assert js.effort[0] == pytest.approx(states[t] * 2 * math.pi / lead, rel=1e-12, abs=1e-9)
            matched += 1
    assert matched > 5
    assert np.isfinite([js.effort[0] for js in joints]).all()
