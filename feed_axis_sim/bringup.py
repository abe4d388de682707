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

from feed_axis_sim.params import realtime_profile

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
    from feed_axis_sim.params import load_run_config
    files = [arg["params_file"]]
    if arg.get("clock_mode") == "realtime" and arg.get("realtime_profile"):
        rp = arg["realtime_profile"]
        profile = realtime_profile(arg["params_file"]) if rp == "auto" else Path(rp)
        files += [str(profile)] if profile is not None else []
    return load_run_config(files[0], files[1:])


def _rsp_node(namespace: str, urdf: str, use_sim_time: bool) -> Any:
    from launch_ros.actions import Node
    from launch_ros.parameter_descriptions import ParameterValue
    # tf relative to the namespace, as the suite's (and its bags') tf: /tf in the root namespace
    return Node(package="robot_state_publisher", executable="robot_state_publisher", namespace=namespace,
                output="screen", remappings=[("/tf", "tf"), ("/tf_static", "tf_static")],
                parameters=[{"robot_description": ParameterValue(urdf, value_type=str),
                             "use_sim_time": use_sim_time}])


def robot_state_publisher_nodes(context: Any) -> list[Any]:
    """OpaqueFunction: robot_state_publisher in the suite's namespace, as the argument asks."""
    from launch.actions import LogInfo
    arg = context.launch_configurations
    want = arg.get("robot_state_publisher", "auto")
    if want == "false" or (want == "auto" and not rsp_installed()):
        return [] if want == "false" else [LogInfo(msg="robot_state_publisher is not installed: not started "
                                                       "(the suite publishes robot_description itself)")]
    from feed_axis_sim.description.model import render
    from feed_axis_sim.params import ParameterError
    try:
        urdf = render(_config(arg))
    except (ImportError, ParameterError, ValueError) as err:
        return [LogInfo(msg=f"robot_state_publisher not started: no description ({err})")]
    return [_rsp_node(arg["namespace"], urdf, arg.get("use_sim_time") == "true")]


def hardware_topics(namespace: str, hardware_namespace: str) -> tuple[str, str, str]:
    """(the suite's namespace, the absolute joint_commands and joint_states topics of TopicBasedSystem)."""
    hw = _join(namespace, hardware_namespace)
    return hw, "/" + _join(hw, "joint_commands"), "/" + _join(hw, "joint_states")


def bringup_processes(context: Any) -> list[Any]:
    """OpaqueFunction: the suite, robot_state_publisher, the controller manager and the spawners."""
    from launch_ros.actions import Node
    from feed_axis_sim.description.model import render
    from feed_axis_sim.launch_description import suite_processes
    arg = context.launch_configurations
    ns = arg["namespace"].strip("/")
    hw, commands, states = hardware_topics(ns, arg["hardware_namespace"])
    cfg = _config(arg)
    urdf = render(cfg, ros2_control=True, joint_commands_topic=commands, joint_states_topic=states)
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
    from feed_axis_sim.launch_description import _arguments, on_node_exit
    machine = Path(config_file).stem
    # the cell's inputs exist in realtime; a cell runs until it is stopped (an hour by default)
    defaults = {"clock_mode": "realtime", "duration": "3600.0", "record": "false",
                "namespace": ""}
    described = {"namespace": "namespace of the controller manager, its controllers and robot_state_publisher"}
    args = [(n, defaults.get(n, d), described.get(n, text), ch) for n, d, text, ch in _arguments(config_file)]
    args += [("hardware_namespace", "hardware", "the suite (the emulated hardware) runs in "
              "<namespace>/<hardware_namespace>: its joint_states and joint_commands there", None),
             ("controllers_file", PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "ros2_control",
                                                        f"{machine}_controllers.yaml"]),
              "controller_manager and controller parameters", None),
             (RSP_ARGUMENT[0], "true", "false: no robot_state_publisher", ["true", "false"])]
    return LaunchDescription(
        [DeclareLaunchArgument(n, default_value=d, description=text, choices=ch) for n, d, text, ch in args]
        + [RegisterEventHandler(OnProcessExit(on_exit=on_node_exit)),
           OpaqueFunction(function=bringup_processes)])
