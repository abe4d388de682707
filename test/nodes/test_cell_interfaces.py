"""The cell interfaces of a running suite (realtime): MoveAxes action, joint_trajectory, a
ros2_control command stream, run_control, runtime gains, and a second, namespaced machine."""
from __future__ import annotations

import re
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from harness import launch_suite, stop

pytestmark = pytest.mark.ros

KV = 2725.0 / 60.0          # [1/s] controller.kv_per_min of servo_axis.yaml
TOL = 10e-6                 # [m] the generator's default position_tolerance


def _launch(config: Path, *extra: str) -> subprocess.Popen:
    return launch_suite(config, "--mode", "realtime", "--container", "--duration", "120", *extra)


class Client:
    """An rclpy node of the test process in a context of its own, spun from the test's thread."""

    def __init__(self, ns: str = "") -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from feed_axis_sim.action import MoveAxes
        from feed_axis_sim.msg import AxisSetpoint
        from feed_axis_sim.srv import RunControl
        from rcl_interfaces.srv import SetParameters
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("cell_test_client", namespace=ns or "/", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.joints: list = []
        self.diags: list = []
        self.setpoints: list = []
        self.node.create_subscription(JointState, "joint_states", self.joints.append, 50)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 50)
        from rcl_interfaces.msg import Log
        self.log: list = []          # /rosout: what the nodes log
        self.node.create_subscription(Log, "/rosout", self.log.append, QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self._setpoint_sub = None
        self._setpoint_args = (AxisSetpoint, "setpoint", self.setpoints.append, QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.set_params = self.node.create_client(SetParameters, "axis_controller/set_parameters")
        self.move = ActionClient(self.node, MoveAxes, "move_axes")
        self.run_control = self.node.create_client(RunControl, "run_control")
        self.pub_traj = self.node.create_publisher(JointTrajectory, "joint_trajectory", 10)
        self.pub_cmd = self.node.create_publisher(JointState, "joint_commands", 10)
        self.MoveAxes, self.RunControl = MoveAxes, RunControl

    def spin(self, seconds: float = 0.0, until=None, timeout: float = 20.0) -> bool:
        end = time.monotonic() + (seconds if until is None else timeout)
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)
            if until is not None and until():
                return True
        return until is None

    def wait(self, future, timeout: float = 20.0):
        assert self.spin(until=future.done, timeout=timeout), "no answer"
        return future.result()

    def x(self) -> float:
        return self.joints[-1].position[0]

    def set_controller(self, name: str, value: float):
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters
        assert self.set_params.wait_for_service(timeout_sec=10)
        v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        req = SetParameters.Request(parameters=[Parameter(name=name, value=v)])
        return self.wait(self.set_params.call_async(req)).results[0]

    def watch_setpoints(self, on: bool) -> None:
        """The 1 kHz setpoint stream, only while a test needs it: this client is spun from the
        test's thread and must keep up with its other inputs (action feedback)."""
        if on and self._setpoint_sub is None:
            self.setpoints.clear()
            self._setpoint_sub = self.node.create_subscription(*self._setpoint_args)
        elif not on and self._setpoint_sub is not None:
            self.node.destroy_subscription(self._setpoint_sub)
            self._setpoint_sub = None

    def run_started(self) -> bool:
        """joint_states flow (the plant runs) and the generator has had time to take the run."""
        return self.spin(until=lambda: len(self.joints) > 5, timeout=30) and self.spin(0.5)

    def at_rest(self) -> float:
        """The axis position once joint_states show it standing still."""
        assert self.spin(until=lambda: abs(self.joints[-1].velocity[0]) < 1e-5, timeout=10)
        return self.x()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.shutdown()


@pytest.fixture(scope="module")
def quiet_config(servo_config_path, tmp_path_factory) -> Path:
    """servo_axis.yaml without the cycle's moves: the axis stands at mid-stroke until the cell
    moves it, run on the machine's realtime profile (copied beside it: 4 ms cycle, a command
    slot of one period, the velocity loop in the drive), composed in one process. These tests
    are about the interfaces, not the contour monitoring: a node of a loaded machine can stall
    for tens of ms, and the following-error alarm would latch for the rest of the run, so its
    limit is 20 mm here."""
    edits = {"waypoints: [0.8, 0.4]": "waypoints: [0.4]",
             "following_error_limit: 2.0e-3": "following_error_limit: 2.0e-2"}
    profile_edits: dict[str, str] = {}
    folder = tmp_path_factory.mktemp("cell")
    (folder / "realtime").mkdir()
    for src, dst, changes in ((servo_config_path, folder / "servo_axis.yaml", edits),
                              (servo_config_path.parent / "realtime/servo_axis.yaml",
                               folder / "realtime/servo_axis.yaml", profile_edits)):
        text = src.read_text()
        for old, new in changes.items():
            assert text.count(old) == 1, old
            text = text.replace(old, new)
        dst.write_text(text)
    return folder / "servo_axis.yaml"


@pytest.fixture(scope="module")
def servo(quiet_config):
    proc = _launch(quiet_config)
    client = Client()
    try:
        assert client.move.wait_for_server(timeout_sec=30), "no move_axes server"
        assert client.run_started()
        yield client
    finally:
        client.close()
        stop(proc)


def _send_goal(client: Client, target: float | list[float], feed: float, axes: list[str] | None = None):
    """(the goal handle, accepted or not; its feedback as it comes)."""
    targets = target if isinstance(target, list) else [target]
    goal = client.MoveAxes.Goal(axis_names=axes or ["x"], target_position=targets, feed=feed)
    feedback: list = []
    handle = client.wait(client.move.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback)))
    return handle, feedback


def _goal(client: Client, target: float, feed: float):
    handle, feedback = _send_goal(client, target, feed)
    assert handle.accepted
    return handle, feedback


def _rejected_with(client: Client, why: str, *goal: object, **kw: object) -> None:
    """The goal is rejected at the goal response, and the generator logs why (/rosout) and
    says it on /diagnostics."""
    n_log = len(client.log)
    handle, _ = _send_goal(client, *goal, **kw)      # type: ignore[arg-type]
    assert not handle.accepted
    logged = lambda: any(m.name.endswith("setpoint_generator") and "move_axes goal refused" in m.msg  # noqa: E731
                         and why in m.msg for m in client.log[n_log:])
    assert client.spin(until=logged, timeout=10), [m.msg for m in client.log[n_log:]]
    assert client.spin(until=_warned(client, why), timeout=5)


def _peak_following_error(result) -> float:
    return float(re.search(r"peak following error ([0-9.]+) um", result.message).group(1)) * 1e-6


def test_move_axes_arrives_and_reports_progress_peaks_and_time(servo):
    feed = 0.1
    handle, feedback = _goal(servo, 0.3, feed)
    res = servo.wait(handle.get_result_async(), timeout=25)
    servo.spin(0.3)                       # feedback and result travel apart: the last feedback
    r = res.result
    assert res.status == 4 and r.success, r.message                 # SUCCEEDED
    assert abs(r.final_position[0] - 0.3) <= TOL
    # 0.1 m at 0.1 m/s from standstill: 1.05 s planned on the generator's clock, then settling
    # into the tolerance (how long that takes a loaded machine is printed)
    assert r.time_s > 1.0
    assert len(feedback) > 5 and feedback[-1].progress == pytest.approx(1.0)
    assert all(0.0 <= f.progress <= 1.0 for f in feedback)
    assert all(b.progress >= a.progress for a, b in zip(feedback, feedback[1:]))
    assert r.peak_tcp_deviation[0] > 0.0 and r.peak_tcp_deviation[1] == 0.0 == r.peak_tcp_deviation[2]
    peak = _peak_following_error(r)
    assert max(abs(f.following_error[0]) for f in feedback) <= peak + 0.05e-6   # the message rounds to 0.1 um
    # With full velocity feed-forward the cruise lag (the controller's own following error) is
    # a small fraction of the P loop's feed / kv = 2.2 mm; the next test measures kv itself.
    # The median, because a node stalled by CPU contention shows in the peak.
    cruise = [abs(f.following_error[0]) for f in feedback if 0.3 < f.progress < 0.7]
    assert len(cruise) > 5
    lag = float(np.median(cruise))
    assert 0.0 < peak and lag < 0.25 * feed / KV, (lag, peak)
    print(f"\nmove at {feed} m/s, k_FF = 1: cruise following error {lag * 1e6:.1f} um, peak {peak * 1e6:.1f} um "
          f"(feed/kv {feed / KV * 1e6:.0f} um), time {r.time_s:.3f} s, "
          f"peak TCP deviation {r.peak_tcp_deviation[0] * 1e6:.1f} um")


def test_following_error_without_feed_forward_is_feed_over_kv(servo):
    """A P position loop over a velocity loop with integral action lags by v / kv at a
    constant feed: the cruise of a move with the gains changed at runtime (kv 500 /min,
    k_FF = 0) measures the new kv. The feedback's following error is the controller's own
    (setpoint and feedback of one tick), so the realtime round trip does not enter it."""
    feed, kv = 0.02, 500.0 / 60.0
    assert servo.set_controller("controller.kv_per_min", 500.0).successful
    assert servo.set_controller("controller.k_FF", 0.0).successful
    try:
        handle, feedback = _goal(servo, 0.35, feed)              # 0.05 m: 2.5 s at the feed
        res = servo.wait(handle.get_result_async(), timeout=25)
    finally:
        assert servo.set_controller("controller.k_FF", 1.0).successful
        assert servo.set_controller("controller.kv_per_min", KV * 60.0).successful
    assert res.result.success, res.result.message
    cruise = [f.following_error[0] for f in feedback if 0.3 < f.progress < 0.7]
    assert len(cruise) > 10
    lag = float(np.median(cruise))
    assert lag == pytest.approx(feed / kv, rel=0.1), (lag, feed / kv)      # moving towards +x
    print(f"\ncruise at {feed} m/s, kv {kv * 60:.0f} /min, k_FF = 0: following error {lag * 1e6:.1f} um, "
          f"feed/kv {feed / kv * 1e6:.1f} um")


def test_an_out_of_range_gain_is_refused_with_a_reason(servo):
    r = servo.set_controller("controller.kv_per_min", -5.0)
    assert not r.successful and "kv_per_min" in r.reason


@pytest.mark.parametrize("goal, why", [
    ((0.5, 0.1, ["q"]), "unknown joint 'q'"),
    ((0.95, 0.1), "outside the travel"),
    ((0.3, 0.0), "the feed must be finite and > 0"),
    ((0.3, -0.1), "the feed must be finite and > 0"),
    ((0.3, float("nan")), "the feed must be finite and > 0"),
    ((0.3, 0.7), "above the axis limit 0.6 m/s"),
    ((float("nan"), 0.1), "non-finite target"),
    (([0.3, 0.4], 0.1), "2 targets for 1 axes"),
], ids=["unknown-axis", "travel", "zero-feed", "negative-feed", "nan-feed", "feed-above-limit", "nan-target",
        "count"])
def test_move_axes_rejects_a_goal_that_cannot_run_at_the_goal_response(servo, goal, why):
    _rejected_with(servo, why, *goal)


def _warned(client: Client, text: str):
    from diagnostic_msgs.msg import DiagnosticStatus
    return lambda: any(s.name.endswith("setpoint_generator") and s.level == DiagnosticStatus.WARN and text in s.message
                       for d in client.diags for s in d.status)


def _settled_at(client: Client, x: float, tol: float = 20e-6, timeout: float = 5.0, hold: int = 20) -> bool:
    """The axis has come to rest within tol of x: the last ``hold`` joint_states (0.2 s at
    100 Hz) all within tol, the last one slower than 0.1 mm/s."""
    def settled() -> bool:
        last = client.joints[-hold:]
        return (len(last) == hold and all(abs(j.position[0] - x) < tol for j in last)
                and abs(last[-1].velocity[0]) < 1e-4)
    return client.spin(until=settled, timeout=timeout)


def test_joint_trajectory_moves_the_axis_to_its_last_point(servo):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    x0 = servo.at_rest()
    x1, x2 = x0 - 0.02, x0 - 0.04                 # 40 mm down from where the axis stands
    traj = JointTrajectory(joint_names=["x"])
    traj.points = [JointTrajectoryPoint(positions=[x1], time_from_start=Duration(sec=0, nanosec=400_000_000)),
                   JointTrajectoryPoint(positions=[x2], time_from_start=Duration(sec=0, nanosec=800_000_000))]
    servo.pub_traj.publish(traj)
    assert _settled_at(servo, x2), servo.x()
    # invalid input is refused, changes nothing and shows on /diagnostics
    bad = JointTrajectory(joint_names=["q7"], points=[JointTrajectoryPoint(positions=[0.1])])
    servo.pub_traj.publish(bad)
    assert servo.spin(until=_warned(servo, "unknown joint 'q7'"), timeout=5)
    assert abs(servo.x() - x2) < 20e-6


def test_command_stream_drives_the_axis(servo):
    from sensor_msgs.msg import JointState
    x0, n = servo.at_rest(), 50
    x1 = x0 + 0.02                      # 20 mm in 0.5 s at 100 Hz, as TopicBasedSystem publishes
    for k in range(n + 1):
        cmd = JointState(name=["x"], position=[x0 + (x1 - x0) * k / n])
        cmd.header.stamp = servo.node.get_clock().now().to_msg()
        servo.pub_cmd.publish(cmd)
        servo.spin(0.01)
    assert _settled_at(servo, x1), servo.x()


def test_run_control_stop_holds_the_position(servo):
    req = servo.RunControl.Request(action=servo.RunControl.Request.STOP)
    resp = servo.wait(servo.run_control.call_async(req))
    assert resp.success and "stopped" in resp.message
    servo.spin(0.3)
    servo.watch_setpoints(True)
    try:
        assert servo.spin(until=lambda: len(servo.setpoints) > 0, timeout=5)
        held = servo.setpoints[-1].position[0]
        servo.spin(1.0)
        assert len(servo.setpoints) > 100
        assert all(sp.position[0] == held and sp.velocity[0] == 0.0 for sp in servo.setpoints)
    finally:
        servo.watch_setpoints(False)
    assert _settled_at(servo, held)
    _rejected_with(servo, "the run is stopped", 0.3, 0.1)       # stopped: goals are rejected
    resp = servo.wait(servo.run_control.call_async(servo.RunControl.Request(action=servo.RunControl.Request.START)))
    assert resp.success


def test_reset_acknowledges_a_drive_alarm_at_the_actual_position(servo):
    """A contour limit of 50 um set at runtime trips on a 0.1 m/s move: the goal aborts on the
    alarm, new goals are refused until run_control RESET, which takes the setpoint over where
    the axis stopped; the controller acknowledges the alarm there and the next goal arrives."""
    # a goal that arrives leaves the setpoint holding (the cycle START resumed may still move)
    handle, _ = _goal(servo, 0.35, 0.1)
    res = servo.wait(handle.get_result_async(), timeout=25)
    assert res.result.success, res.result.message
    assert _settled_at(servo, 0.35)
    assert servo.set_controller("limits.following_error_limit", 50e-6).successful
    try:
        handle, _ = _goal(servo, 0.30, 0.1)
        res = servo.wait(handle.get_result_async(), timeout=25)
        assert not res.result.success and "drive alarm" in res.result.message, res.result.message
    finally:
        assert servo.set_controller("limits.following_error_limit", 2.0e-2).successful
    assert servo.spin(until=lambda: abs(servo.joints[-1].velocity[0]) < 1e-5, timeout=10)   # halted
    _rejected_with(servo, "the drive is in alarm", 0.3, 0.1)    # rejected at the goal response
    # every other input says the same while the drive is in alarm: a trajectory, START
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    traj = JointTrajectory(joint_names=["x"], points=[JointTrajectoryPoint(
        positions=[0.3], time_from_start=Duration(sec=0, nanosec=500_000_000))])
    servo.pub_traj.publish(traj)
    assert servo.spin(until=_warned(servo, "joint_trajectory refused: the drive is in alarm"), timeout=5)
    start = servo.RunControl.Request(action=servo.RunControl.Request.START)
    resp = servo.wait(servo.run_control.call_async(start))
    assert not resp.success and "RESET first" in resp.message, resp.message
    req = servo.RunControl.Request(action=servo.RunControl.Request.RESET)
    resp = servo.wait(servo.run_control.call_async(req))
    assert resp.success and "actual position" in resp.message, resp.message
    x0 = servo.at_rest()
    deadline = time.monotonic() + 10
    while True:                     # START once the alarm is acknowledged: it does not trip again
        resp = servo.wait(servo.run_control.call_async(start))
        if resp.success or time.monotonic() > deadline:
            break
        servo.spin(0.1)
    assert resp.success, resp.message
    assert servo.at_rest() == pytest.approx(x0, abs=50e-6)
    assert servo.wait(servo.run_control.call_async(start)).success     # and stays acknowledged
    deadline = time.monotonic() + 10
    while True:                     # the alarm clears within a tick of the takeover
        handle, _ = _send_goal(servo, x0 + 0.01, 0.05)
        if handle.accepted or time.monotonic() > deadline:
            break
        servo.spin(0.1)
    assert handle.accepted
    res = servo.wait(handle.get_result_async(), timeout=25)
    assert res.result.success, res.result.message


def test_a_second_machine_answers_under_its_own_namespace(servo, tmp_path, quiet_config):
    """A second machine under /m2 beside the one of the root namespace: /m2/move_axes is m2's
    (its refusal comes from m2's generator), the root machine's stream goes on untouched,
    and m2's bag holds only m2's topics. (Two realtime suites fill both cores of this
    machine, so the test asks for answers, not for motion quality.)"""
    import yaml
    m2 = _launch(quiet_config, "--namespace", "m2", "--duration", "3", "--record", str(tmp_path), "--name", "m2")
    client = Client("/m2")
    try:
        assert client.move.wait_for_server(timeout_sec=30)
        assert client.run_started()
        assert {ns for n, ns in client.node.get_node_names_and_namespaces() if n == "setpoint_generator"} == {"/", "/m2"}
        handle, _ = _send_goal(client, 0.95, 0.1)
        assert not handle.accepted
        assert client.spin(until=lambda: any(m.name == "m2.setpoint_generator" and "outside the travel" in m.msg
                                             for m in client.log), timeout=10)
        n_root = len(servo.joints)
        servo.spin(0.5)
        assert len(servo.joints) > n_root                  # the root machine runs on
        m2.wait(timeout=60)
        assert m2.returncode == 0, m2.stderr.read()
    finally:
        client.close()
        stop(m2)
    meta = yaml.safe_load((tmp_path / "m2" / "metadata.yaml").read_text())
    names = [t["topic_metadata"]["name"] for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]]
    assert "/m2/setpoint" in names and all(n.startswith("/m2/") for n in names), names
