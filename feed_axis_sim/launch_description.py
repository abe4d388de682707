"""The suite as a ROS 2 launch description, for `ros2 launch` on a regular install.

    ros2 launch feed_axis_sim <machine>.launch.py [params_file:=FILE] [clock_mode:=lockstep|realtime]
        [duration:=S] [namespace:=NS] [use_sim_time:=true|false] [record:=true|false]
        [record_dir:=bags] [run_name:=NAME] [container:=auto|true|false]

Starts the graph of the project's launcher (:mod:`feed_axis_sim.launcher`): a process per
node, or with ``container:=true`` (the default in realtime) every node of the machine in one process and one executor
(the ``suite_container`` executable). Supervised: a node that exits non-zero shuts the
whole launch down and ``ros2 launch`` returns 1; when every node has exited 0 the launch ends
with 0. ``launch`` and ``launch_ros`` come with ROS 2 and are imported only when called.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from feed_axis_sim.graph import CONTAINER, RECORDER, nodes_of_run
from feed_axis_sim.params import realtime_profile

__all__ = ["suite_launch_description", "suite_processes", "gain_warning", "on_node_exit", "NodeFailed", "PACKAGE"]

PACKAGE = "feed_axis_sim"
_BOOL = ["true", "false"]
#: what the gain warning suggests to a ros2 launch user
_GAIN_REMEDY = "realtime_profile:=auto (the package's config/realtime/servo_axis.yaml)"


class NodeFailed(RuntimeError):
    """A node of the suite exited non-zero (raised into the launch loop, which stops the launch)."""


def _arguments(config_file: str) -> list[tuple[str, Any, str, list[str] | None]]:
    """(name, default, description, choices) of every launch argument."""
    from launch.substitutions import PathJoinSubstitution
    from launch_ros.substitutions import FindPackageShare
    machine = Path(config_file).stem
    return [
        ("params_file", PathJoinSubstitution([FindPackageShare(PACKAGE), "config", config_file]),
         "ROS 2 parameter file (/**: ros__parameters:) of the machine, for every node", None),
        ("clock_mode", "lockstep", "lockstep: simulated time, deterministic, as fast as the machine "
         "allows; realtime: wall-clock loops, latest-value streams", ["lockstep", "realtime"]),
        ("duration", "0.0", "simulated time to run [s]; 0: the length of the setpoint cycle of the parameter file", None),
        ("namespace", "", "namespace of every node, topic, service and action (/diagnostics stays absolute)", None),
        ("use_sim_time", "false", "true: the realtime loops run on an external /clock", _BOOL),
        ("record", "true", "record every stream and run_status to record_dir/run_name "
         "(rosbag2 layout, MCAP); false: no recorder", _BOOL),
        ("record_dir", "bags", "directory of the bags", None),
        # computed now, once: every node of this launch records under the same name
        ("run_name", time.strftime(f"{machine}_%Y%m%d_%H%M%S"),
         "name of the bag; a bag of that name that exists already is refused (the recorder exits 3)", None),
        ("container", "auto", "true: every node in one process and one executor (suite_container); "
         "false: a process per node; auto: composed in realtime, a process per node in lockstep",
         ["auto", "true", "false"]),
        ("realtime_profile", "auto", "realtime only: a parameter file applied over params_file; auto: the "
         "package's config/realtime/<machine>.yaml (the rates and gains a realtime run holds on a small "
         "machine), '' for none", None),
    ]


def _duration(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"launch argument duration:={text!r} is not a number of seconds") from None


def suite_processes(context: Any) -> list[Any]:
    """OpaqueFunction: the node processes the evaluated launch arguments ask for."""
    from launch_ros.actions import Node
    from launch_ros.parameter_descriptions import ParameterValue
    arg = context.launch_configurations
    record = arg["record"] == "true"
    # the nodes start in step by themselves: no launcher-only parameters; `record` tells the
    # plant to wait for the recorder (and the container to compose one)
    run = {"clock_mode": arg["clock_mode"], "duration": _duration(arg["duration"]),
           "use_sim_time": arg["use_sim_time"] == "true", "record": record}
    # strings as given: launch_ros reads a plain string value as YAML (run_name:=20250101 an int)
    bag = {k: ParameterValue(arg[k], value_type=str) for k in ("record_dir", "run_name")}
    files = [arg["params_file"], *_realtime_profile(arg)]
    if arg["container"] == "true" or (arg["container"] == "auto" and arg["clock_mode"] == "realtime"):
        # no node name: a name given to a process renames every node in it
        return [Node(package=PACKAGE, executable=CONTAINER, namespace=arg["namespace"], output="screen",
                     parameters=[*files, {**run, **bag}])]
    return [Node(package=PACKAGE, executable=n, name=n, namespace=arg["namespace"], output="screen",
                 parameters=[*files, {**run, **bag} if n == RECORDER else run])
            for n in nodes_of_run(record)]


def _realtime_profile(arg: dict[str, str]) -> list[str]:
    """The realtime profile to apply over params_file: none in lockstep."""
    if arg["clock_mode"] != "realtime" or not arg["realtime_profile"]:
        return []
    if arg["realtime_profile"] != "auto":
        return [arg["realtime_profile"]]
    profile = realtime_profile(arg["params_file"])
    return [str(profile)] if profile is not None else []


def gain_warning(context: Any) -> list[Any]:
    """OpaqueFunction: in realtime, the launcher's warning when the servo axis's velocity loop
    has no margin for a command one period late."""
    from launch.actions import LogInfo
    from feed_axis_sim.sim.servo_margin import delay_margin_warning
    from feed_axis_sim.params import ParameterError, load_run_config
    arg = context.launch_configurations
    if arg["clock_mode"] != "realtime":
        return []
    try:
        cfg = load_run_config(arg["params_file"], _realtime_profile(arg))
    except ParameterError:
        return []          # every node refuses the file with one line and exits 2: the launch stops
    warning = delay_margin_warning(cfg, _GAIN_REMEDY)
    return [LogInfo(msg=f"warning: {warning}")] if warning else []


def on_node_exit(event: Any, context: Any) -> None:
    """OnProcessExit: a node that exits non-zero stops the launch, and ros2 launch returns 1.

    LaunchService.run_async returns 1 only when an exception reaches its loop, which it logs
    and answers with a Shutdown of every process; a Shutdown action alone ends it with 0.
    Exit 0 needs nothing: once every node has exited the launch is idle and ends with 0.
    Once the launch shuts down (a failure, Ctrl-C) the exits it causes are not failures.
    """
    if event.returncode != 0 and not context.is_shutdown:
        raise NodeFailed(f"{event.process_name} exited with code {event.returncode}: the launch is stopped")


def suite_launch_description(config_file: str) -> Any:
    """The launch description of one machine (``config_file``: its file in config/)."""
    # ROS's launch, where installed; the type checker sees the repository's launch/ folder
    from launch import LaunchDescription  # type: ignore[attr-defined]
    from launch.actions import DeclareLaunchArgument, OpaqueFunction, RegisterEventHandler
    from launch.event_handlers import OnProcessExit

    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=description, choices=choices)
         for name, default, description, choices in _arguments(config_file)]
        + [RegisterEventHandler(OnProcessExit(on_exit=on_node_exit)),
           OpaqueFunction(function=gain_warning),
           OpaqueFunction(function=suite_processes)])
