"""The suite's node graph, defined once: the project's launcher, the launch files and the
composed container start these nodes (no rclpy here)."""
from __future__ import annotations

__all__ = ["NODES", "RECORDER", "CONTAINER", "NODE_CLASSES", "OFF_CRITICAL_PATH", "CONSUMERS", "PRODUCERS",
           "nodes_of_run"]

#: every machine's nodes, in start order; the recorder is added when the run records
NODES = ("setpoint_generator", "axis_controller", "plant_integrator", "tcp_deviation_monitor")
RECORDER = "recorder"
#: the executable that runs a machine's nodes composed in one process, one executor
CONTAINER = "suite_container"

#: node name -> class name in the module feed_axis_sim.nodes.<node name>
NODE_CLASSES = {"setpoint_generator": "SetpointGenerator", "axis_controller": "AxisController",
                "plant_integrator": "PlantIntegrator", "tcp_deviation_monitor": "TcpDeviationMonitor",
                "recorder": "Recorder"}

#: nodes off the lockstep critical path (plant <-> controller): with a process each they run
#: at a lower CPU priority, so that on a small machine the round trip gets the cores first
OFF_CRITICAL_PATH = ("setpoint_generator", "tcp_deviation_monitor", "recorder")


#: stream -> the suite nodes that subscribe to it (the recorder too, when one runs)
CONSUMERS = {"setpoint": ("axis_controller", "tcp_deviation_monitor"),
             "state": ("axis_controller", "tcp_deviation_monitor"),
             "command": ("plant_integrator",), "tcp_deviation": (), "clock": ("setpoint_generator",)}
#: stream -> the node that publishes it
PRODUCERS = {"setpoint": "setpoint_generator", "state": "plant_integrator", "command": "axis_controller",
             "tcp_deviation": "tcp_deviation_monitor", "clock": "plant_integrator"}


def nodes_of_run(record: bool) -> tuple[str, ...]:
    """The nodes a run starts."""
    return NODES + ((RECORDER,) if record else ())
