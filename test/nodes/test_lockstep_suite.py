"""The node suite in lockstep: every node its own process, or all composed in one; the bag equals
the batch run. Where the deployment is not what a test checks, it runs composed (one process)."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.ros

TOPICS = ("setpoint", "state", "command", "tcp_deviation")
#: machine -> (parameter file, run length [s], control rate [Hz])
MACHINES = {"servo_axis": ("servo_axis.yaml", 1.0, 1000), "stepper_stage": ("stepper_stage.yaml", 0.1, 10000),
            "gantry": ("gantry.yaml", 0.8, 1000)}


def _cli(*args: str, timeout: float = 180) -> dict:
    out = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", *args, "--json"],
                         capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.fixture(scope="module", params=sorted(MACHINES))
def bags(request, tmp_path_factory, servo_config_path):
    name, duration, rate = MACHINES[request.param]
    d = tmp_path_factory.mktemp(request.param)
    cfg = str(servo_config_path.parent / name)
    runs = {
        "lockstep_a": _cli("launch", cfg, "--mode", "lockstep", "--duration", str(duration),
                           "--record", str(d), "--name", "lockstep_a"),
        # the same run with every node (and the recorder) composed on one executor in one process
        "composed": _cli("launch", cfg, "--mode", "lockstep", "--duration", str(duration),
                         "--record", str(d), "--name", "composed", "--container"),
        "batch": _cli("simulate", cfg, "--duration", str(duration), "--record", str(d), "--name", "batch"),
        "machine": request.param, "n": int(round(duration * rate)), "duration": duration,
    }
    return runs


def _assert_compare(a, b, same: bool) -> None:
    """`feed-axis-sim compare A B --tolerance 1e-9` passes (same) or finds a difference."""
    out = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "compare", str(a), str(b),
                          "--tolerance", "1e-9"], capture_output=True, text=True)
    assert out.returncode == (0 if same else 1), out.stdout


def _read(bag: str):
    from feed_axis_sim.bag.reader import read_run
    return read_run(bag)


def _signals(run, topic):
    from feed_axis_sim.bag.columns import columns_of as columns
    msgs = run.messages[topic]
    sp_fields = ["ideal_position", "pulse_count"] if hasattr(msgs[0], "pulse_count") else \
        ["position", "velocity", "acceleration"]
    fields = {"setpoint": sp_fields, "command": ["voltage"],
              "state": ["x", "axis_position", "motor_current", "electrical_power"],
              "tcp_deviation": ["deviation", "peak", "rms"]}[topic]
    return {f: columns(msgs, f) for f in fields}


def test_launch_reports_the_summary_keys(bags):
    s = bags["lockstep_a"]
    for key in ("machine", "mode", "sim_time_s", "wall_time_s", "startup_s", "real_time_factor",
                "control_rate_hz", "bag", "metrics"):
        assert key in s
    assert s["mode"] == "lockstep" and s["machine"] == bags["machine"]
    assert s["sim_time_s"] == pytest.approx(bags["duration"])


def test_lockstep_run_equals_the_batch_run(bags):
    a, b = _read(bags["lockstep_a"]["bag"]), _read(bags["batch"]["bag"])
    for topic in TOPICS:
        sa, sb = _signals(a, topic), _signals(b, topic)
        for f in sa:
            assert sa[f].shape == sb[f].shape, (topic, f)
            span = np.ptp(sb[f], axis=0)
            span = np.where(span > 0, span, 1.0)
            assert np.all(np.abs(sa[f] - sb[f]) <= 1e-9 * span), (topic, f)


def test_the_nodes_composed_in_one_process_run_the_run_of_a_process_per_node(bags):
    """launch --container (suite_container: every node of the machine and the recorder on one
    executor in one process) gives the process-per-node run bit for bit, so the batch run too."""
    from feed_axis_sim.graph import CONTAINER, nodes_of_run
    s = bags["composed"]
    assert set(s["nodes"]) == {CONTAINER, *nodes_of_run(True)}
    assert len({r["pid"] for r in s["nodes"].values()}) == 1          # one process
    a, b = _read(bags["lockstep_a"]["bag"]), _read(s["bag"])
    for topic in TOPICS:
        sa, sb = _signals(a, topic), _signals(b, topic)
        assert all(np.array_equal(sa[f], sb[f]) for f in sa), topic


def test_bag_holds_every_sample_one_period_apart(bags):
    run = _read(bags["lockstep_a"]["bag"])
    for topic in TOPICS:
        msgs = run.messages[topic]
        assert [m.seq for m in msgs] == list(range(bags["n"])), topic
        stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs])
        assert set(np.diff(stamps)) == {int(round(bags["duration"] * 1e9 / bags["n"]))}, topic
    assert run.machine == bags["machine"] and run.clock_mode == "lockstep"
    assert run.parameters["machine"] == bags["machine"] and "plant" in run.parameters


def test_bag_opens_with_rosbags_and_with_mcap_readers(bags):
    from pathlib import Path

    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader

    from feed_axis_sim.bag.typestore import typestore
    bag = Path(bags["lockstep_a"]["bag"])
    with AnyReader([bag], default_typestore=typestore()) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
    assert all(counts[f"/{t}"] == bags["n"] for t in TOPICS)
    (mcap,) = bag.glob("*.mcap")
    n = {}
    for m in read_ros2_messages(str(mcap)):
        n[m.channel.topic] = n.get(m.channel.topic, 0) + 1
        if m.channel.topic == "/state" and n["/state"] == 1:
            assert m.ros_msg.machine == bags["machine"] and len(m.ros_msg.x) > 2
    assert all(n[f"/{t}"] == bags["n"] for t in TOPICS)


def test_launch_set_overrides_every_node_as_simulate_set_does(tmp_path, servo_config_path):
    """--set NAME=VALUE on launch goes to every node after the parameter file: the lockstep
    run equals simulate with the same --set, the bag records the value, and the run differs
    from the file's own."""
    from feed_axis_sim.analysis.run_info import bag_run_info
    sets = ("--set", "controller.kv_per_min=1500", "--set", "controller.k_p=1.5", "--set", "controller.k_i=100")
    common = (str(servo_config_path), "--duration", "0.4", "--record", str(tmp_path))
    _cli("launch", *common, "--name", "l", "--container", *sets)     # composed: the same nodes, one process
    _cli("simulate", *common, "--name", "b", *sets)
    _cli("simulate", *common, "--name", "s")
    _assert_compare(tmp_path / "l", tmp_path / "b", same=True)
    _assert_compare(tmp_path / "l", tmp_path / "s", same=False)
    info = bag_run_info(tmp_path / "l")
    assert (info.param("controller.kv_per_min"), info.param("controller.k_p"), info.param("controller.k_i")) == \
        (1500, 1.5, 100)


@pytest.mark.parametrize("d", [1, pytest.param(2, marks=pytest.mark.slow)])     # d = 2: make test-slow
def test_lockstep_with_a_command_delay_equals_batch_with_it(d, tmp_path, servo_config_path):
    """rates.command_delay_ticks d: the plant applies the command of state k over period k + d
    in lockstep as in batch (d = 0 is the machines' own test above); the delayed run differs
    from the undelayed one, and its first d periods carry no voltage."""
    sets = ("--set", f"rates.command_delay_ticks={d}", "--set", "controller.k_p=1.5", "--set", "controller.k_i=100")
    common = (str(servo_config_path), "--duration", "0.3", "--record", str(tmp_path))
    _cli("launch", *common, "--name", "l", "--container", *sets)     # composed: the same nodes, one process
    _cli("simulate", *common, "--name", "b", *sets)
    _cli("simulate", *common, "--name", "d0", *sets[2:])
    _assert_compare(tmp_path / "l", tmp_path / "b", same=True)
    _assert_compare(tmp_path / "b", tmp_path / "d0", same=False)
    run = _read(str(tmp_path / "l"))
    cmds, states = run.messages["command"], run.messages["state"]
    assert len(cmds) == len(states) == 300
    # state k + 1's electrical power is V i with the voltage applied over period k: zero in
    # the first d periods (no command has reached its slot), command k - d's after
    assert all(np.all(np.asarray(s.electrical_power) == 0.0) for s in states[1:d + 1])
