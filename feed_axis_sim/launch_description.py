"""The suite as a ROS 2 launch description, for `ros2 launch` on a regular install.

    ros2 launch feed_axis_sim <machine>.launch.py [params_file:=FILE] [clock_mode:=lockstep|realtime]
        [duration:=auto|S|-1] [namespace:=NS] [use_sim_time:=true|false] [record:=true|false]
        [record_dir:=bags] [run_name:=NAME] [container:=auto|true|false]

Starts the graph of the project's launcher (:mod:`feed_axis_sim.launcher`): a process per
node, or with ``container:=true`` (the default in realtime) every node of the machine in one process and one executor
(the ``suite_container`` executable). Supervised: a node that exits non-zero shuts the
whole launch down and ``ros2 launch`` returns 1; when every node has exited 0 the launch ends
with 0. An argument value that cannot run is refused before any node starts, with one line
naming the argument, and exit 1. ``launch`` and ``launch_ros`` come with ROS 2 and are
imported only when called. Every launch file also starts robot_state_publisher beside the
suite (``robot_state_publisher:=auto|true|false``: :func:`robot_state_publisher_nodes`); the
ros2_control bring-up (:mod:`feed_axis_sim.bringup`) builds on what this module owns: the
arguments, their checks, the suite's processes and robot_state_publisher's node.
"""
from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Mapping

from feed_axis_sim.graph import CONTAINER, RECORDER, nodes_of_run
from feed_axis_sim.params import NO_END, realtime_profile

__all__ = ["suite_launch_description", "suite_processes", "check_arguments", "gain_warning", "on_node_exit",
           "fail_launch", "start_suite", "launch_arguments", "profile_files", "launch_config", "PACKAGE", "CHOICES",
           "NO_PROFILE", "RSP_ARGUMENT", "rsp_installed", "rsp_node", "robot_state_publisher_nodes"]

PACKAGE = "feed_axis_sim"
_BOOL = ["true", "false"]
#: the closed arguments' values; checked by :func:`check_arguments` (one line each, not
#: DeclareLaunchArgument's own check, which logs the refusal twice and as an exception)
CHOICES = {"clock_mode": ["lockstep", "realtime"], "use_sim_time": _BOOL, "record": _BOOL,
           "container": ["auto", *_BOOL]}
#: ``realtime_profile:=none``: the parameter file as it is (a shell cannot pass an empty value)
NO_PROFILE = "none"
#: what the gain warning suggests to a ros2 launch user (docs/ros_cell.md)
_GAIN_REMEDY = "realtime_profile:=auto (the package's config/realtime/servo_axis.yaml: the drive closes the velocity loop)"


def launch_arguments(config_file: str) -> list[tuple[str, Any, str]]:
    """(name, default, description) of every launch argument (the closed ones' values: CHOICES)."""
    from launch.substitutions import PathJoinSubstitution
    from launch_ros.substitutions import FindPackageShare
    machine = Path(config_file).stem
    return [
        ("params_file", PathJoinSubstitution([FindPackageShare(PACKAGE), "config", config_file]),
         "ROS 2 parameter file (/**: ros__parameters:) of the machine, for every node"),
        ("clock_mode", "lockstep", "lockstep: simulated time, deterministic, as fast as the machine "
         "allows; realtime: wall-clock loops, latest-value streams"),
        ("duration", "auto", "simulated time to run [s]; 0: the length of the setpoint cycle of the parameter "
         "file; -1: no end (realtime: until shut down, Ctrl-C or SIGTERM); auto: 0 in lockstep, -1 in realtime "
         "(a cell's machine stays up and takes moves)"),
        ("namespace", "", "namespace of every node, topic, service and action (/diagnostics stays absolute)"),
        ("use_sim_time", "false", "true: the realtime loops run on an external /clock"),
        ("record", "true", "record every stream and run_status to record_dir/run_name "
         "(rosbag2 layout, MCAP); false: no recorder"),
        ("record_dir", "bags", "directory of the bags"),
        # computed now, once: every node of this launch records under the same name
        ("run_name", time.strftime(f"{machine}_%Y%m%d_%H%M%S"),
         "name of the bag; a bag of that name that exists already is refused (the recorder exits 3)"),
        ("container", "auto", "true: every node in one process and one executor (suite_container); "
         "false: a process per node; auto: composed in realtime, a process per node in lockstep"),
        ("realtime_profile", "auto", "realtime only: a parameter file applied over params_file; auto: the "
         "package's config/realtime/<machine>.yaml (the rates and gains a realtime run holds on a small "
         f"machine); {NO_PROFILE}: the parameter file as it is"),
    ]


def _duration(text: str, clock_mode: str) -> float:
    """The run's duration [s] from the argument: ``auto`` is the cycle's length in lockstep and
    no end (-1) in realtime."""
    if text == "auto":
        return NO_END if clock_mode == "realtime" else 0.0
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"launch argument duration:={text!r} is not a number of seconds, -1 or auto") from None
    if not math.isfinite(value):
        raise ValueError(f"launch argument duration:={text!r} must be finite (no end: -1, realtime)")
    if value < 0 and clock_mode != "realtime":
        raise ValueError(f"launch argument duration:={text!r} (no end) needs clock_mode:=realtime: "
                         "a lockstep run must end")
    return value


def fail_launch(context: Any, line: str) -> list[Any]:
    """End the launch with exit code 1 and ``line`` as its one error line.

    ``LaunchService.run_async`` returns 1 when its asyncio exception handler is called (it
    installs one "to make sure we return non-0 when there are errors"; asyncio's default
    handler then logs the message), or when an exception reaches its loop, which it logs as
    "Caught exception in launch (see debug for traceback)". The handler gives the one line
    without the traceback wording; the Shutdown stops every process.
    """
    from launch.actions import Shutdown
    loop = getattr(context, "asyncio_loop", None)
    if loop is not None:
        loop.call_exception_handler({"message": f"[{PACKAGE}] {line}"})
    return [Shutdown(reason=line)]


def check_arguments(context: Any) -> list[Any]:
    """OpaqueFunction, first of the launch: every argument value the suite cannot run with is
    refused before anything starts, with one line naming the argument (:func:`fail_launch`)."""
    arg = context.launch_configurations
    for name, values in CHOICES.items():
        if arg[name] not in values:
            return fail_launch(context, f"launch argument {name}:={arg[name]!r} is not one of {', '.join(values)}")
    try:
        _duration(arg["duration"], arg["clock_mode"])
    except ValueError as err:
        return fail_launch(context, str(err))
    profile = arg["realtime_profile"]
    if profile not in ("auto", NO_PROFILE, "") and not Path(profile).is_file():
        return fail_launch(context, f"launch argument realtime_profile:={profile!r} is not a file "
                                    f"(auto, {NO_PROFILE} or a parameter file)")
    return []


def suite_processes(context: Any, namespace: str | None = None) -> list[Any]:
    """OpaqueFunction: the node processes the evaluated launch arguments ask for (``namespace``:
    instead of the argument's, as the ros2_control bring-up puts the suite under its own)."""
    from launch_ros.actions import Node
    from launch_ros.parameter_descriptions import ParameterValue
    arg = dict(context.launch_configurations)
    if namespace is not None:
        arg["namespace"] = namespace
    record = arg["record"] == "true"
    # the nodes start in step by themselves: no launcher-only parameters; `record` tells the
    # plant to wait for the recorder (and the container to compose one)
    run = {"clock_mode": arg["clock_mode"], "duration": _duration(arg["duration"], arg["clock_mode"]),
           "use_sim_time": arg["use_sim_time"] == "true", "record": record}
    # strings as given: launch_ros reads a plain string value as YAML (run_name:=20250101 an int)
    bag = {k: ParameterValue(arg[k], value_type=str) for k in ("record_dir", "run_name")}
    files = [arg["params_file"], *profile_files(arg)]
    if arg["container"] == "true" or (arg["container"] == "auto" and arg["clock_mode"] == "realtime"):
        # no node name: a name given to a process renames every node in it
        return [Node(package=PACKAGE, executable=CONTAINER, namespace=arg["namespace"], output="screen",
                     parameters=[*files, {**run, **bag}])]
    return [Node(package=PACKAGE, executable=n, name=n, namespace=arg["namespace"], output="screen",
                 parameters=[*files, {**run, **bag} if n == RECORDER else run])
            for n in nodes_of_run(record)]


def profile_files(arg: Mapping[str, str]) -> list[str]:
    """The realtime profile to apply over params_file (the evaluated launch arguments ``arg``):
    none in lockstep."""
    if arg["clock_mode"] != "realtime" or arg["realtime_profile"] in (NO_PROFILE, ""):
        return []
    if arg["realtime_profile"] != "auto":
        return [arg["realtime_profile"]]
    profile = realtime_profile(arg["params_file"])
    return [str(profile)] if profile is not None else []


def launch_config(arg: Mapping[str, str]) -> Any:
    """The run configuration (``RunConfig``) of the launch's parameter file and realtime profile.

    Raises
    ------
    ParameterError
        A parameter file the suite refuses.
    """
    from feed_axis_sim.params import load_run_config
    return load_run_config(arg["params_file"], profile_files(arg))


def gain_warning(context: Any) -> list[Any]:
    """OpaqueFunction: in realtime, the launcher's warning (at WARN, on the launch's
    ``feed_axis_sim`` logger) when the servo axis's velocity loop has no margin for a command
    one period late."""
    import launch.logging
    from feed_axis_sim.sim.servo_margin import delay_margin_warning
    from feed_axis_sim.params import ParameterError
    arg = context.launch_configurations
    if arg["clock_mode"] != "realtime":
        return []
    try:
        cfg = launch_config(arg)
    except ParameterError:
        return []          # every node refuses the file with one line and exits 2: the launch stops
    warning = delay_margin_warning(cfg, _GAIN_REMEDY)
    if warning:
        launch.logging.get_logger(PACKAGE).warning(warning)
    return []


def start_suite(context: Any) -> list[Any]:
    """OpaqueFunction: the arguments checked, then the gain warning and the node processes."""
    return check_arguments(context) or gain_warning(context) + suite_processes(context)


def on_node_exit(event: Any, context: Any) -> list[Any] | None:
    """OnProcessExit: a node that exits non-zero stops the launch, and ros2 launch returns 1,
    with one line naming the node and what its code means (:func:`fail_launch`; the node's
    own log line above it says why). Exit 0 needs nothing: once every node has exited the
    launch is idle and ends with 0. Once the launch shuts down (a failure, Ctrl-C) the exits
    it causes are not failures."""
    if event.returncode == 0 or context.is_shutdown:
        return None
    from feed_axis_sim.exit_codes import MEANING
    code = event.returncode
    meaning = f"killed by signal {-code}" if code < 0 else MEANING.get(code, "a node failed")
    return fail_launch(context, f"{event.process_name} exited with code {code} ({meaning}): the launch is stopped")


def suite_launch_description(config_file: str) -> Any:
    """The launch description of one machine (``config_file``: its file in config/)."""
    # ROS's launch, where installed; the type checker sees the repository's launch/ folder
    from launch import LaunchDescription  # type: ignore[attr-defined]
    from launch.actions import DeclareLaunchArgument, OpaqueFunction, RegisterEventHandler
    from launch.event_handlers import OnProcessExit

    def described(description: str, name: str) -> str:
        return f"{description} ({'|'.join(CHOICES[name])})" if name in CHOICES else description

    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=described(description, name))
         for name, default, description in launch_arguments(config_file)]
        + [RegisterEventHandler(OnProcessExit(on_exit=on_node_exit)), _robot_state_publisher_argument(),
           OpaqueFunction(function=_start_suite_and_rsp)])


# --- robot_state_publisher beside the suite ---

#: (name, default, description, choices) of the launch argument
RSP_ARGUMENT = ("robot_state_publisher", "auto",
                "start robot_state_publisher with the machine's URDF (joint frames on tf from joint_states); "
                "auto: where its package is installed", ["auto", "true", "false"])
def rsp_installed() -> bool:
    """Is robot_state_publisher's package in the ament index?"""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        get_package_prefix("robot_state_publisher")
    except (PackageNotFoundError, ValueError, KeyError, LookupError):
        return False
    return True


def rsp_node(namespace: str, urdf: str, use_sim_time: bool) -> Any:
    """robot_state_publisher in ``namespace`` with ``urdf``, its tf relative to the namespace."""
    from launch_ros.actions import Node
    from launch_ros.parameter_descriptions import ParameterValue
    # tf relative to the namespace, as the suite's (and its bags') tf: /tf in the root namespace
    return Node(package="robot_state_publisher", executable="robot_state_publisher", namespace=namespace,
                output="screen", remappings=[("/tf", "tf"), ("/tf_static", "tf_static")],
                parameters=[{"robot_description": ParameterValue(urdf, value_type=str),
                             "use_sim_time": use_sim_time}])


def robot_state_publisher_nodes(context: Any) -> list[Any]:
    """robot_state_publisher in the suite's namespace, as the argument asks (after the suite's
    processes, whose arguments are checked: :func:`start_suite`)."""
    import launch.logging
    arg = context.launch_configurations
    want = arg.get("robot_state_publisher", "auto")
    log = launch.logging.get_logger(PACKAGE)
    if want == "false" or (want == "auto" and not rsp_installed()):
        if want == "auto":
            log.info("robot_state_publisher is not installed: not started (the suite publishes robot_description)")
        return []
    from feed_axis_sim.description.model import render
    from feed_axis_sim.params import ParameterError
    try:
        urdf = render(launch_config(arg))
    except (ImportError, ParameterError, ValueError) as err:
        log.warning(f"robot_state_publisher not started: no description ({err})")
        return []
    return [rsp_node(arg["namespace"], urdf, arg.get("use_sim_time") == "true")]


def _robot_state_publisher_argument() -> Any:
    """robot_state_publisher:=auto|true|false."""
    from launch.actions import DeclareLaunchArgument
    name, default, description, choices = RSP_ARGUMENT
    return DeclareLaunchArgument(name, default_value=default, description=f"{description} ({'|'.join(choices)})")


def _start_suite_and_rsp(context: Any) -> list[Any]:
    """OpaqueFunction: :func:`start_suite`, and robot_state_publisher where it asks for one."""
    from launch.actions import Shutdown
    name, _, _, choices = RSP_ARGUMENT
    value = context.launch_configurations[name]
    if value not in choices:
        return fail_launch(context, f"launch argument {name}:={value!r} is not one of {', '.join(choices)}")
    out = start_suite(context)
    return out if any(isinstance(a, Shutdown) for a in out) else out + robot_state_publisher_nodes(context)
