"""Replay: a recorded setpoint stream drives a new lockstep run and reproduces it; the bag
player publishes a bag's topics back onto the graph."""
from __future__ import annotations

import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.ros


def _cli(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_replaying_the_setpoints_of_a_lockstep_run_reproduces_it(servo_config_path, tmp_path):
    a = _cli("launch", str(servo_config_path), "--duration", "0.8", "--record", str(tmp_path), "--name", "a")
    assert a.returncode == 0, a.stderr
    b = _cli("launch", str(servo_config_path), "--setpoints-from", str(tmp_path / "a"),
             "--record", str(tmp_path), "--name", "b")
    assert b.returncode == 0, b.stderr
    same = _cli("compare", str(tmp_path / "a"), str(tmp_path / "b"), "--tolerance", "1e-9")
    assert same.returncode == 0, same.stdout
    # and a batch run fed from the same bag is interchangeable with both
    c = _cli("simulate", str(servo_config_path), "--setpoints-from", str(tmp_path / "a"),
             "--record", str(tmp_path), "--name", "c")
    assert c.returncode == 0, c.stderr
    assert _cli("compare", str(tmp_path / "b"), str(tmp_path / "c")).returncode == 0


def test_replay_publishes_the_recorded_topics(servo_config_path, tmp_path):
    import rclpy
    from feed_axis_sim.msg import AxisSetpoint
    sim = _cli("simulate", str(servo_config_path), "--duration", "0.3", "--record", str(tmp_path), "--name", "r")
    assert sim.returncode == 0, sim.stderr
    rclpy.init()
    try:
        node = rclpy.create_node("replay_probe")
        got = []
        from feed_axis_sim.nodes.qos import stream_qos
        node.create_subscription(AxisSetpoint, "/setpoint", got.append, stream_qos("lockstep"))
        player = subprocess.Popen([sys.executable, "-m", "feed_axis_sim.cli", "replay", str(tmp_path / "r"),
                                   "--topics", "/setpoint", "--rate", "2.0", "--wait", "30"])
        deadline = time.monotonic() + 40
        while player.poll() is None and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        for _ in range(20):
            rclpy.spin_once(node, timeout_sec=0.05)
        assert player.returncode == 0
        assert [m.seq for m in got] == list(range(300))
    finally:
        rclpy.shutdown()
