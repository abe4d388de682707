"""Runtime parameter changes on a running suite: validated, with a reason when refused."""
from __future__ import annotations

import subprocess
import sys
import time

import pytest

from harness import START_TIMEOUT_S, launch_suite, stop

pytestmark = pytest.mark.ros


#: how long a node of the realtime run may take to answer: a guard against a hang on a loaded
#: machine, not a timing requirement
ANSWER_S = 60.0


def _cli(*args: str) -> subprocess.CompletedProcess:
    """``feed-axis-sim param ...`` as a user runs it."""
    return subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "param", *args, "--timeout", str(ANSWER_S)],
                          capture_output=True, text=True, timeout=2 * ANSWER_S)


def test_gain_change_takes_effect_and_bad_changes_are_refused(servo_config_path):
    from feed_axis_sim.param_client import ParameterClient
    suite = launch_suite(servo_config_path, "--mode", "realtime", "--processes", "--duration", "300")
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            got = _cli("get", "axis_controller", "controller.kv_per_min")
            if got.returncode == 0:
                break
            time.sleep(0.5)
        assert got.stdout.strip() == "2725.0"

        ok = _cli("set", "axis_controller", "controller.kv_per_min", "3025.0")
        assert ok.returncode == 0, ok.stderr
        assert _cli("get", "axis_controller", "controller.kv_per_min").stdout.strip() == "3025.0"

        bad = _cli("set", "axis_controller", "controller.kv_per_min", "-5.0")
        assert bad.returncode == 1
        assert "parameter 'controller.kv_per_min': must be > 0" in bad.stderr
        typo = _cli("set", "axis_controller", "controller.kv_per_mn", "3000.0")
        assert typo.returncode == 1 and "not a parameter of this node" in typo.stderr

        # the rest through what the command calls, one client session per node (a new
        # session's discovery of a busy node is most of a call)
        with ParameterClient("axis_controller", ANSWER_S) as controller:
            assert controller.get("controller.kv_per_min") == 3025.0      # the refused change left it
            accepted, why = controller.set("plant.motor.R", "1.0")
            assert not accepted and "structural" in why
        with ParameterClient("tcp_deviation_monitor", ANSWER_S) as monitor:
            assert monitor.set("monitor.tolerance", "1.0e-4") == (True, "")
        with ParameterClient("plant_integrator", ANSWER_S) as plant:
            # a node without runtime parameters takes none
            accepted, why = plant.set("plant.motor.R", "1.0")
            assert not accepted and "structural" in why
            # the realtime profile's drive closes the velocity loop: its gains change on the plant
            assert plant.set("controller.k_p", "5")[0]
            assert plant.get("controller.k_p") == 5.0
            accepted, why = plant.set("controller.k_i", "-1.0")
            assert not accepted and "controller.k_i" in why
        with ParameterClient("setpoint_generator", ANSWER_S) as generator:
            # the generator's node-level parameters of the cell interfaces
            assert generator.set("position_tolerance", "2.0e-5")[0]
            accepted, why = generator.set("position_tolerance", "-1.0")
            assert not accepted and "finite length > 0" in why
            accepted, why = generator.set("command_topic", "other")
            assert not accepted and "structural" in why
        assert suite.poll() is None          # everything still running
    finally:
        stop(suite)
