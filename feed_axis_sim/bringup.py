"""The ros2_control bring-up as ROS 2 launch actions for a regular install (``launch`` and
``launch_ros`` are imported only when called), on what :mod:`feed_axis_sim.launch_description`
owns (the suite's arguments, their checks and processes, robot_state_publisher's node).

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

from feed_axis_sim.launch_description import (CHOICES, PACKAGE, RSP_ARGUMENT, check_arguments, fail_launch,
                                              launch_arguments, launch_config, on_node_exit, rsp_node,
                                              suite_processes)

__all__ = ["bringup_launch_description", "bringup_processes", "hardware_topics", "CONTROLLERS"]

#: the controllers a bring-up spawns, in order; the stepper takes pulse trains, no position commands
CONTROLLERS = {"servo_axis": ("joint_state_broadcaster", "joint_trajectory_controller"),
               "gantry": ("joint_state_broadcaster", "joint_trajectory_controller"),
               "stepper_stage": ("joint_state_broadcaster",)}


def _join(*parts: str) -> str:
    return "/".join(p.strip("/") for p in parts if p.strip("/"))


def hardware_topics(namespace: str, hardware_namespace: str) -> tuple[str, str, str]:
    """(the suite's namespace, the absolute joint_commands and joint_states topics of TopicBasedSystem)."""
    hw = _join(namespace, hardware_namespace)
    return hw, "/" + _join(hw, "joint_commands"), "/" + _join(hw, "joint_states")


def bringup_processes(context: Any) -> list[Any]:
    """OpaqueFunction: the suite, robot_state_publisher, the controller manager and the spawners."""
    from launch_ros.actions import Node
    from feed_axis_sim.description.model import render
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
        cfg = launch_config(arg)
        urdf = render(cfg, ros2_control=True, joint_commands_topic=commands, joint_states_topic=states)
    except (ImportError, ParameterError, ValueError) as err:
        return fail_launch(context, f"no robot description for the controller manager: {err}")
    cm = "/" + _join(ns, "controller_manager")
    out = suite_processes(context, namespace=hw)
    if arg["robot_state_publisher"] != "false":
        out.append(rsp_node(ns, urdf, arg["use_sim_time"] == "true"))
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
    machine = Path(config_file).stem
    # the cell's inputs exist in realtime; a cell runs until it is stopped (no end)
    defaults = {"clock_mode": "realtime", "duration": "-1", "record": "false",
                "namespace": ""}
    described = {"namespace": "namespace of the controller manager, its controllers and robot_state_publisher"}
    args = [(n, defaults.get(n, d), described.get(n, text), CHOICES.get(n)) for n, d, text in launch_arguments(config_file)]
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
