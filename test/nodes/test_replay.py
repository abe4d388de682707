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


def test_replaying_the_setpoints_of_a_recorded_run_reproduces_it(servo_config_path, tmp_path):
    # the recorded run from the batch path: its bag is a lockstep run's, bit for bit
    # (test_lockstep_suite), and it takes no DDS graph
    a = _cli("simulate", str(servo_config_path), "--duration", "0.8", "--record", str(tmp_path), "--name", "a")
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


def test_the_bag_player_replays_a_killed_recording_as_far_as_analyze_reads_it(servo_config_path, tmp_path):
    """A bag whose recorder was killed (no summary, no footer, no metadata.yaml, the last chunk
    cut mid-record): analyze reads it to its last complete chunk, and the bag player publishes
    exactly those messages, in order."""
    import rclpy
    from feed_axis_sim.msg import PlantState

    from feed_axis_sim.analysis.analyzer import analyze_run
    from feed_axis_sim.bag.writer import BagWriter, run_info
    from feed_axis_sim.nodes.qos import stream_qos
    from feed_axis_sim.params import load_run_config, to_plain
    from feed_axis_sim.sim.batch import bag_qos, bag_topics, simulate
    from feed_axis_sim.sim.machines import build_machine
    cfg = load_run_config(servo_config_path).with_overrides(duration=0.4)
    topics = bag_topics(build_machine(cfg))
    run = simulate(cfg)
    order = sorted(((r.stamp_ns, i, "/" + t, r) for t, rs in run.records.items() if "/" + t in topics
                    for i, r in enumerate(rs)), key=lambda m: (m[0], m[1]))
    w = BagWriter(tmp_path / "rec", topics, run_info(cfg.machine, "lockstep", cfg.sections, to_plain(cfg.rates)),
                  qos=bag_qos(topics), flush_interval=3600.0)
    closed = 0
    for n, (_, _, topic, rec) in enumerate(order):
        w.write_record(topic, rec)
        if n % 400 == 399:           # a chunk every 400 messages
            closed = w.mcap_path.stat().st_size
            w.flush()
    w.flush()
    data = w.mcap_path.read_bytes()
    killed = tmp_path / "killed"
    killed.mkdir()
    (killed / "killed.mcap").write_bytes(data[:(closed + len(data)) // 2])
    (killed / "custom_data.yaml").write_text((tmp_path / "rec" / "custom_data.yaml").read_text())
    w.close()
    res = analyze_run(killed).result
    n_state = res["samples"]["state"]
    assert res["truncated"] and 0 < n_state < len(run.records["state"])
    rclpy.init()
    try:
        node = rclpy.create_node("killed_replay_probe")
        got: list = []
        node.create_subscription(PlantState, "/state", got.append, stream_qos("lockstep"))
        player = subprocess.Popen([sys.executable, "-m", "feed_axis_sim.cli", "replay", str(killed),
                                   "--topics", "/state", "--rate", "4.0", "--wait", "30"],
                                  stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60
        while player.poll() is None and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        for _ in range(20):
            rclpy.spin_once(node, timeout_sec=0.05)
        _, err = player.communicate(timeout=30)
        assert player.returncode == 0, err
        assert "ends early" in err
        assert [m.seq for m in got] == list(range(n_state))
    finally:
        rclpy.shutdown()
