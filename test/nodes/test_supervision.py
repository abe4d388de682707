"""The launcher supervises its nodes: a dead or hung node stops a lockstep run within 1 s
with a message naming it and a non-zero exit; the bag stays readable."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.ros


def _launch(cfg, tmp_path, name):
    return subprocess.Popen([sys.executable, "-m", "feed_axis_sim.cli", "launch", str(cfg), "--duration", "60",
                             "--record", str(tmp_path), "--name", name],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _node_pid(node: str, launcher_pid: int) -> int:
    out = subprocess.run(["pgrep", "-P", str(launcher_pid), "-f", f"feed_axis_sim.nodes.{node}"],
                         capture_output=True, text=True)
    return int(out.stdout.split()[0])


def _wait_running(tmp_path, name, timeout=40):
    """Until the plant publishes /clock (the run is stepping), then 1 s more."""
    import rclpy
    from rosgraph_msgs.msg import Clock
    rclpy.init()
    try:
        node = rclpy.create_node("supervision_probe")
        got = []
        node.create_subscription(Clock, "/clock", got.append, 10)
        deadline = time.monotonic() + timeout
        while not got and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert got, "the run did not start"
        node.destroy_node()
    finally:
        rclpy.shutdown()
    time.sleep(1.0)


@pytest.mark.parametrize("node, how", [("axis_controller", signal.SIGKILL), ("tcp_deviation_monitor", signal.SIGKILL),
                                       ("axis_controller", signal.SIGSTOP)], ids=["kill-controller", "kill-monitor", "hang-controller"])
def test_a_dead_or_hung_node_stops_the_run_naming_it(servo_config_path, tmp_path, node, how):
    proc = _launch(servo_config_path, tmp_path, "run")
    try:
        _wait_running(tmp_path, "run")
        pid = _node_pid(node, proc.pid)
        t0 = time.monotonic()
        os.kill(pid, how)
        _, err = proc.communicate(timeout=30)
        detected = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
        if how == signal.SIGSTOP:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    assert proc.returncode == 1
    assert node in err
    if how == signal.SIGKILL:
        assert "exited with code -9" in err
    else:
        assert "stalled" in err
    # detection within 1 s of the fault, plus the time to stop the other nodes
    assert detected < 1.0 + 1.5 + 3.0


def test_sigint_to_the_launcher_stops_everything_with_the_bag_closed(servo_config_path, tmp_path):
    proc = _launch(servo_config_path, tmp_path, "run")
    _wait_running(tmp_path, "run")
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=30)
    assert proc.returncode == 130
    from feed_axis_sim.bag.reader import read_run
    run = read_run(tmp_path / "run")
    assert len(run.messages["state"]) > 100
    assert subprocess.run(["pgrep", "-f", f"record_dir:={tmp_path}"], capture_output=True).returncode == 1


_HANG_IN_TEARDOWN = '''
import time
from feed_axis_sim.nodes import suite_node

_destroy = suite_node.SuiteNode.destroy_node


def destroy_node(self):
    if self.get_name() == "recorder":
        time.sleep(600)      # as Fast DDS spins deleting a participant: no signal ends it
    _destroy(self)


suite_node.SuiteNode.destroy_node = destroy_node
'''


def test_a_node_whose_dds_teardown_hangs_after_its_report_is_killed_and_its_exit_code_stands(
        servo_config_path, tmp_path):
    """The recorder, after the bag is closed and its report written, hangs in its teardown (a
    sitecustomize on the nodes' path makes it): the launcher kills it TEARDOWN_S later, the
    run succeeds with a warning that names it, and the bag is complete."""
    from feed_axis_sim.analysis.analyzer import analyze
    from feed_axis_sim.launcher import TEARDOWN_S
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(_HANG_IN_TEARDOWN)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(hook), os.environ.get("PYTHONPATH")]))}
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "launch", str(servo_config_path),
                          "--duration", "0.5", "--record", str(tmp_path), "--name", "run", "--json"],
                         capture_output=True, text=True, timeout=120, env=env)
    took = time.monotonic() - t0
    assert out.returncode == 0, out.stderr
    assert "node 'recorder' finished but its DDS teardown did not end" in out.stderr
    # killed, not waited for: far short of the 600 s the hook hangs (start-up on a loaded
    # machine takes tens of seconds)
    assert took < TEARDOWN_S + 85.0
    summary = json.loads(out.stdout)
    a = analyze(summary["bag"])
    assert a["messages"]["/state"]["received"] == a["messages"]["/state"]["expected"] == 500


def test_a_node_whose_teardown_hangs_leaves_by_itself_after_closing_its_outputs(tmp_path):
    """Without a launcher (``ros2 run``), a node stuck in its teardown leaves NODE_TEARDOWN_S
    later with the stacks on stderr and exit status 1, its outputs closed before."""
    script = '''
import time
from rclpy.node import Node
from feed_axis_sim.nodes import run
run.NODE_TEARDOWN_S = 1.0

class Hung(Node):
    finished, exit_code = True, 0
    def __init__(self):
        super().__init__("hung_teardown")
    def close_outputs(self):
        print("outputs closed", flush=True)
    def destroy_node(self):
        time.sleep(600)

raise SystemExit(run.run_node(Hung))
'''
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert out.returncode == 1
    assert time.monotonic() - t0 < 60.0         # far short of the 600 s it hangs
    assert out.stdout.strip() == "outputs closed"
    assert "Timeout" in out.stderr and "destroy_node" in out.stderr
