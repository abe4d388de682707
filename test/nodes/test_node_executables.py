"""The installed ROS 2 layout, and each node executable started as `ros2 run` would start it."""
from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

import pytest

from installed import package_prefix

from feed_axis_sim.launcher import NODES, ros_environment
from harness import Probe

pytestmark = pytest.mark.ros

PREFIX = package_prefix()
ALL_NODES = NODES + ("recorder", "bag_player")


def test_installed_layout_is_that_of_an_ament_python_package():
    assert (PREFIX / "share/ament_index/resource_index/packages/feed_axis_sim").exists()
    assert (PREFIX / "share/feed_axis_sim/package.xml").exists()
    assert (PREFIX / "share/feed_axis_sim/config/servo_axis.yaml").exists()
    assert list((PREFIX / "share/feed_axis_sim/launch").glob("*.launch.py"))
    for node in ALL_NODES:
        exe = PREFIX / "lib/feed_axis_sim" / node
        assert exe.is_file() and os.access(exe, os.X_OK), node
    # the interface package, built by rosidl
    assert (PREFIX / "share/feed_axis_sim/msg/PlantState.msg").exists()
    from feed_axis_sim.msg import PlantState  # noqa: F401


@pytest.fixture()
def probe():
    """An rclpy node in the test process that feeds a node under test and listens to it."""
    with Probe("probe") as p:
        yield p


def _start(node: str, *extra: str) -> subprocess.Popen:
    cfg = Path(__file__).resolve().parents[2] / "config/servo_axis.yaml"
    return subprocess.Popen([str(PREFIX / "lib/feed_axis_sim" / node), "--ros-args", "--params-file",
                             str(cfg), "-p", "clock_mode:=realtime", "-p", "duration:=20.0", *extra],
                            env=ros_environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def _inputs(node):
    """Publishers of a setpoint and a state stream, for the nodes that need them, as the
    suite's own: the plant's RUNNING first (realtime: the run's tick 0 on the probe's ROS
    time, in its header stamp), then samples stamped t0 + seq x period."""
    from feed_axis_sim.msg import AxisSetpoint, PlantState, RunStatus
    from std_msgs.msg import Header

    from feed_axis_sim.nodes.qos import status_qos
    sp_pub = node.create_publisher(AxisSetpoint, "setpoint", 10)
    st_pub = node.create_publisher(PlantState, "state", 10)
    status = node.create_publisher(RunStatus, "run_status", status_qos())
    t0 = node.get_clock().now().to_msg()
    status.publish(RunStatus(header=Header(stamp=t0), node="plant_integrator", state=RunStatus.RUNNING,
                             mode="realtime", origin_s=time.perf_counter()))

    def feed():
        sp = AxisSetpoint(header=Header(stamp=t0), axis_names=["x"], position=[0.4], velocity=[0.0],
                          acceleration=[0.0])
        st = PlantState(header=Header(stamp=t0), machine="servo_axis", x=[0.0] * 13, axis_position=[0.4],
                        axis_velocity=[0.0], motor_speed=[0.0], motor_current=[0.0], motor_torque=[0.0],
                        load_position=[0.4], electrical_power=[0.0], energy_motoring=[0.0])
        sp_pub.publish(sp)
        st_pub.publish(st)
    return feed


@pytest.mark.parametrize("node, topic, msg_type, needs_inputs", [
    ("axis_controller", "command", "DriveCommand", True),
    ("tcp_deviation_monitor", "tcp_deviation", "TcpDeviation", True),
])
def test_node_executable_starts_with_the_params_file_and_publishes(probe, node, topic, msg_type, needs_inputs):
    """The consumers answer what they are fed (the generator and the plant start with the
    graph: test_standalone_start.py)."""
    import feed_axis_sim.msg as fam
    pnode = probe.node
    got = []
    from rclpy.qos import qos_profile_sensor_data       # the realtime streams are best effort
    pnode.create_subscription(getattr(fam, msg_type), topic, got.append, qos_profile_sensor_data)
    feed = _inputs(pnode) if needs_inputs else None
    proc = _start(node)
    try:
        deadline = time.monotonic() + 30
        while not got and time.monotonic() < deadline and proc.poll() is None:
            if feed:
                feed()
            probe.spin_once(0.05)
        assert got, f"{node} published nothing on {topic}: {proc.poll()}"
    finally:
        proc.terminate()
        out = proc.communicate(timeout=10)[0].decode()
    assert "Traceback" not in out, out


def test_recorder_executable_writes_what_it_hears(probe, tmp_path):
    from feed_axis_sim.msg import RunStatus
    pnode = probe.node
    feed = _inputs(pnode)
    from feed_axis_sim.nodes.qos import status_qos
    status = pnode.create_publisher(RunStatus, "run_status", status_qos())
    proc = _start("recorder", "-p", f"record_dir:={tmp_path}", "-p", "run_name:=rec")
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and proc.poll() is None and not (
                pnode.count_subscribers("state") and pnode.count_subscribers("setpoint")):
            probe.spin_once(0.05)
        for _ in range(20):                    # both sides of the match settle
            probe.spin_once(0.05)
        for _ in range(40):                    # once it listens, give it a stream, then the end
            feed()
            probe.spin_once(0.02)
        for _ in range(20):
            status.publish(RunStatus(node="plant_integrator", state=RunStatus.DONE))
            probe.spin_once(0.05)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    from feed_axis_sim.bag.reader import read_run
    run = read_run(tmp_path / "rec")
    assert run.messages.get("state") and run.messages.get("setpoint")
    assert run.machine == "servo_axis"


def _catches_sigterm(pid: int) -> bool:
    """The process has installed its own SIGTERM handler (the entry point's stop request):
    bit 15 of /proc/PID/status SigCgt; the interpreter alone catches SIGINT only."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> 14 & 1)
    return False


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
@pytest.mark.parametrize("after_s", [0.0, 3.0])
def test_sigint_at_any_moment_of_the_start_up_ends_the_node_with_0(mode, after_s):
    """Ctrl-C of `ros2 launch` reaches every node at once, some still importing rclpy and
    numpy (0 s after the entry point took the stop request over, the first thing it does),
    some waiting for their peers (3 s): each ends with 0, never with the -2 of a
    KeyboardInterrupt inside an import."""
    import signal
    proc = _start("setpoint_generator", "-p", f"clock_mode:={mode}")
    deadline = time.monotonic() + 60
    while not _catches_sigterm(proc.pid) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.002)
    time.sleep(after_s)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out.decode()[-2000:]
