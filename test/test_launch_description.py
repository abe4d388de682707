"""The launch files of launch/ for a regular ROS 2 install: their arguments, the processes
they start for given arguments, the gain warning and the supervision handler.

Each test runs against stand-ins that mimic the parts of `launch` / `launch_ros` the
description uses (those packages are on no registry reachable here), and against the real
packages where they can be imported (docs/ros_cell.md: checked by hand that way)."""
from __future__ import annotations

import importlib.util
import re
import sys
import types
from pathlib import Path
from typing import Any

import pytest

from feed_axis_sim.graph import CONTAINER, NODES
from feed_axis_sim.launch_description import CHOICES, NO_PROFILE, on_node_exit

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted(p for p in (ROOT / "launch").glob("*.launch.py") if not p.name.endswith("_bringup.launch.py"))
BRINGUP_FILES = sorted((ROOT / "launch").glob("*_bringup.launch.py"))
BOOL = ["true", "false"]
ARGUMENTS = {"params_file", "clock_mode", "duration", "namespace", "use_sim_time", "record", "record_dir",
             "run_name", "container", "realtime_profile", "robot_state_publisher"}


# --- stand-ins: the attributes and methods of the real classes that the tests use ---

class _Entity:
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args, self.kwargs = args, kwargs


class _LaunchDescription(_Entity):
    @property
    def entities(self) -> list:
        return self.args[0]


class _DeclareLaunchArgument(_Entity):
    def __init__(self, name: str, *, default_value: Any = None, description: str | None = None,
                 choices: list[str] | None = None) -> None:
        self.name, self.default_value, self.description, self.choices = name, default_value, description, choices

    def execute(self, context) -> None:
        context.launch_configurations.setdefault(self.name, _perform(self.default_value, context))


class _PathJoinSubstitution(_Entity):
    def perform(self, context) -> str:
        return "/".join(_perform(p, context) for p in self.args[0])


class _FindPackageShare(_Entity):
    def perform(self, context) -> str:
        from ament_index_python.packages import get_package_share_directory
        return get_package_share_directory(self.args[0])


class _OpaqueFunction(_Entity):
    def execute(self, context) -> list:
        return self.kwargs["function"](context)


class _RegisterEventHandler(_Entity):
    @property
    def event_handler(self):
        return self.args[0]


class _OnProcessExit(_Entity):
    def handle(self, event, context):
        return self.kwargs["on_exit"](event, context)


class _ParameterValue(_Entity):
    def __init__(self, value: Any, *, value_type: type | None = None) -> None:
        self.value, self.value_type = value, value_type


class _Shutdown(_Entity):
    pass


class _Logs:
    """launch.logging.get_logger's loggers, recording (level, message)."""

    def __init__(self) -> None:
        self.records: list[tuple[str, str]] = []

    def get_logger(self, name: str | None = None) -> Any:
        logs = self

        class _Logger:
            def warning(self, msg: str) -> None:
                logs.records.append(("WARNING", msg))

            def info(self, msg: str) -> None:
                logs.records.append(("INFO", msg))

            def error(self, msg: str) -> None:
                logs.records.append(("ERROR", msg))
        return _Logger()


class _Loop:
    """The launch's asyncio loop, as far as fail_launch uses it: its exception handler."""

    def __init__(self) -> None:
        self.errors: list[str] = []

    def call_exception_handler(self, context: dict) -> None:
        self.errors.append(context["message"])


def _perform(value: Any, context) -> str:
    return value if isinstance(value, str) else value.perform(context)


class _Context:
    def __init__(self) -> None:
        self.launch_configurations: dict[str, str] = {}
        self.is_shutdown = False
        self.asyncio_loop = _Loop()


LOGS = _Logs()


@pytest.fixture(params=["stand-ins", "launch"])
def api(request, monkeypatch) -> str:
    """'stand-ins': modules of stand-ins in place of launch / launch_ros; 'launch': the real
    packages (skipped where they are not installed)."""
    LOGS.records.clear()
    if request.param == "launch":
        # (the repository's own launch/ folder imports as a namespace package `launch`)
        actions = pytest.importorskip("launch_ros.actions")
        logging = pytest.importorskip("launch.logging")
        monkeypatch.setattr(logging, "get_logger", LOGS.get_logger)

        class Node(actions.Node):
            """launch_ros's Node, keeping the arguments it was given (it has no public
            accessor for its parameters before it runs)."""

            def __init__(self, **kwargs: Any) -> None:
                super().__init__(**kwargs)
                self.kwargs = kwargs
        monkeypatch.setattr(actions, "Node", Node)
        return request.param
    mods = {name: types.ModuleType(name) for name in
            ("launch", "launch.actions", "launch.substitutions", "launch.event_handlers", "launch_ros",
             "launch_ros.actions", "launch_ros.substitutions", "launch_ros.parameter_descriptions",
             "launch.logging")}
    mods["launch"].logging = mods["launch.logging"]
    mods["launch.logging"].get_logger = LOGS.get_logger
    for mod, cls, impl in (("launch", "LaunchDescription", _LaunchDescription),
                           ("launch.actions", "DeclareLaunchArgument", _DeclareLaunchArgument),
                           ("launch.actions", "OpaqueFunction", _OpaqueFunction),
                           ("launch.actions", "RegisterEventHandler", _RegisterEventHandler),
                           ("launch.actions", "Shutdown", _Shutdown),
                           ("launch.event_handlers", "OnProcessExit", _OnProcessExit),
                           ("launch.substitutions", "PathJoinSubstitution", _PathJoinSubstitution),
                           ("launch_ros.actions", "Node", type("Node", (_Entity,), {})),
                           ("launch_ros.substitutions", "FindPackageShare", _FindPackageShare),
                           ("launch_ros.parameter_descriptions", "ParameterValue", _ParameterValue)):
        setattr(mods[mod], cls, impl)
    for name, mod in mods.items():
        monkeypatch.setitem(sys.modules, name, mod)
    return request.param


def _context(api: str):
    if api == "launch":
        from launch import LaunchContext
        context = LaunchContext()
        context._set_asyncio_loop(_Loop())
        return context
    return _Context()


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem.replace(".", "_"), path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.generate_launch_description()


def _kind(entity) -> str:
    return type(entity).__name__.lstrip("_")


def _run(api: str, path: Path, **arguments: str) -> tuple[Any, list[dict], list[str]]:
    """Evaluate the launch file with ``arguments`` as `ros2 launch` would: (context, the node
    processes it starts, the warnings it logs). A refusal: no node, a Shutdown, and one line
    to the launch's exception handler (``context.asyncio_loop.errors``)."""
    ld = _load(path)
    context = _context(api)
    # the suite's own graph unless a test asks for robot_state_publisher (installed or not here)
    context.launch_configurations.update({"robot_state_publisher": "false", **arguments})
    nodes, shutdowns = [], []
    LOGS.records.clear()
    for e in ld.entities:
        if _kind(e) == "DeclareLaunchArgument":
            e.execute(context)
    for e in ld.entities:
        if _kind(e) == "OpaqueFunction":
            for out in e.execute(context) or []:
                if _kind(out) == "Node":
                    nodes.append(_node(out, context))
                elif _kind(out) == "Shutdown":
                    shutdowns.append(out)
    assert bool(shutdowns) == bool(context.asyncio_loop.errors) and not (nodes and shutdowns)
    return context, nodes, [m for level, m in LOGS.records if level == "WARNING"]


def _node(node, context) -> dict:
    """A Node action as package, executable, name, namespace and evaluated parameters."""
    if isinstance(node, _Entity):
        k = node.kwargs
        params = [{n: v.value_type(v.value) if isinstance(v, _ParameterValue) else v for n, v in p.items()}
                  if isinstance(p, dict) else p for p in k.get("parameters", [])]
        return {"package": k["package"], "executable": k["executable"], "name": k.get("name"),
                "namespace": k.get("namespace"), "parameters": params, "arguments": k.get("arguments", [])}
    from launch_ros.utilities import evaluate_parameters, normalize_parameters
    k = node.kwargs
    params = [p if isinstance(p, dict) else str(p)
              for p in evaluate_parameters(context, normalize_parameters(k.get("parameters", [])))]
    return {"package": k["package"], "executable": k["executable"], "name": k.get("name"),
            "namespace": k.get("namespace"),
            "parameters": params, "arguments": k.get("arguments", [])}


def _text(description: Any) -> str:
    return description if isinstance(description, str) else str(description)


def _machine(path: Path) -> str:
    return path.name.removesuffix(".launch.py")


def test_there_is_a_launch_file_per_machine():
    from feed_axis_sim.sim.machines import MACHINE_CLASSES
    assert {_machine(p) for p in LAUNCH_FILES} == set(MACHINE_CLASSES)
    assert all((ROOT / "config" / f"{m}.yaml").is_file() for m in MACHINE_CLASSES)


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_every_argument_has_a_description_and_the_closed_ones_their_choices(path, api):
    args = {e.name: e for e in _load(path).entities if _kind(e) == "DeclareLaunchArgument"}
    assert set(args) == ARGUMENTS
    assert all(a.description and a.description != "no description given" for a in args.values())
    # the closed ones name their values (checked by the launch itself, one line on a refusal)
    assert CHOICES == {"clock_mode": ["lockstep", "realtime"], "record": BOOL, "use_sim_time": BOOL,
                       "container": ["auto", *BOOL]}
    assert all(_text(args[n].description).endswith(f"({'|'.join(v)})") for n, v in CHOICES.items())
    assert NO_PROFILE in _text(args["realtime_profile"].description)
    context, _, _ = _run(api, path)
    defaults = context.launch_configurations
    # the package's parameter file of this machine, installed from config/
    params = Path(defaults["params_file"])
    assert params.parts[-3:] == ("feed_axis_sim", "config", f"{_machine(path)}.yaml") and params.is_file()
    assert (ROOT / "config" / params.name).is_file()
    assert re.fullmatch(rf"{_machine(path)}_\d{{8}}_\d{{6}}", defaults["run_name"])
    assert (defaults["clock_mode"], defaults["record"], defaults["record_dir"], defaults["container"]) == (
        "lockstep", "true", "bags", "auto")


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_the_default_graph_is_the_launchers_with_the_recorder(path, api):
    context, nodes, _ = _run(api, path, duration="2.5", namespace="m1")
    assert [n["executable"] for n in nodes] == list(NODES) + ["recorder"]
    assert all(n["package"] == "feed_axis_sim" and n["name"] == n["executable"] and n["namespace"] == "m1"
               for n in nodes)
    # where ros2 run looks: <prefix of the package in the ament index>/lib/<package>/
    from ament_index_python.packages import get_package_prefix
    assert all((Path(get_package_prefix("feed_axis_sim")) / "lib/feed_axis_sim" / n["executable"]).is_file()
               for n in nodes)
    for n in nodes:
        params_file, over = n["parameters"]
        assert params_file == context.launch_configurations["params_file"]
        bag = {"record_dir": "bags", "run_name": context.launch_configurations["run_name"]}
        # no launcher-only parameters: the nodes start in step by themselves
        assert over == {"clock_mode": "lockstep", "duration": 2.5, "use_sim_time": False, "record": True,
                        **(bag if n["executable"] == "recorder" else {})}


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_record_false_starts_no_recorder(path, api):
    _, nodes, _ = _run(api, path, record="false")
    assert [n["executable"] for n in nodes] == list(NODES)


@pytest.mark.parametrize("record", BOOL)
def test_container_true_starts_every_node_in_one_suite_container(record, api):
    path = ROOT / "launch/servo_axis.launch.py"
    context, nodes, _ = _run(api, path, container="true", record=record, run_name="20250101", use_sim_time="true",
                             clock_mode="realtime")
    assert len(nodes) == 1
    (node,) = nodes
    # no node name: it would rename every node of the process
    assert (node["package"], node["executable"], node["name"]) == ("feed_axis_sim", CONTAINER, None)
    params_file, *_, over = node["parameters"]       # realtime: the profile in between
    assert params_file == context.launch_configurations["params_file"]
    # `record` goes to every node: the container composes a recorder, the plant waits for it
    # duration:=auto in realtime: no end, the machine of a cell stays up until it is shut down
    assert over == {"clock_mode": "realtime", "duration": -1.0, "use_sim_time": True, "record_dir": "bags",
                    "run_name": "20250101", "record": record == "true"}


@pytest.mark.parametrize("clock_mode, composed", [("lockstep", False), ("realtime", True)])
def test_container_auto_composes_the_realtime_graph_only(clock_mode, composed, api):
    _, nodes, _ = _run(api, ROOT / "launch/gantry.launch.py", clock_mode=clock_mode)
    assert [n["executable"] for n in nodes] == ([CONTAINER] if composed else list(NODES) + ["recorder"])


@pytest.mark.parametrize("argument, value, says", [
    ("clock_mode", "bogus", "clock_mode:='bogus' is not one of lockstep, realtime"),
    ("record", "yes", "record:='yes' is not one of true, false"),
    ("container", "1", "container:='1' is not one of auto, true, false"),
    ("duration", "abc", "duration:='abc' is not a number of seconds"),
    ("duration", "-1", "duration:='-1' (no end) needs clock_mode:=realtime"),
    ("duration", "inf", "duration:='inf' must be finite"),
    ("realtime_profile", "/nonexistent.yaml", "realtime_profile:='/nonexistent.yaml' is not a file"),
    ("robot_state_publisher", "yes", "robot_state_publisher:='yes' is not one of auto, true, false")])
def test_a_value_that_cannot_run_is_refused_before_any_node_with_one_line(argument, value, says, api):
    context, nodes, _ = _run(api, ROOT / "launch/servo_axis.launch.py", **{argument: value})
    assert nodes == [] and len(context.asyncio_loop.errors) == 1
    assert says in context.asyncio_loop.errors[0] and "Traceback" not in context.asyncio_loop.errors[0]


def test_every_documented_argument_value_can_be_passed_from_a_shell(api):
    """Named values only (a shell cannot pass an empty one to ros2 launch)."""
    path = ROOT / "launch/servo_axis.launch.py"
    for name, values in CHOICES.items():
        for v in values:
            assert _run(api, path, **{name: v})[1], (name, v)
    for profile in ("auto", NO_PROFILE, str(ROOT / "config/realtime/servo_axis.yaml")):
        assert _run(api, path, clock_mode="realtime", realtime_profile=profile)[1], profile


def test_realtime_logs_the_launchers_gain_warning(api):
    path = ROOT / "launch/servo_axis.launch.py"
    # without the realtime profile, the 1 kHz file's velocity loop has no margin for a late command
    _, _, logs = _run(api, path, clock_mode="realtime", realtime_profile=NO_PROFILE)
    assert len(logs) == 1 and "unstable with its command 0 or 1 periods late" in logs[0]      # at WARN
    assert "realtime_profile:=auto" in logs[0]
    assert _run(api, path)[2] == []             # lockstep: no warning
    assert _run(api, path, clock_mode="realtime")[2] == []     # the profile's gains have the margin


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_realtime_applies_the_machines_realtime_profile_over_the_parameter_file(path, api):
    context, nodes, _ = _run(api, path, clock_mode="realtime")
    profile = ROOT / "config/realtime" / f"{_machine(path)}.yaml"
    files = [p for p in nodes[0]["parameters"] if isinstance(p, str)]
    assert files[0] == context.launch_configurations["params_file"]
    if profile.is_file():
        assert [Path(f).parts[-4:] for f in files[1:]] == [("feed_axis_sim", "config", "realtime", profile.name)]
    else:
        assert files[1:] == []
    # lockstep: the parameter file alone
    _, nodes, _ = _run(api, path)
    assert [p for p in nodes[0]["parameters"] if isinstance(p, str)] == files[:1]


class _Exited:
    """What the handler reads of a launch.events.process.ProcessExited."""

    def __init__(self, returncode: int) -> None:
        self.returncode, self.process_name = returncode, "axis_controller-2"


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_a_node_that_exits_non_zero_stops_the_launch_with_a_non_zero_code(path, api):
    handlers = [e.event_handler for e in _load(path).entities if _kind(e) == "RegisterEventHandler"]
    assert [_kind(h) for h in handlers] == ["OnProcessExit"]
    (handler,) = handlers
    context = _context(api)
    # one line to the launch's exception handler (run_async returns 1), a Shutdown of every process
    (shutdown,) = handler.handle(_Exited(2), context)
    assert _kind(shutdown) == "Shutdown"
    assert context.asyncio_loop.errors == [
        "[feed_axis_sim] axis_controller-2 exited with code 2 (a bad parameter): the launch is stopped"]
    assert not handler.handle(_Exited(0), context)       # a node done: the launch ends when idle
    handler.handle(_Exited(-9), context)
    assert "code -9 (killed by signal 9)" in context.asyncio_loop.errors[-1]


def test_exits_during_the_shutdown_are_no_new_failure():
    context = _Context()
    context.is_shutdown = True        # the nodes stopped by the launch's own shutdown
    assert on_node_exit(_Exited(-2), context) is None


# --- robot_state_publisher beside the suite (launch_description), the ros2_control bring-up (bringup) ---

def _rsp(nodes: list[dict]) -> list[dict]:
    return [n for n in nodes if n["package"] == "robot_state_publisher"]


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_robot_state_publisher_true_starts_it_with_the_machines_urdf_in_the_suites_namespace(path, api):
    pytest.importorskip("xacro")
    from feed_axis_sim.description import render
    from feed_axis_sim.params import load_run_config
    args = {e.name: e for e in _load(path).entities if _kind(e) == "DeclareLaunchArgument"}
    assert _text(args["robot_state_publisher"].description).endswith("(auto|true|false)")
    context, nodes, _ = _run(api, path, robot_state_publisher="true", namespace="m1")
    (rsp,) = _rsp(nodes)
    assert (rsp["executable"], rsp["namespace"]) == ("robot_state_publisher", "m1")
    (params,) = rsp["parameters"]
    cfg = load_run_config(context.launch_configurations["params_file"])
    assert params["robot_description"] == render(cfg) and params["use_sim_time"] is False
    # the suite's nodes as without it
    assert [n["executable"] for n in nodes if n is not rsp] == list(NODES) + ["recorder"]


def test_robot_state_publisher_auto_starts_it_only_where_it_is_installed(api):
    from feed_axis_sim.launch_description import rsp_installed
    _, nodes, _ = _run(api, LAUNCH_FILES[0], robot_state_publisher="auto")
    if rsp_installed():
        assert len(_rsp(nodes)) == 1
    else:
        assert _rsp(nodes) == [] and LOGS.records == [
            ("INFO", "robot_state_publisher is not installed: not started (the suite publishes robot_description)")]
    assert _rsp(_run(api, LAUNCH_FILES[0], robot_state_publisher="false")[1]) == []


def test_there_is_a_bringup_and_a_controllers_file_per_machine():
    from feed_axis_sim.sim.machines import MACHINE_CLASSES
    assert {p.name.removesuffix("_bringup.launch.py") for p in BRINGUP_FILES} == set(MACHINE_CLASSES)
    assert all((ROOT / "config/ros2_control" / f"{m}_controllers.yaml").is_file() for m in MACHINE_CLASSES)


def _ros2_control(urdf: str) -> tuple[dict[str, str], dict[str, tuple[list[str], list[str]]]]:
    """The TopicBasedSystem block: its hardware parameters and, per joint, (command, state) interfaces."""
    import xml.etree.ElementTree as ET
    (block,) = ET.fromstring(urdf).findall("ros2_control")
    hw = block.find("hardware")
    params = {p.attrib["name"]: p.text for p in hw.findall("param")}
    params["plugin"] = hw.find("plugin").text
    joints = {j.attrib["name"]: ([c.attrib["name"] for c in j.findall("command_interface")],
                                 [c.attrib["name"] for c in j.findall("state_interface")])
              for j in block.findall("joint")}
    return params, joints


@pytest.mark.parametrize("path", BRINGUP_FILES, ids=lambda p: p.name)
@pytest.mark.parametrize("namespace", ["", "cell1"])
def test_the_bringup_aligns_the_topics_of_the_suite_and_topic_based_ros2_control(path, namespace, api):
    pytest.importorskip("xacro")
    from feed_axis_sim.bringup import CONTROLLERS
    from feed_axis_sim.params import load_parameter_file
    machine = path.name.removesuffix("_bringup.launch.py")
    controllers = str(ROOT / "config/ros2_control" / f"{machine}_controllers.yaml")
    ld = _load(path)
    args = {e.name: e for e in ld.entities if _kind(e) == "DeclareLaunchArgument"}
    assert set(args) == ARGUMENTS | {"hardware_namespace", "controllers_file"}
    assert all(a.description for a in args.values())
    context, nodes, _ = _run(api, path, namespace=namespace, controllers_file=controllers, robot_state_publisher="true")
    arg = context.launch_configurations
    assert (arg["clock_mode"], arg["record"], arg["hardware_namespace"]) == ("realtime", "false", "hardware")
    hw = "/".join(p for p in (namespace, "hardware") if p)
    # the suite: composed in realtime, in <namespace>/hardware
    suite = [n for n in nodes if n["package"] == "feed_axis_sim"]
    assert [(n["executable"], n["namespace"]) for n in suite] == [(CONTAINER, hw)]
    (rsp,) = _rsp(nodes)
    (cm,) = [n for n in nodes if n["executable"] == "ros2_control_node"]
    (spawner,) = [n for n in nodes if n["executable"] == "spawner"]
    assert rsp["namespace"] == cm["namespace"] == spawner["namespace"] == namespace
    urdf = rsp["parameters"][0]["robot_description"]
    params, joints = _ros2_control(urdf)
    assert params["plugin"] == "topic_based_ros2_control/TopicBasedSystem"
    # TopicBasedSystem commands the suite's command_topic and reads the suite's joint_states,
    # both absolute; the controllers' /<namespace>/joint_states is another topic
    from feed_axis_sim.nodes.cell import CELL_PARAMETERS
    assert params["joint_commands_topic"] == f"/{hw}/{CELL_PARAMETERS['command_topic']}"
    assert params["joint_states_topic"] == f"/{hw}/joint_states"
    assert params["joint_states_topic"] != "/" + "/".join(p for p in (namespace, "joint_states") if p)
    file = load_parameter_file(ROOT / "config" / f"{machine}.yaml")
    assert list(joints) == list(file["ros"]["joint_names"])
    assert cm["parameters"][0] == controllers
    cm_name = "/" + "/".join(p for p in (namespace, "controller_manager") if p)
    spawned = _arguments_of(nodes, "spawner")
    assert spawned == [*CONTROLLERS[machine], "--controller-manager", cm_name, "--param-file", controllers]


def _arguments_of(nodes: list[dict], executable: str) -> list[str]:
    (n,) = [n for n in nodes if n["executable"] == executable]
    return [str(a) for a in n["arguments"]]


@pytest.mark.parametrize("path", BRINGUP_FILES, ids=lambda p: p.name)
def test_the_controllers_file_matches_the_descriptions_joints_and_interfaces(path):
    pytest.importorskip("xacro")
    import yaml
    from feed_axis_sim.bringup import CONTROLLERS
    from feed_axis_sim.description import render
    from feed_axis_sim.params import load_run_config, realtime_profile
    machine = path.name.removesuffix("_bringup.launch.py")
    data = yaml.safe_load((ROOT / "config/ros2_control" / f"{machine}_controllers.yaml").read_text())
    nodes = {k.rsplit("/", 1)[-1]: v["ros__parameters"] for k, v in data.items()}
    assert all(k.startswith("/**/") for k in data)          # valid in any namespace
    cfg_file = ROOT / "config" / f"{machine}.yaml"
    cfg = load_run_config(cfg_file, [realtime_profile(cfg_file)])
    # the controller manager reads the joint_states of the realtime profile at their rate
    assert nodes["controller_manager"]["update_rate"] == cfg.rates.joint_states_hz
    assert set(nodes) == {"controller_manager", *CONTROLLERS[machine]}
    assert nodes["joint_state_broadcaster"]["type"] == "joint_state_broadcaster/JointStateBroadcaster"
    _, joints = _ros2_control(render(cfg, ros2_control=True))
    if "joint_trajectory_controller" in nodes:
        jtc = nodes["joint_trajectory_controller"]
        assert jtc["type"] == "joint_trajectory_controller/JointTrajectoryController"
        assert jtc["joints"] == list(joints) == list(cfg.ros.joint_names)
        assert all(set(jtc["command_interfaces"]) <= set(joints[j][0]) for j in joints)
        assert all(set(jtc["state_interfaces"]) <= set(joints[j][1]) for j in joints)
    else:     # the stepper: no position commands (its input is a pulse train)
        assert all(c == [] for c, _ in joints.values())


@pytest.mark.parametrize("argument, value, says", [
    ("clock_mode", "bogus", "clock_mode:='bogus' is not one of lockstep, realtime"),
    ("robot_state_publisher", "auto", "robot_state_publisher:='auto' is not one of true, false")])
def test_the_bringup_refuses_a_value_that_cannot_run_before_any_node(argument, value, says, api):
    context, nodes, _ = _run(api, BRINGUP_FILES[0], **{argument: value})
    assert nodes == [] and len(context.asyncio_loop.errors) == 1 and says in context.asyncio_loop.errors[0]


@pytest.mark.parametrize("clock_mode, given, expected", [("lockstep", None, 0.0), ("realtime", None, -1.0),
                                                          ("realtime", "-1", -1.0), ("realtime", "5", 5.0)])
def test_duration_auto_is_the_cycle_in_lockstep_and_no_end_in_realtime(clock_mode, given, expected, api):
    extra = {"duration": given} if given is not None else {}
    _, nodes, _ = _run(api, ROOT / "launch/servo_axis.launch.py", clock_mode=clock_mode, container="false", **extra)
    assert {n["parameters"][-1]["duration"] for n in nodes} == {expected}
