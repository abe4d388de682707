"""The node executables' entry points (setup.py console_scripts, what ``ros2 run`` and
``ros2 launch`` start): the stop request is taken over first, then the node's module is
imported and its ``main()`` run (:mod:`feed_axis_sim.nodes.stop`). An unset ``ROS_AUTOMATIC_DISCOVERY_RANGE`` becomes
LOCALHOST for the process."""
from __future__ import annotations

import importlib
import os
import sys

from feed_axis_sim.nodes import stop


def ros_parameter(argv: list[str], name: str) -> str | None:
    """The value of ``-p name:=value`` (or ``--param``) among the ROS arguments of ``argv``."""
    value = None
    for flag, arg in zip(argv, argv[1:]):
        if flag in ("-p", "--param") and arg.startswith(f"{name}:="):
            value = arg.split(":=", 1)[1]
    return value


def announce_start(name: str, argv: list[str]) -> None:
    """The first line of a node, before its imports (numpy, scipy, numba, its machine: seconds
    on a loaded machine): which peers its start waits for (:func:`feed_axis_sim.graph.start_peers`).
    Once up it says every few seconds what has arrived and what is still missing."""
    from rclpy.logging import get_logger

    from feed_axis_sim.graph import start_peers
    record = (ros_parameter(argv, "record") or "false").lower() in ("true", "1", "yes", "on")
    peers = start_peers(name, ros_parameter(argv, "wait_for") or "", record)
    if peers:
        get_logger(name).info(f"starting: the run waits for {', '.join(peers)}")


def _main(name: str) -> int:
    stop.install()
    # an unset discovery range stays on this host (the network rule); a cell across hosts sets
    # SUBNET or static peers itself (docs/multi_host.md). Set at process start, never at import.
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if name != "suite_container":
        announce_start(name, sys.argv)
    code: int = importlib.import_module(f"feed_axis_sim.nodes.{name}").main()
    return code


def setpoint_generator() -> int:
    return _main("setpoint_generator")


def axis_controller() -> int:
    return _main("axis_controller")


def plant_integrator() -> int:
    return _main("plant_integrator")


def tcp_deviation_monitor() -> int:
    return _main("tcp_deviation_monitor")


def recorder() -> int:
    return _main("recorder")


def suite_container() -> int:
    return _main("suite_container")
