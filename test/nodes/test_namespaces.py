"""Two machines in one ROS graph: every node and topic under its machine's namespace, each
recording only its own topics, each keeping its own simulated time."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros


@pytest.mark.slow      # two graphs of five processes side by side: make test-slow, CI
def test_two_namespaced_machines_run_side_by_side(servo_config_path, tmp_path):
    cfg = servo_config_path.parent
    runs = {
        "m1": subprocess.Popen([sys.executable, "-m", "feed_axis_sim.cli", "launch", str(cfg / "servo_axis.yaml"),
                                "--namespace", "m1", "--duration", "1.0", "--record", str(tmp_path), "--name", "m1",
                                "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True),
        "m2": subprocess.Popen([sys.executable, "-m", "feed_axis_sim.cli", "launch", str(cfg / "gantry.yaml"),
                                "--namespace", "m2", "--duration", "1.0", "--record", str(tmp_path), "--name", "m2",
                                "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True),
    }
    out = {}
    for name, p in runs.items():
        stdout, stderr = p.communicate(timeout=240)
        assert p.returncode == 0, stderr
        out[name] = json.loads(stdout)
    from feed_axis_sim.bag.reader import topic_types
    for name, machine in (("m1", "servo_axis"), ("m2", "gantry")):
        assert out[name]["machine"] == machine
        topics = topic_types(tmp_path / name)
        assert topics and all(t.startswith(f"/{name}/") for t in topics), topics
        assert f"/{name}/state" in topics
    # each lockstep run is still its own batch run: nothing of the other machine leaked in
    for name, cfg_file in (("m1", "servo_axis.yaml"), ("m2", "gantry.yaml")):
        batch = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "simulate", str(cfg / cfg_file),
                                "--duration", "1.0", "--record", str(tmp_path), "--name", f"{name}_batch"],
                               capture_output=True, text=True, timeout=120)
        assert batch.returncode == 0, batch.stderr
        from feed_axis_sim.bag.reader import read_run
        a = read_run(tmp_path / name).messages["state"]
        b = read_run(tmp_path / f"{name}_batch").messages["state"]
        assert len(a) == len(b) == 1000
        assert all((x.x == y.x).all() for x, y in zip(a, b))
