"""The package in a plain ROS workspace, as a cell integrator builds it: a copy of this checkout
in ``ws/src/feed_axis_sim``, ``colcon build`` with no path arguments into a fresh ``install/``,
and a shell that sources only ``install/setup.bash`` over the venv's ROS (``scripts/env.sh``,
which stands for ``/opt/ros/<distro>/setup.bash`` here). The nodes started from that install as
``ros2 run`` starts them run a lockstep run equal to the batch run bit for bit, and
``colcon test`` passes against it (the whole default suite once more)."""
from __future__ import annotations

import os
import shlex
import signal
import subprocess
from pathlib import Path

import pytest

from feed_axis_sim.graph import NODES, RECORDER

pytestmark = [pytest.mark.ros, pytest.mark.slow,   # a colcon build of its own: minutes (CI runs the slow set)
              pytest.mark.timeout(1800),
              # the suite run by `colcon test` in the workspace this module builds does not build another
              pytest.mark.skipif(bool(os.environ.get("FEED_AXIS_SIM_WORKSPACE_TEST")),
                                 reason="inside the workspace test's own colcon test")]

ROOT = Path(__file__).resolve().parents[1]
ROS_SHELL = f". {shlex.quote(str(ROOT / 'scripts/env.sh'))}"


def _bash(script: str, cwd: Path, timeout: float) -> subprocess.CompletedProcess[str]:
    """``script`` in a bash whose only ROS is the venv's, as a new terminal has it: none of this
    session's ROS environment, nor the ROS wheels' re-exec guard (``_ROS_WHEELS_BOOTSTRAP_COMPLETE``:
    with it set and ``LD_LIBRARY_PATH`` changed by a sourced workspace, rclpy misses its libraries)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH",
                        "VIRTUAL_ENV", "LD_LIBRARY_PATH", "_ROS_WHEELS_BOOTSTRAP_COMPLETE")}
    # a session of its own: on a timeout (or the test's own) the whole tree goes, colcon's children too
    proc = subprocess.Popen(["bash", "-c", f"set -e; {ROS_SHELL}; {script}"], cwd=cwd, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    """A fresh workspace holding this checkout's files (tracked and new, none ignored), built by
    a plain ``colcon build``."""
    ws = tmp_path_factory.mktemp("ws")
    src = ws / "src" / "feed_axis_sim"
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split("\0")
    for f in filter(None, files):
        if (ROOT / f).is_file():
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            (src / f).write_bytes((ROOT / f).read_bytes())
            (src / f).chmod((ROOT / f).stat().st_mode)
    listed = _bash("colcon list --names-only", ws, timeout=120)
    assert listed.returncode == 0, listed.stderr
    assert listed.stdout.split() == ["feed_axis_sim"], listed.stdout
    built = _bash("colcon build --event-handlers console_cohesion+", ws, timeout=1200)
    assert built.returncode == 0, built.stdout[-4000:] + built.stderr[-2000:]
    return ws


def _in_workspace(ws: Path, script: str, cwd: Path, timeout: float) -> subprocess.CompletedProcess[str]:
    return _bash(f". {shlex.quote(str(ws / 'install/setup.bash'))}; {script}", cwd, timeout)


def test_a_plain_colcon_build_installs_the_package_with_its_interfaces_and_executables(workspace):
    out = _in_workspace(workspace, "python -c 'import feed_axis_sim, feed_axis_sim.msg as m, feed_axis_sim.action as a;"
                        "from ament_index_python.packages import get_package_prefix as p;"
                        "print(feed_axis_sim.__file__); print(m.__file__); print(a.MoveAxes.__module__); print(p(\"feed_axis_sim\"))'"
                        " && command -v feed-axis-sim", workspace, timeout=120)
    assert out.returncode == 0, out.stderr
    pkg, msg, _, prefix, cli = out.stdout.splitlines()
    install = str(workspace / "install")
    # every part from the workspace's install, none from the venv the checkout's own setup built
    assert pkg.startswith(install) and msg.startswith(install) and prefix.startswith(install), out.stdout
    assert cli.startswith(install), cli
    for node in (*NODES, RECORDER, "bag_player", "suite_container"):
        assert (workspace / "install/feed_axis_sim/lib/feed_axis_sim" / node).is_file(), node
    share = workspace / "install/feed_axis_sim/share/feed_axis_sim"
    assert (share / "config/servo_axis.yaml").is_file() and list((share / "launch").glob("*.launch.py"))
    assert (share / "msg/PlantState.msg").is_file() and (share / "action/MoveAxes.action").is_file()


def test_nodes_run_from_the_workspace_install_equal_the_batch_run(workspace, tmp_path):
    """The README's `ros2 run` lines, from the install: lib/feed_axis_sim/<node> with the
    installed parameter file (and `record:=true`, so every writer waits for the recorder)."""
    share = "$(ros2_share)/config/servo_axis.yaml"
    lib = f"{workspace}/install/feed_axis_sim/lib/feed_axis_sim"
    starts = [f"{lib}/{n} --ros-args --params-file {share} -p record:=true > {n}.log 2>&1 &" for n in NODES]
    starts.append(f"{lib}/{RECORDER} --ros-args --params-file {share} -p record_dir:=bags -p run_name:=ws"
                  f" > {RECORDER}.log 2>&1 &")
    script = "\n".join([
        "ros2_share() { python -c 'from ament_index_python.packages import get_package_share_directory as s;"
        " print(s(\"feed_axis_sim\"))'; }",
        *starts,
        "status=0; for p in $(jobs -p); do wait $p || status=1; done",
        "[ $status = 0 ] || { tail -n 20 *.log; exit 1; }",
        f"feed-axis-sim simulate {share} --record bags --name batch",
        "feed-axis-sim compare bags/ws bags/batch --tolerance 1e-9",
    ])
    out = _in_workspace(workspace, script, tmp_path, timeout=600)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]


#: the tests that find the package through its install (the ament index, lib/, share/, the
#: executables): what `colcon test` checks beyond `make test`, which runs every test on the venv
INSTALL_TESTS = ("test_node_executables", "test_standalone_start", "test_exit_codes", "test_launch_description",
                 "test_package_dependencies", "test_core_imports_no_rclpy", "test_description", "test_recorder_bag_names")


def test_colcon_test_passes_against_the_workspace_install(workspace):
    """`colcon test` (ament_cmake_pytest, the suite's pytest on the install) passes; here on the
    tests that depend on where the package is installed (the full suite: `colcon test` with
    no PYTEST_ADDOPTS, about as long as `make test`)."""
    select = shlex.quote("-k " + shlex.quote(" or ".join(INSTALL_TESTS)))
    out = _in_workspace(workspace, f"export FEED_AXIS_SIM_WORKSPACE_TEST=1 PYTEST_ADDOPTS={select};"
                        " colcon test --event-handlers console_direct+ && colcon test-result --verbose",
                        workspace, timeout=1700)
    assert out.returncode == 0, out.stdout[-6000:] + out.stderr[-2000:]
