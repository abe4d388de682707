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


def _ns(stamp) -> int:
    return stamp.sec * 10**9 + stamp.nanosec


def test_robot_description_is_latched_and_joint_states_effort_is_the_slide_force():
    pytest.importorskip("xacro")
    from feed_axis_sim.msg import PlantState
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from feed_axis_sim.description import render
    from feed_axis_sim.nodes.scene import DESCRIPTION_QOS
    from feed_axis_sim.params import load_run_config
    config = ROOT / "config" / "servo_axis.yaml"
    proc = launch_suite(config, "--mode", "realtime", "--container", "--duration", "150")
    try:
        with Probe("scene_probe") as probe:
            states: dict[int, float] = {}
            joints: list = []
            probe.wait_running(proc)
            # subscribed after the run started: the latched description still arrives
            got: list = []
            probe.subscribe(String, "robot_description", got.append, DESCRIPTION_QOS)
            probe.subscribe(PlantState, "state", lambda m: states.__setitem__(
                _ns(m.header.stamp), float(m.motor_torque[0])),
                # best effort as the stream; a deep queue keeps what arrives while the probe is busy
                QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))
            probe.subscribe(JointState, "joint_states", joints.append, 10)

            def matched() -> list:
                """(joint_states, the state of its tick) pairs heard so far (best effort: some are lost)."""
                return [(js, states[_ns(js.header.stamp)]) for js in joints if _ns(js.header.stamp) in states]
            # until the description and a few pairs arrived (a loaded machine loses samples: keep listening)
            assert probe.spin_until(lambda: bool(got) and len(matched()) >= 3, 120.0, proc)
    finally:
        stop(proc)
    cfg = load_run_config(config, [ROOT / "config" / "realtime" / "servo_axis.yaml"])
    assert got[0].data == render(cfg)
    lead = 0.010           # [m] plant.screw.p of servo_axis.yaml
    for js, torque in matched():
        assert js.effort[0] == pytest.approx(torque * 2 * math.pi / lead, rel=1e-12, abs=1e-9)
    assert np.isfinite([js.effort[0] for js in joints]).all()
