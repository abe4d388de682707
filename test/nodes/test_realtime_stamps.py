"""Realtime stamps are ROS time: a stream's header stamp is the node clock's time of its tick
(t0 + seq x period, t0 the plant's tick 0, carried by the stamp of its RUNNING status), one
tick carries one stamp across streams, and the suite publishes no /clock in realtime unless
``publish_clock`` asks for it. (Under use_sim_time the stamps are on the external /clock:
test_sim_time.py.)"""
from __future__ import annotations

import numpy as np
import pytest

from harness import HANG_S, Probe, START_TIMEOUT_S, launch_suite, stop

pytestmark = pytest.mark.ros

PERIOD_NS = 4_000_000           # the servo axis's realtime profile: 250 Hz for every stream


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_realtime_stamps_are_the_node_clock_equal_across_streams_and_no_clock_is_published(servo_config_path):
    import feed_axis_sim.msg as fam
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from feed_axis_sim.nodes.qos import status_qos
    from feed_axis_sim.basics.records import StatusSample
    proc = launch_suite(servo_config_path, "--mode", "realtime", "--container", "--duration", "4.0", "--json")
    got: dict[str, list[tuple[int, int, int]]] = {}        # stream -> (seq, stamp, ROS now at receipt) [ns]
    t0: list[int] = []
    clock_publishers: list[int] = []
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.BEST_EFFORT)
    try:
        with Probe("stamps") as probe:
            def recorder(topic: str):
                # (seq, stamp, the publisher's clock at publication): the source timestamp is
                # the writer's wall clock when it wrote the sample, so this probe's own backlog
                # on a loaded machine does not enter
                def on_message(m, info) -> None:
                    got.setdefault(topic, []).append((getattr(m, "seq", -1), _ns(m.header.stamp),
                                                      int(info["source_timestamp"])))
                return on_message
            for topic, cls in (("state", fam.PlantState), ("setpoint", fam.AxisSetpoint),
                               ("command", fam.DriveCommand), ("tcp_deviation", fam.TcpDeviation)):
                probe.subscribe(cls, topic, recorder(topic), qos)
            probe.subscribe(JointState, "joint_states", recorder("joint_states"), 50)
            probe.subscribe(fam.RunStatus, "run_status", lambda m: t0.append(_ns(m.header.stamp)) if (
                m.node == "plant_integrator" and m.state == StatusSample.RUNNING and not t0) else None, status_qos())
            assert probe.spin_until(lambda: len(got.get("state", ())) > 50 and t0, START_TIMEOUT_S, proc), \
                proc.poll()
            for _ in range(20):
                probe.spin_once(0.05)
                clock_publishers.append(probe.node.count_publishers("/clock"))
            probe.spin_until(lambda: proc.poll() is not None, 60)
    finally:
        stop(proc)
    _, err = proc.communicate(timeout=HANG_S)
    assert proc.returncode == 0, err[-2000:]
    assert clock_publishers and max(clock_publishers) == 0, clock_publishers       # no /clock in realtime
    origin = t0[0]
    # every stream sample k is stamped t0 + k x period, t0 the RUNNING's stamp (ROS time)
    for topic in ("state", "setpoint", "command", "tcp_deviation"):
        rows = got[topic]
        assert len(rows) > 50, topic
        assert all(stamp == origin + seq * PERIOD_NS for seq, stamp, _ in rows), (topic, rows[:3], origin)
    # one tick, one stamp: the state, the command and the deviation of seq k (and setpoint k) agree
    by_seq = {t: {seq: stamp for seq, stamp, _ in got[t]} for t in ("state", "setpoint", "command", "tcp_deviation")}
    common = set(by_seq["state"]) & set(by_seq["command"]) & set(by_seq["tcp_deviation"]) & set(by_seq["setpoint"])
    assert len(common) > 50
    assert all(len({by_seq[t][k] for t in by_seq}) == 1 for k in common)
    # joint_states carry the stamp of the state of their tick
    assert all((stamp - origin) % PERIOD_NS == 0 for _, stamp, _ in got["joint_states"])
    # on the node clock: a sample's stamp lies within a few periods of the publisher's now()
    # when it goes out (the setpoint a period ahead, as the generator hands it out; a late
    # timer of a loaded machine publishes some late: the median, printed, is a few periods)
    for topic, rows in got.items():
        lag = np.array([tx - stamp for _, stamp, tx in rows]) / PERIOD_NS
        print(f"\n{topic}: publication behind the stamp, periods: median {np.median(lag):.2f}, "
              f"min {lag.min():.2f}, max {lag.max():.2f} ({len(lag)} samples)")
        assert lag.min() > -2.0, topic              # never from the future (the setpoint's lead: 1)
        assert np.median(lag) < 5.0, topic
