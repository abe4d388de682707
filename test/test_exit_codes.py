"""One table of exit codes: the module, the README and docs/faults.md say the same, the nodes
exit with the table's codes (a divergence, a refused parameter) and the launcher passes a
node's own code on."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from installed import package_prefix

from feed_axis_sim import exit_codes
from feed_axis_sim.launcher import LaunchError

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_and_the_faults_doc_list_the_modules_codes():
    readme = (ROOT / "README.md").read_text()
    line = re.search(r"Exit status: (.*?)\(", readme, re.S).group(1)
    assert {int(c) for c in re.findall(r"(\d+) [a-z]", line)} == set(exit_codes.MEANING)
    faults = (ROOT / "docs/faults.md").read_text()
    table = faults.split("## Exit status", 1)[1].split("##", 1)[0]
    assert {int(c) for c in re.findall(r"^\| (\d+) \|", table, re.M)} == set(exit_codes.MEANING)


def test_the_launcher_passes_a_nodes_parameter_bag_and_divergence_codes_on():
    assert [LaunchError("x", c).code for c in (2, 3, 4)] == [exit_codes.PARAMETER, exit_codes.BAG,
                                                             exit_codes.DIVERGED]
    assert [LaunchError("x", c).code for c in (1, -9, None, 5)] == [exit_codes.FAILED] * 4


@pytest.mark.ros
@pytest.mark.parametrize("deployment", [(), ("--container",)], ids=["processes", "composed"])
def test_a_diverging_plant_ends_the_launch_with_the_divergence_code(servo_config_path, deployment):
    """The plant integrator's divergence (a viscous friction the plant step cannot integrate)
    ends its process, or the composed one, with DIVERGED, and `launch` passes it on."""
    out = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "launch", str(servo_config_path),
                          "--duration", "0.2", "--set", "plant.friction.b_v=100", *deployment],
                         capture_output=True, text=True, timeout=180)
    assert out.returncode == exit_codes.DIVERGED, out.stderr
    assert "diverged" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.ros
def test_a_node_refuses_a_bad_parameter_with_the_parameter_code(tmp_path):
    """A node executable started with a parameter its schema refuses exits with PARAMETER."""
    from feed_axis_sim.launcher import ros_environment
    exe = package_prefix() / "lib/feed_axis_sim/axis_controller"
    out = subprocess.run([str(exe), "--ros-args", "--params-file", str(ROOT / "config/servo_axis.yaml"),
                          "-p", "controller.kv_per_min:=-1.0"], capture_output=True, text=True, timeout=120,
                         env=ros_environment())
    assert out.returncode == exit_codes.PARAMETER, out.stderr


@pytest.mark.ros
@pytest.mark.parametrize("args, code", [(("-p", "bag:=/nonexistent/bag"), exit_codes.BAG),
                                        (("-p", "bag:=x", "-p", "rate:=-1.0"), exit_codes.PARAMETER)],
                         ids=["missing_bag", "bad_rate"])
def test_the_bag_player_exits_with_the_bag_or_the_parameter_code(args, code):
    """A bag it cannot read: BAG; a parameter it refuses: PARAMETER (the table's codes)."""
    from feed_axis_sim.launcher import ros_environment
    exe = Path(sys.prefix) / "lib/feed_axis_sim/bag_player"
    out = subprocess.run([str(exe), "--ros-args", *args], capture_output=True, text=True, timeout=120,
                         env=ros_environment())
    assert out.returncode == code, out.stderr


def test_a_node_process_killed_by_a_fatal_signal_leaves_its_python_traceback_in_its_log():
    """The launcher's node environment turns on faulthandler: a SIGSEGV in a native library
    (here a read of address 0) writes where in Python it happened, not an empty log."""
    from feed_axis_sim.launcher import ros_environment
    out = subprocess.run([sys.executable, "-c", "import ctypes\n\ndef read_null():\n    ctypes.string_at(0)\n\nread_null()"],
                         capture_output=True, text=True, timeout=60, env=ros_environment())
    assert out.returncode == -11
    assert "Segmentation fault" in out.stderr and "read_null" in out.stderr, out.stderr
