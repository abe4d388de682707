"""suite_container: every node of a machine composed in one process, on one executor.

The composed deployment of the same node classes (as a ROS 2 component container holds
components): one process instead of five saves the per-process middleware and interpreter
cost, and the messages between the nodes stay inside the process's DDS participant. The nodes
are unchanged and separate; they read the same parameter file (``/**``) and talk over the
same topics::

    ros2 run feed_axis_sim suite_container --ros-args --params-file config/servo_axis.yaml \\
        -p clock_mode:=realtime -p record:=true -p record_dir:=bags

``record`` (bool, default false) adds the recorder (every node reads it: the plant waits for
it). ``nodes`` (comma-separated, default '' = all of the run's) composes only those: the
others run elsewhere (another process, another host: docs/multi_host.md). The process ends when the run is done; its exit code is the first failing node's, as a
node's own process would give.
"""
from __future__ import annotations

import importlib
import json
import os
import time
from typing import Callable, Iterator

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from feed_axis_sim.graph import CONTAINER, NODE_CLASSES, nodes_of_run
from feed_axis_sim.nodes.run import run_nodes


class SuiteContainer(Node):
    """The container's own node: reads ``record`` and reports the process's exit code to the
    launcher (``status_file``)."""

    def __init__(self) -> None:
        super().__init__(CONTAINER)
        self.record = bool(self.declare_parameter(
            "record", False, ParameterDescriptor(description="compose the recorder too", read_only=True)).value)
        self.nodes = tuple(n for n in str(self.declare_parameter(
            "nodes", "", ParameterDescriptor(description="comma-separated nodes to compose ('' = every node "
                                                         "of the run)", read_only=True)).value).split(",") if n)
        self.composed: list[str] = []
        self.status_file = str(self.declare_parameter(
            "status_file", "", ParameterDescriptor(description="the launcher's status file prefix",
                                                   read_only=True)).value)

    def write_report(self, code: int) -> None:
        """<status_file>.suite_container.json: the process's exit code, CPU time, pid and the
        nodes it composed."""
        if self.status_file:
            with open(f"{self.status_file}.{CONTAINER}.json", "w") as f:
                json.dump({"exit_code": code, "cpu_s": time.process_time(), "pid": os.getpid(),
                           "composed": self.composed}, f)


def _factory(name: str) -> Callable[[], Node]:
    module = importlib.import_module(f"feed_axis_sim.nodes.{name}")
    node_class: Callable[[], Node] = getattr(module, NODE_CLASSES[name])
    return node_class


def main(args: list[str] | None = None) -> int:
    made: list[SuiteContainer] = []

    def factories() -> Iterator[Callable[[], Node]]:
        # advanced by run_nodes after rclpy.init: the container's `record` decides the rest
        made.append(SuiteContainer())
        yield lambda: made[0]
        for name in nodes_of_run(made[0].record):
            if not made[0].nodes or name in made[0].nodes:
                made[0].composed.append(name)
                yield _factory(name)

    return run_nodes(factories(), args, report=lambda code: made[0].write_report(code) if made else None)


if __name__ == "__main__":
    raise SystemExit(main())
