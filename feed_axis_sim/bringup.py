"""robot_state_publisher beside the suite, and the ros2_control bring-up, as ROS 2 launch
actions for a regular install (``launch`` and ``launch_ros`` are imported only when called).

* :func:`robot_state_publisher_nodes` (every launch file, ``robot_state_publisher:=auto|true|false``):
  robot_state_publisher with the machine's URDF, rendered with the launch's parameter files, in
  the suite's namespace; auto starts it where its package is in the ament index.
* :func:`bringup_launch_description` (``launch/<machine>_bringup.launch.py``): the suite in
  realtime under ``<namespace>/<hardware_namespace>`` (the emulated hardware: its
  ``joint_states`` and ``joint_commands`` there), and in ``<namespace>`` robot_state_publisher
  (the URDF with the TopicBasedSystem block), the controller manager (``ros2_control_node``)
  and the spawners of joint_state_broadcaster and joint_trajectory_controller. The controllers'
  ``joint_states`` (``/<namespace>/joint_states``) and the suite's
  (``/<namespace>/hardware/joint_states``) so never collide.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any


__all__ = ["RSP_ARGUMENT", "rsp_installed", "robot_state_publisher_nodes", "bringup_launch_description",
           "bringup_processes", "hardware_topics", "CONTROLLERS"]

#: (name, default, description, choices) of the launch argument
RSP_ARGUMENT = ("robot_state_publisher", "auto",
                "start robot_state_publisher with the machine's URDF (joint frames on tf from joint_states); "
                "auto: where its package is installed", ["auto", "true", "false"])
#: the controllers a bring-up spawns, in order; the stepper takes pulse trains, no position commands
CONTROLLERS = {"servo_axis": ("joint_state_broadcaster", "joint_trajectory_controller"),
               "gantry": ("joint_state_broadcaster", "joint_trajectory_controller"),
               "stepper_stage": ("joint_state_broadcaster",)}
PACKAGE = "feed_axis_sim"


def rsp_installed() -> bool:
    """Is robot_state_publisher's package in the ament index?"""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        get_package_prefix("robot_state_publisher")
    except (PackageNotFoundError, ValueError, KeyError, LookupError):
        return False
    return True


def _join(*parts: str) -> str:
    return "/".join(p.strip("/") for p in parts if p.strip("/"))


def _config(arg: dict[str, str]) -> Any:
    """The run configuration of the launch's parameter file and realtime profile."""
    from feed_axis_sim.launch_description import _realtime_profile
    from feed_axis_sim.params import load_run_config
    return load_run_config(arg["params_file"], _realtime_profile(arg))


def _rsp_node(namespace: str, urdf: str, use_sim_time: bool) -> Any:
    from launch_ros.actions import Node
    from launch_ros.parameter_descriptions import ParameterValue
    # tf relative to the namespace, as the suite's (and its bags') tf: /tf in the root namespace
    return Node(package="robot_state_publisher", executable="robot_state_publisher", namespace=namespace,
                output="screen", remappings=[("/tf", "tf"), ("/tf_static", "tf_static")],
                parameters=[{"robot_description": ParameterValue(urdf, value_type=str),
                             "use_sim_time": use_sim_time}])


def robot_state_publisher_nodes(context: Any) -> list[Any]:
    """robot_state_publisher in the suite's namespace, as the argument asks (after the suite's
    processes, whose arguments are checked: :func:`feed_axis_sim.launch_description.start_suite`)."""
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
        urdf = render(_config(arg))
    except (ImportError, ParameterError, ValueError) as err:
        log.warning(f"robot_state_publisher not started: no description ({err})")
        return []
    return [_rsp_node(arg["namespace"], urdf, arg.get("use_sim_time") == "true")]


def hardware_topics(namespace: str, hardware_namespace: str) -> tuple[str, str, str]:
    """(the suite's namespace, the absolute joint_commands and joint_states topics of TopicBasedSystem)."""
    hw = _join(namespace, hardware_namespace)
    return hw, "/" + _join(hw, "joint_commands"), "/" + _join(hw, "joint_states")


def bringup_processes(context: Any) -> list[Any]:
    """OpaqueFunction: the suite, robot_state_publisher, the controller manager and the spawners."""
    from launch_ros.actions import Node
    from feed_axis_sim.description.model import render
    from feed_axis_sim.launch_description import check_arguments, fail_launch, suite_processes
    refused = check_arguments(context)
    if refused:
        return refused
    arg = context.launch_configurations
    if arg["robot_state_publisher"] not in ("true", "false"):
        return fail_launch(context, f"launch argument robot_state_publisher:={arg['robot_state_publisher']!r} "
                                    "is not one of true, false")
    ns = arg["namespace"].strip("/")
    hw, commands, states = hardware_topics(ns, arg["hardware_namespace"])
    from feed_axis_sim.params import ParameterError
    try:
        cfg = _config(arg)
        urdf = render(cfg, ros2_control=True, joint_commands_topic=commands, joint_states_topic=states)
    except (ImportError, ParameterError, ValueError) as err:
        return fail_launch(context, f"no robot description for the controller manager: {err}")
    cm = "/" + _join(ns, "controller_manager")
    out = suite_processes(context, namespace=hw)
    if arg["robot_state_publisher"] != "false":
        out.append(_rsp_node(ns, urdf, arg["use_sim_time"] == "true"))
    out.append(Node(package="controller_manager", executable="ros2_control_node", namespace=ns, output="screen",
                    parameters=[arg["controllers_file"], {"use_sim_time": arg["use_sim_time"] == "true"}]))
    out.append(Node(package="controller_manager", executable="spawner", namespace=ns, output="screen",
                    arguments=[*CONTROLLERS[cfg.machine], "--controller-manager", cm,
                               "--param-file", arg["controllers_file"]]))
    return out


def bringup_launch_description(config_file: str) -> Any:
    """The ros2_control bring-up of one machine (``config_file``: its file in config/)."""
    from launch import LaunchDescription  # type: ignore[attr-defined]
    from launch.actions import DeclareLaunchArgument, OpaqueFunction, RegisterEventHandler
    from launch.event_handlers import OnProcessExit
    from launch.substitutions import PathJoinSubstitution
    from launch_ros.substitutions import FindPackageShare
    from feed_axis_sim.launch_description import CHOICES, _arguments, on_node_exit
    machine = Path(config_file).stem
    # the cell's inputs exist in realtime; a cell runs until it is stopped (no end)
    defaults = {"clock_mode": "realtime", "duration": "-1", "record": "false",
                "namespace": ""}
    described = {"namespace": "namespace of the controller manager, its controllers and robot_state_publisher"}
    args = [(n, defaults.get(n, d), described.get(n, text), CHOICES.get(n)) for n, d, text in _arguments(config_file)]
    args += [("hardware_namespace", "hardware", "the suite (the emulated hardware) runs in "
              "<namespace>/<hardware_namespace>: its joint_states and joint_commands there", None),
             ("controllers_file", PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "ros2_control",
                                                        f"{machine}_controllers.yaml"]),
              "controller_manager and controller parameters", None),
             (RSP_ARGUMENT[0], "true", "false: no robot_state_publisher", ["true", "false"])]
    # the closed values in the description, checked by bringup_processes (one line each)
    return LaunchDescription(
        [DeclareLaunchArgument(n, default_value=d, description=f"{text} ({'|'.join(ch)})" if ch else text)
         for n, d, text, ch in args]
        + [RegisterEventHandler(OnProcessExit(on_exit=on_node_exit)),
           OpaqueFunction(function=bringup_processes)])
