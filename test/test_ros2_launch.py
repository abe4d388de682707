"""The launch files under upstream `ros2 launch` (ros2launch, launch, launch_ros), where those
are installed: they are on no registry reachable here, so CI skips this module and
docs/ros_cell.md lists the by-hand run (a venv outside the repository with the upstream sources).

Every documented argument value passed from a shell starts a run that ends with 0; the default
runs log no warning; a refused value and a failing node give one line and exit 1; a run that
never started leaves no bag."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("ros2launch", reason="upstream ros2launch is not installed (no registry serves it)")
pytest.importorskip("launch_ros.actions")

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]


def _ros2_launch(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)       # a fresh interpreter sets its own library path
    code = "import sys; from ros2cli.cli import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, "launch", "feed_axis_sim", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _problems(out: subprocess.CompletedProcess[str]) -> list[str]:
    return [ln for ln in (out.stdout + out.stderr).splitlines() if "WARN" in ln or "ERROR" in ln]


@pytest.mark.parametrize("args", [
    ("clock_mode:=lockstep", "container:=auto"), ("clock_mode:=lockstep", "container:=true"),
    ("clock_mode:=realtime", "container:=false", "duration:=1.0"),
    ("clock_mode:=realtime", "realtime_profile:=auto", "duration:=1.0"),
    ("clock_mode:=realtime", f"realtime_profile:={ROOT / 'config/realtime/servo_axis.yaml'}", "duration:=1.0"),
    ("record:=false", "use_sim_time:=false", "namespace:=m1")], ids=lambda a: " ".join(a))
def test_documented_values_from_a_shell_run_and_end_with_0(args, tmp_path):
    out = _ros2_launch("servo_axis.launch.py", "duration:=0.3", *args, "run_name:=r", cwd=tmp_path)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    if "clock_mode:=realtime" not in args:
        # (in realtime a loaded machine misses slots, and says so: whether they hold is bench/'s)
        assert _problems(out) == []


@pytest.mark.parametrize("machine", ["servo_axis", "stepper_stage", "gantry"])
def test_the_default_run_logs_no_warning(machine, tmp_path):
    out = _ros2_launch(f"{machine}.launch.py", "run_name:=d", cwd=tmp_path, timeout=600)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    assert _problems(out) == []
    assert (tmp_path / "bags/d/metadata.yaml").is_file()


def test_realtime_profile_none_runs_the_file_as_it_is_and_warns_at_warn(tmp_path):
    out = _ros2_launch("servo_axis.launch.py", "clock_mode:=realtime", "realtime_profile:=none", "duration:=0.5",
                       "record:=false", cwd=tmp_path)
    assert any(ln.startswith("[WARNING] [feed_axis_sim]: ") and "realtime_profile:=auto" in ln
               for ln in out.stdout.splitlines() + out.stderr.splitlines())


def test_a_refused_value_is_one_line_and_exit_1(tmp_path):
    out = _ros2_launch("servo_axis.launch.py", "clock_mode:=bogus", cwd=tmp_path)
    lines = [ln for ln in (out.stdout + out.stderr).splitlines() if "bogus" in ln]
    assert out.returncode == 1 and lines == ["[feed_axis_sim] launch argument clock_mode:='bogus' is not one of "
                                             "lockstep, realtime"], out.stdout + out.stderr
    assert "Caught exception" not in out.stdout + out.stderr


def test_a_node_that_fails_at_start_stops_the_launch_and_leaves_no_bag(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "config/servo_axis.yaml").read_text().replace("k_FF: 1.0 ", "k_FF: -1.0 "))
    out = _ros2_launch("servo_axis.launch.py", f"params_file:={bad}", "run_name:=never", cwd=tmp_path)
    assert out.returncode == 1
    text = out.stdout + out.stderr
    assert "controller.k_FF': must be >= 0" in text and "(a bad parameter): the launch is stopped" in text
    assert "Caught exception" not in text
    assert not (tmp_path / "bags/never").exists()
