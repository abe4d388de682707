"""The nodes' parameters through the standard parameter services, as ``ros2 param`` sees them:
declared with descriptors from the schema, an integer for a double taken as that double, and
the node's own parameter file loaded back (``ros2 param load``) without a failure."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from installed import package_prefix

from feed_axis_sim.control.cascade import CascadeGains
from feed_axis_sim.control.guard import LimitsParams
from feed_axis_sim.launcher import ros_environment
from feed_axis_sim.nodes.cell import CELL_PARAMETERS
from feed_axis_sim.nodes.parameters import SUITE_PARAMETERS, parameter_descriptor, parameter_type
from feed_axis_sim.params import flatten, load_parameter_file, runtime_parameters
from feed_axis_sim.sim.machines import machine_schema

pytestmark = pytest.mark.ros

PREFIX = package_prefix()
CONFIG = Path(__file__).resolve().parents[2] / "config/servo_axis.yaml"
FILE = flatten(load_parameter_file(CONFIG))
SCHEMA = machine_schema("servo_axis")
#: what the servo axis's controller lets change at runtime
RUNTIME = {**runtime_parameters(CascadeGains, "controller."), **runtime_parameters(LimitsParams, "limits.")}
TIMEOUT_S = 60.0       # generous: the machine is shared and loaded


#: the nodes wait for their peers idle (lockstep) for as long as the tests need them
STARTUP = {"startup_timeout": 3600.0}


def _start(node: str, config: Path = CONFIG) -> subprocess.Popen:
    """The node as ``ros2 run feed_axis_sim NODE --ros-args --params-file CONFIG`` starts it."""
    return subprocess.Popen([str(PREFIX / "lib/feed_axis_sim" / node), "--ros-args", "--params-file", str(config),
                             *(a for k, v in STARTUP.items() for a in ("-p", f"{k}:={v}"))],
                            env=ros_environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@pytest.fixture(scope="module")
def nodes():
    procs = {n: _start(n) for n in ("axis_controller", "setpoint_generator")}
    yield procs
    for p in procs.values():
        p.terminate()
    for p in procs.values():
        try:
            p.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.communicate()


@pytest.fixture(scope="module")
def client(nodes):
    """call(node, method, *args): an rclpy AsyncParameterClient's request, the answer."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter_client import AsyncParameterClient
    rclpy.init()
    probe = rclpy.create_node("descriptor_probe")
    ex = SingleThreadedExecutor()
    ex.add_node(probe)
    clients = {n: AsyncParameterClient(probe, f"/{n}") for n in nodes}
    for n, c in clients.items():
        assert c.wait_for_services(timeout_sec=TIMEOUT_S), f"{n}: no parameter services ({nodes[n].poll()})"

    def call(node: str, method: str, *args):
        future = getattr(clients[node], method)(*args)
        ex.spin_until_future_complete(future, timeout_sec=TIMEOUT_S)
        assert future.done(), f"{node} did not answer {method}"
        return future.result()
    yield call
    probe.destroy_node()
    rclpy.shutdown()


def _values(call, node: str, names: list[str]) -> dict:
    from rclpy.parameter import parameter_value_to_python
    res = call(node, "get_parameters", names)
    assert len(res.values) == len(names)
    return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}


def _expected_range(tp: type, s) -> list[tuple]:
    """The (inclusive) range the bounds give: "> m" is ">= m + 1" for an integer; for a double
    it leaves the range open below (the description says it)."""
    if tp is int and (s.min is not None or s.max is not None):
        lo = -(2 ** 63) if s.min is None else s.min + 1 if s.min_exclusive else s.min
        return [(lo, (2 ** 63 - 1) if s.max is None else s.max)]
    if tp is float:
        lo = s.min if s.min is not None and not s.min_exclusive else -math.inf
        hi = math.inf if s.max is None else s.max
        return [(lo, hi)] if (lo, hi) != (-math.inf, math.inf) else []
    return []


def test_every_parameter_is_described_and_structural_ones_are_read_only(client):
    names = list(FILE) + list(SUITE_PARAMETERS)
    listed = set(client("axis_controller", "list_parameters", [], 0).result.names)
    assert set(names) <= listed
    res = client("axis_controller", "describe_parameters", names)
    assert len(res.descriptors) == len(names)
    for name, d in zip(names, res.descriptors):
        assert d.name == name and d.description, name
        assert d.read_only == (name not in RUNTIME), name
        if name not in SCHEMA:
            continue
        entry = SCHEMA[name]
        want = parameter_descriptor(entry, read_only=d.read_only)
        assert (d.type, d.description, d.additional_constraints) == (
            parameter_type(entry.type), want.description, want.additional_constraints), name
        s = entry.spec
        if s.unit:
            assert f"[{s.unit}]" in d.description, name
        ranges = [(r.from_value, r.to_value) for r in (*d.floating_point_range, *d.integer_range)]
        assert ranges == _expected_range(entry.type, s), name
        if s.min is not None and s.min_exclusive:
            assert f"> {s.min:g}" in d.description, name        # an inclusive range cannot say it
        if s.choices:
            assert all(c in d.additional_constraints for c in s.choices), name
    by_name = dict(zip(names, res.descriptors))
    # spot checks of what `ros2 param describe` prints
    kv = by_name["controller.kv_per_min"]
    assert "[1/min]" in kv.description and "> 0" in kv.description and not kv.read_only
    assert kv.floating_point_range[0].to_value == SCHEMA["controller.kv_per_min"].spec.max
    assert by_name["rates.base_tick_hz"].integer_range[0].from_value == 1       # > 0 for an integer
    assert by_name["plant.motor.R"].read_only and "> 0 ohm" in by_name["plant.motor.R"].additional_constraints


def test_node_level_parameters_are_declared_with_their_defaults(client):
    for node, own in (("axis_controller", SUITE_PARAMETERS), ("setpoint_generator", {**SUITE_PARAMETERS,
                                                                                      **CELL_PARAMETERS})):
        assert _values(client, node, list(own)) == {**own, **STARTUP}
        res = client(node, "describe_parameters", list(own))
        assert all(d.description for d in res.descriptors), node
    d = client("setpoint_generator", "describe_parameters", ["position_tolerance"]).descriptors[0]
    assert "[m]" in d.description and "> 0" in d.description


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "param", *args],
                          capture_output=True, text=True, timeout=120)


def test_an_integer_for_a_double_is_that_double(client):
    from rclpy.parameter import Parameter
    ok = _cli("set", "axis_controller", "controller.k_p", "2")
    assert ok.returncode == 0, ok.stderr
    res = client("axis_controller", "set_parameters", [Parameter("controller.kv_per_min", value=3000)])
    assert res.results[0].successful, res.results[0].reason
    got = client("axis_controller", "get_parameters", ["controller.k_p", "controller.kv_per_min"]).values
    assert [(v.type, v.double_value) for v in got] == [(Parameter.Type.DOUBLE.value, 2.0),
                                                       (Parameter.Type.DOUBLE.value, 3000.0)]
    # a structural parameter: its own value, in any spelling, is a no-op; a change is refused
    assert FILE["plant.screw.k_B_A"] == 1.0e9
    same = _cli("set", "axis_controller", "plant.screw.k_B_A", "1.0e9")
    assert same.returncode == 0, same.stderr
    res = client("axis_controller", "set_parameters", [Parameter("plant.screw.k_B_A", value=1000000000)])
    assert res.results[0].successful, res.results[0].reason
    changed = _cli("set", "axis_controller", "plant.screw.k_B_A", "2.0e9")
    assert changed.returncode == 1 and "is structural" in changed.stderr
    assert _values(client, "axis_controller", ["plant.screw.k_B_A"]) == {"plant.screw.k_B_A": 1.0e9}
    typo = _cli("set", "axis_controller", "controller.k_pp", "2")
    assert typo.returncode == 1 and "not a parameter of this node (did you mean 'controller.k_p'?)" in typo.stderr


def test_loading_the_nodes_own_file_sets_every_parameter(client, tmp_path):
    # what `ros2 param load /axis_controller config/servo_axis.yaml` sends: rclpy's
    # AsyncParameterClient.load_parameter_file, one SetParameters request (PyYAML reads 5e-05
    # as a string)
    res = client("axis_controller", "load_parameter_file", str(CONFIG), True)
    assert len(res.results) == len(FILE)
    failed = {n: r.reason for n, r in zip(FILE, res.results) if not r.successful}
    assert failed == {}
    assert _values(client, "axis_controller", ["controller.k_p"]) == {"controller.k_p": FILE["controller.k_p"]}
    # a file that changes a gain and a structural value: the gain is set, the other refused
    text = CONFIG.read_text()
    changed = tmp_path / "changed.yaml"
    changed.write_text(text.replace("        R: 0.9 ", "        R: 1.2 ", 1).replace(
        f"      k_p: {FILE['controller.k_p']}", "      k_p: 1.5", 1))
    res = client("axis_controller", "load_parameter_file", str(changed), True)
    failed = {n: r.reason for n, r in zip(FILE, res.results) if not r.successful}
    assert list(failed) == ["plant.motor.R"] and "is structural" in failed["plant.motor.R"]
    assert _values(client, "axis_controller", ["controller.k_p", "plant.motor.R"]) == {
        "controller.k_p": 1.5, "plant.motor.R": FILE["plant.motor.R"]}


@pytest.mark.parametrize("old, new, message", [
    ("        k_T: 0.506", "        k_Tt: 0.506",
     "parameter 'plant.motor.k_Tt': unknown parameter (did you mean 'plant.motor.k_T'?)"),
    ("        R: 0.9 ", "        R: fast ", "parameter 'plant.motor.R': expected a number [ohm], got str 'fast'"),
], ids=["misspelt", "wrong-type"])
def test_a_bad_parameter_file_still_stops_the_node_with_the_clear_error(tmp_path, old, new, message):
    text = CONFIG.read_text()
    assert old in text
    f = tmp_path / "bad.yaml"
    f.write_text(text.replace(old, new, 1))
    proc = _start("axis_controller", f)
    out = proc.communicate(timeout=120)[0]
    assert proc.returncode == 2, out
    assert message in out and "Traceback" not in out
