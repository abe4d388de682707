"""The node tests' harness: a suite launched in a subprocess, a probe node in the test
process, spinning it until the run steps (/clock) or a condition holds.

The waits here are bounded (a run that never starts fails the test, it does not hang it);
none of them is asserted on: how fast a loaded machine starts is not a test's business.
"""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

__all__ = ["START_TIMEOUT_S", "HANG_S", "launch_suite", "node_pid", "stop", "Probe"]

#: how long a suite may take to start on a loaded machine before a test gives up [s]
START_TIMEOUT_S = 60.0
#: how long a process may take to end once asked to (or once ended, to hand over its output) before
#: a test calls it hung [s]: a guard against a hang on a machine loaded many times over, not a timing
#: requirement (the nodes' own teardown bounds are the launcher's, tested where they are the subject)
HANG_S = 120.0


def launch_suite(config: Path | str, *args: str) -> subprocess.Popen[str]:
    """``feed-axis-sim launch config args`` in a subprocess (its environment: this test
    session's, DDS on loopback in this session's domain), stdout and stderr piped."""
    return subprocess.Popen([sys.executable, "-m", "feed_axis_sim.cli", "launch", str(config), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def node_pid(launcher_pid: int, node: str) -> int:
    """The pid of node process ``node`` started by the launcher ``launcher_pid``."""
    out = subprocess.run(["pgrep", "-P", str(launcher_pid), "-f", f"feed_axis_sim.nodes.{node}"],
                         capture_output=True, text=True)
    return int(out.stdout.split()[0])


def stop(proc: subprocess.Popen[str], timeout: float = HANG_S) -> None:
    """SIGTERM a process still running, SIGKILL it if it does not end within ``timeout``."""
    if proc.poll() is None:
        proc.terminate()
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


class Probe:
    """An rclpy node of the test process (in the default context), spun from the test's thread.

    Use as a context manager: rclpy is initialised on entry and shut down on exit.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.node: Any = None
        self.clock: list[float] = []        # [s] /clock as heard, once :meth:`hear_clock` subscribed
        self.origin_ns: int | None = None   # [ns] the stamp of the plant's RUNNING (realtime: t0 on ROS time)
        self._clock_sub: Any = None

    def __enter__(self) -> Probe:
        import rclpy
        rclpy.init()
        self.node = rclpy.create_node(self.name)
        return self

    def __exit__(self, *exc: object) -> None:
        import rclpy
        try:
            self.node.destroy_node()
        finally:
            rclpy.shutdown()

    def subscribe(self, msg_type: Any, topic: str, callback: Callable[[Any], None], qos: Any = 10) -> Any:
        return self.node.create_subscription(msg_type, topic, callback, qos)

    def hear_clock(self) -> None:
        """Hear the run's simulated time [s since tick 0] in :attr:`clock`: lockstep's /clock,
        or in realtime (no /clock there) the stamps of joint_states from the plant's tick 0,
        which its RUNNING status carries (best effort, as the realtime streams are)."""
        from feed_axis_sim.msg import RunStatus
        from rclpy.qos import qos_profile_sensor_data
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        from feed_axis_sim.nodes.qos import status_qos
        if self._clock_sub is not None:
            return
        origin: list[int] = []

        def on_status(m: Any) -> None:
            if m.node == "plant_integrator" and m.state == RunStatus.RUNNING and not origin:
                origin.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
                self.origin_ns = origin[0]

        def on_joints(m: Any) -> None:
            if origin and m.header.frame_id:
                self.clock.append(1e-9 * (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec - origin[0]))

        self._clock_sub = [
            self.subscribe(Clock, "/clock", lambda m: self.clock.append(m.clock.sec + 1e-9 * m.clock.nanosec),
                           qos_profile_sensor_data),
            self.subscribe(RunStatus, "run_status", on_status, status_qos()),
            self.subscribe(JointState, "joint_states", on_joints, 10)]

    def spin_once(self, timeout: float = 0.05) -> None:
        import rclpy
        rclpy.spin_once(self.node, timeout_sec=timeout)

    def spin_until(self, done: Callable[[], bool], timeout: float, proc: subprocess.Popen[str] | None = None,
                   period: float = 0.05) -> bool:
        """Spin until ``done()`` (True), ``timeout`` [s] passes or ``proc`` ends (False)."""
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline or (proc is not None and proc.poll() is not None):
                return False
            self.spin_once(period)
        return True

    def spin_for(self, seconds: float, period: float = 0.02) -> None:
        """Spin for ``seconds`` (the run goes on meanwhile)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin_once(period)

    def wait_running(self, proc: subprocess.Popen[str] | None = None, timeout: float = START_TIMEOUT_S) -> None:
        """Until the run steps (/clock, or joint_states after RUNNING); fails the test if it never does."""
        self.hear_clock()
        if not self.spin_until(lambda: bool(self.clock), timeout, proc):
            err = ""
            if proc is not None and proc.poll() is not None:
                err = proc.communicate(timeout=HANG_S)[1] or ""
            raise AssertionError(f"the run did not start: {None if proc is None else proc.poll()}\n{err[-4000:]}")
