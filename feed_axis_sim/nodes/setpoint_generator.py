"""setpoint_generator: publishes the machine's setpoint stream at a fixed rate.

The stream does not depend on the state, so in lockstep it runs ahead of the simulated
clock by a bounded number of ticks (:mod:`feed_axis_sim.sim.runtime.lookahead`), keeping it off
the critical path.
Realtime: a wall-clock timer at the setpoint rate counting from the plant's tick 0 (the origin
its RUNNING status carries), so that setpoint j and state j x d_sp are stamped for one instant;
and the cell interfaces (docs/ros_cell.md):
``joint_trajectory`` (trajectory_msgs/JointTrajectory), the ``move_axes`` action
(feed_axis_sim/action/MoveAxes), a ros2_control command stream (sensor_msgs/JointState on
``command_topic``, default ``joint_commands``) and the ``run_control`` service
(feed_axis_sim/srv/RunControl); :class:`feed_axis_sim.control.setpoint_mux.SetpointMux`
decides which drives the stream. In lockstep none of them exists: the stream is the
configured cycle, the same as the batch run's.
"""
from __future__ import annotations

from typing import Any

from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock

from feed_axis_sim.nodes.cell import CELL_PARAMETERS, CellInterfaces
from feed_axis_sim.nodes.run import run_node
from feed_axis_sim.nodes.suite_node import FLUSH_S, SuiteNode
from feed_axis_sim.nodes.qos import stream_qos
from feed_axis_sim.sim.runtime import LoopTimer
from feed_axis_sim.sim.runtime.lookahead import Lookahead
from feed_axis_sim.sim.runtime.pacing import SamplesDue
from feed_axis_sim.basics.records import SetpointSample, StatusSample
from feed_axis_sim.basics.timebase import NS_PER_S, period_ns, seconds, to_ns


class SetpointGenerator(SuiteNode):
    NODE_PARAMETERS = CELL_PARAMETERS

    def __init__(self) -> None:
        super().__init__("setpoint_generator")
        self.stage = self.machine.setpoint_stage()
        self.d_sp = self.rates.divider(self.rates.setpoint_hz)
        self.n_sp = -(-self.n_ticks // self.d_sp)       # ceil: one setpoint per d_sp ticks
        qos = stream_qos(self.mode)
        self.pub = self.create_publisher(self.setpoint_msg, "setpoint", qos)
        self.lookahead = Lookahead(self.n_sp, self.d_sp, self.rates.divider(self.rates.clock_hz))
        self.samples = SamplesDue(self.rates.setpoint_hz, self.n_sp, self.loop_time_ns)
        self.loop = LoopTimer(period_ns(self.rates.setpoint_hz), self.loop_time_ns)
        self.running = False
        self.follow_run_status()
        # lockstep: paced by this machine's own /clock; realtime: its timer (the plant publishes
        # no /clock there)
        subs = [self.create_subscription(Clock, "clock", self.on_clock, qos)] if self.mode == "lockstep" else []
        self.announce_ready_when([(self.pub, "setpoint")], subs)
        self.watch_lockstep_progress("/clock from plant_integrator")
        self.cell: CellInterfaces | None = None
        if self.mode == "realtime":
            if self.setpoint_record is SetpointSample:
                self.cell = CellInterfaces(self)
            else:
                self.get_logger().info("cell interfaces need an AxisSetpoint stream: not available "
                                       f"for {self.cfg.machine}")

    def on_status(self, msg: Any) -> None:
        # the stream starts when the plant starts the run (every node has matched by then)
        if msg.node == "plant_integrator" and msg.state == StatusSample.RUNNING:
            self.start(msg.origin_s)
        elif msg.node == "axis_controller" and self.cell is not None:
            self.cell.on_controller_status(msg.message)

    def start(self, origin: float = 0.0) -> None:
        """``origin``: the plant's tick 0 on the loop clock (realtime; 0: from now)."""
        if self.running:
            return
        self.running = True
        if self.mode == "lockstep":
            self.lookahead.publish_ahead(0, self.publish_sample)
        else:
            self.samples.start(int(round(origin * NS_PER_S)))
            if self.cell is not None:
                self.cell.start()
            self.on_tick()          # the first samples now: state 0 is on its way already
            self.create_timer(1.0 / self.rates.setpoint_hz, self.on_tick)

    def on_clock(self, msg: Clock) -> None:
        if self.mode != "lockstep" or not self.running:
            return
        self.progressed()
        clock_tick = to_ns(msg.clock.sec, msg.clock.nanosec) // period_ns(self.rates.control_hz)
        self.lookahead.publish_ahead(clock_tick, self.publish_sample)

    def publish_sample(self, j: int) -> bool:
        """Lockstep: publish sample j; False when the reliable keep-all history is full (a slow
        reader on a loaded machine): the look-ahead publishes it again on the next clock.
        rclpy raises a RuntimeError when rcl_publish fails."""
        try:
            self.publish_stream(self.pub, "setpoint", self.to_msg(self.stage.sample(j), self.setpoint_msg))
        except RuntimeError as err:
            self.warn_once("history_full", f"setpoint {j} not published ({err}): publishing resumes on the next clock")
            return False
        return True

    def on_tick(self) -> None:
        """Realtime: the samples due at this wall time; a late timer publishes the newest
        CATCH_UP of those it missed and skips older ones (the seq gap shows it) rather than
        shifting the profile in time (:class:`~feed_axis_sim.sim.runtime.pacing.SamplesDue`)."""
        if self.run_end.announced:      # the plant's DONE: the run is over (a run with no end, stopped)
            return
        self.loop.tick()
        for j in self.samples.due():
            sample = self.stage.sample(j) if self.cell is None else self.cell.sample(j)
            self.publish_stream(self.pub, "setpoint", self.to_msg(sample, self.setpoint_msg))

    def now(self) -> float:
        """Realtime: the generator's time since the start [s] (its setpoint stamps' clock)."""
        return float(seconds(self.loop_time_ns() - self.samples.origin_ns)) if self.running else 0.0

    def diagnostic_values(self) -> dict[str, Any]:
        vals = super().diagnostic_values()
        if self.cell is not None:
            vals.update(self.cell.diagnostic_values())
        return vals

    def work_complete(self) -> bool:
        return self.lookahead.complete() if self.mode == "lockstep" else self.samples.next >= self.n_sp

    def on_run_end(self) -> None:
        if self.cell is not None:
            self.cell.run_ended()
        self.pub.wait_for_all_acked(Duration(seconds=FLUSH_S))
        self.finish(0)


def main(args: list[str] | None = None) -> int:
    return run_node(SetpointGenerator, args)


if __name__ == "__main__":
    raise SystemExit(main())
