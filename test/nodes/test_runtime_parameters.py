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


def _param(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "param", *args, "--timeout", str(ANSWER_S)],
                          capture_output=True, text=True, timeout=2 * ANSWER_S)


def test_gain_change_takes_effect_and_bad_changes_are_refused(servo_config_path):
    suite = launch_suite(servo_config_path, "--mode", "realtime", "--processes", "--duration", "300")
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            got = _param("get", "axis_controller", "controller.kv_per_min")
            if got.returncode == 0:
                break
            time.sleep(0.5)
        assert got.stdout.strip() == "2725.0"

        ok = _param("set", "axis_controller", "controller.kv_per_min", "3025.0")
        assert ok.returncode == 0, ok.stderr
        assert _param("get", "axis_controller", "controller.kv_per_min").stdout.strip() == "3025.0"

        bad = _param("set", "axis_controller", "controller.kv_per_min", "-5.0")
        assert bad.returncode == 1
        assert "parameter 'controller.kv_per_min': must be > 0" in bad.stderr
        assert _param("get", "axis_controller", "controller.kv_per_min").stdout.strip() == "3025.0"

        structural = _param("set", "axis_controller", "plant.motor.R", "1.0")
        assert structural.returncode == 1 and "structural" in structural.stderr

        tol = _param("set", "tcp_deviation_monitor", "monitor.tolerance", "1.0e-4")
        assert tol.returncode == 0, tol.stderr
        # a node without runtime parameters takes none; an unknown name is said to be unknown
        plant = _param("set", "plant_integrator", "plant.motor.R", "1.0")
        assert plant.returncode == 1 and "structural" in plant.stderr
        # the realtime profile's drive closes the velocity loop: its gains change on the plant
        ok = _param("set", "plant_integrator", "controller.k_p", "5")
        assert ok.returncode == 0, ok.stderr
        assert _param("get", "plant_integrator", "controller.k_p").stdout.strip() == "5.0"
        bad = _param("set", "plant_integrator", "controller.k_i", "-1.0")
        assert bad.returncode == 1 and "controller.k_i" in bad.stderr
        typo = _param("set", "axis_controller", "controller.kv_per_mn", "3000.0")
        assert typo.returncode == 1 and "not a parameter of this node" in typo.stderr
        # the generator's node-level parameters of the cell interfaces
        ok = _param("set", "setpoint_generator", "position_tolerance", "2.0e-5")
        assert ok.returncode == 0, ok.stderr
        bad = _param("set", "setpoint_generator", "position_tolerance", "-1.0")
        assert bad.returncode == 1 and "finite length > 0" in bad.stderr
        topic = _param("set", "setpoint_generator", "command_topic", "other")
        assert topic.returncode == 1 and "structural" in topic.stderr
        assert suite.poll() is None          # everything still running
    finally:
        stop(suite)
