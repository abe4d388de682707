"""The suite's node graph, defined once: the project's launcher, the launch files and the
composed container start these nodes (no rclpy here)."""
from __future__ import annotations

__all__ = ["NODES", "RECORDER", "CONTAINER", "NODE_CLASSES", "OFF_CRITICAL_PATH", "CONSUMERS", "PRODUCERS",
           "nodes_of_run", "run_peers", "awaits_publisher", "start_peers"]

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


def run_peers(wait_for: str, recording: bool) -> tuple[str, ...]:
    """The nodes a run's start waits for: the comma-separated ``wait_for`` if given, else the
    machine's nodes and, when the run records (or a recorder is on the graph), the recorder."""
    explicit = tuple(n for n in wait_for.split(",") if n)
    return explicit or nodes_of_run(recording)


def awaits_publisher(topic: str, mode: str, peers: tuple[str, ...]) -> bool:
    """Does a subscription to ``topic`` wait, before its node says ready, until it has matched
    a publisher? A DDS reader drops the samples of a writer it has not discovered yet, and
    discovery is matched on each side separately (a lost announcement is repaired on the next
    heartbeat, seconds later on a busy machine). In lockstep every subscription waits; in
    realtime those whose producer is one of the run's ``peers``, so an input from outside the
    run (a cell's own node, started later) does not hold the start."""
    return mode == "lockstep" or PRODUCERS.get(topic) in peers


def start_peers(node: str, wait_for: str = "", record: bool = False) -> tuple[str, ...]:
    """The nodes ``node``'s start waits for: the plant the run's peers (:func:`run_peers`); the
    recorder every producer; any other node the consumers of what it publishes, the
    producers of what it subscribes to and the plant (whose RUNNING starts the run), and the
    recorder when the run records."""
    if node == "plant_integrator":
        peers = run_peers(wait_for, record)
    elif node == RECORDER:
        peers = NODES
    else:
        consumers = [c for t, p in PRODUCERS.items() if p == node for c in CONSUMERS.get(t, ())]
        producers = [PRODUCERS[t] for t, cs in CONSUMERS.items() if node in cs]
        peers = (*consumers, *producers, "plant_integrator") + ((RECORDER,) if record else ())
    return tuple(n for n in dict.fromkeys(peers) if n != node)
