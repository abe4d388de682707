"""The launcher supervises its nodes: a dead or hung node stops a lockstep run (a death at
once, a hang after STALL_S without progress) with a message naming it and a non-zero exit;
the bag stays readable."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from harness import HANG_S, Probe, launch_suite, node_pid

pytestmark = pytest.mark.ros


def _launch(cfg, tmp_path, name):
    return launch_suite(cfg, "--duration", "60", "--record", str(tmp_path), "--name", name)


def _wait_running(proc):
    """Until the plant publishes /clock (the run is stepping), then 1 s more."""
    with Probe("supervision_probe") as probe:
        probe.wait_running(proc)
    time.sleep(1.0)


@pytest.mark.parametrize("node, how", [
    ("axis_controller", signal.SIGKILL),
    pytest.param("tcp_deviation_monitor", signal.SIGKILL, marks=pytest.mark.slow),     # make test-slow
    ("axis_controller", signal.SIGSTOP)], ids=["kill-controller", "kill-monitor", "hang-controller"])
@pytest.mark.usefixtures("own_domain")      # it SIGKILLs DDS processes
def test_a_dead_or_hung_node_stops_the_run_naming_it(servo_config_path, tmp_path, node, how):
    proc = _launch(servo_config_path, tmp_path, "run")
    try:
        _wait_running(proc)
        pid = node_pid(proc.pid, node)
        t0 = time.monotonic()
        os.kill(pid, how)
        _, err = proc.communicate(timeout=HANG_S)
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
    # the launcher stopped the run itself, within communicate's bound, far short of its 60 s
    print(f"{node} {signal.Signals(how).name}: the launcher stopped the run {detected:.1f} s later")


def test_sigint_to_the_launcher_stops_everything_with_the_bag_closed(servo_config_path, tmp_path):
    proc = _launch(servo_config_path, tmp_path, "run")
    try:
        _wait_running(proc)
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=HANG_S)
    finally:
        if proc.poll() is None:         # hung: not left running into the next test's graph
            proc.kill()
    assert proc.returncode == 130
    from feed_axis_sim.bag.reader import read_run
    run = read_run(tmp_path / "run")
    # closed and readable, with the run up to the interrupt: every state from tick 0, in order
    seq = [m.seq for m in run.messages["state"]]
    assert seq and seq == list(range(len(seq)))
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
    # killed, not waited for: the hook hangs 600 s, beyond run's timeout
    out = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "launch", str(servo_config_path),
                          "--duration", "0.5", "--record", str(tmp_path), "--name", "run", "--json"],
                         capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    assert "node 'recorder' finished but its DDS teardown did not end" in out.stderr
    assert f"within {TEARDOWN_S:g} s" in out.stderr
    summary = json.loads(out.stdout)
    a = analyze(summary["bag"])
    assert a["messages"]["/state"]["received"] == a["messages"]["/state"]["expected"] == 500


def test_a_node_whose_teardown_hangs_leaves_by_itself_after_closing_its_outputs(tmp_path):
    """Without a launcher (``ros2 run``), a node stuck in its teardown leaves NODE_TEARDOWN_S
    later with the stacks on stderr and exit status 1, its outputs closed before."""
    script = '''
import time
from rclpy.node import Node
from rclpy.task import Future
from feed_axis_sim.nodes import run
run.NODE_TEARDOWN_S = 1.0

class Hung(Node):
    finished, exit_code = True, 0
    def __init__(self):
        super().__init__("hung_teardown")
        self.finished_future = Future()
    def on_stop_request(self):
        return False
    def close_outputs(self):
        print("outputs closed", flush=True)
    def destroy_node(self):
        time.sleep(600)

raise SystemExit(run.run_node(Hung))
'''
    # faulthandler ends it: far short of the 600 s it hangs, within run's timeout
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 1
    assert out.stdout.strip() == "outputs closed"
    assert "Timeout" in out.stderr and "destroy_node" in out.stderr
