"""The suite's runtime policies without ROS: what a node decides about time, order and
silence, on an injected clock, so that it is tested without DDS (the nodes only call it)."""
from feed_axis_sim.sim.runtime.join import SetpointJoin
from feed_axis_sim.sim.runtime.loop_timer import LoopTimer
from feed_axis_sim.sim.runtime.policy import FUTURE_S, STALE_S

__all__ = ["FUTURE_S", "STALE_S", "LoopTimer", "SetpointJoin"]
