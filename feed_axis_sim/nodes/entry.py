"""The node executables' entry points (setup.py console_scripts, what ``ros2 run`` and
``ros2 launch`` start): the stop request is taken over first, then the node's module is
imported and its ``main()`` run (:mod:`feed_axis_sim.nodes.stop`). An unset ``ROS_AUTOMATIC_DISCOVERY_RANGE`` becomes
LOCALHOST for the process."""
from __future__ import annotations

import importlib
import os

from feed_axis_sim.nodes import stop


def _main(name: str) -> int:
    stop.install()
    # an unset discovery range stays on this host (the network rule); a cell across hosts sets
    # SUBNET or static peers itself (docs/multi_host.md). Set at process start, never at import.
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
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
