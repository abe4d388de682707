"""setpoint_generator: publishes the machine's setpoint stream at a fixed rate.

The stream does not depend on the state, so in lockstep it runs ahead of the simulated
clock by a bounded number of ticks (``LOOKAHEAD``), keeping it off the critical path.
Realtime: a wall-clock timer at the setpoint rate counting from the plant's tick 0 (the origin
its RUNNING status carries), so that setpoint j and state j x d_sp are stamped for one instant;
and the cell interfaces (docs/ros_cell.md):
``joint_trajectory`` (trajectory_msgs/JointTrajectory), the ``move_axes`` action
(feed_axis_msgs/action/MoveAxes), a ros2_control command stream (sensor_msgs/JointState on
``command_topic``, default ``joint_commands``) and the ``run_control`` service
(feed_axis_msgs/srv/RunControl); :class:`feed_axis_sim.control.trajectory.SetpointMux`
decides which drives the stream. In lockstep none of them exists: the stream is the
configured cycle, the same as the batch run's.
"""
from __future__ import annotations


from rclpy._rclpy_pybind11 import RCLError
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock

from feed_axis_sim.nodes.cell import CELL_PARAMETERS, CellInterfaces
from feed_axis_sim.nodes.common import SuiteNode, run_node
from feed_axis_sim.nodes.conversion import record_to_msg
from feed_axis_sim.nodes.qos import stream_qos
from feed_axis_sim.sim.runtime import LoopTimer
from feed_axis_sim.sim.records import SetpointSample, StatusSample

#: how many control ticks the generator may run ahead of /clock in lockstep, beyond one
#: clock period (the plant publishes /clock at rates.clock_hz)
LOOKAHEAD = 32
#: realtime: how many samples a late timer still publishes (older ones are skipped)
CATCH_UP = 20
#: realtime: samples published ahead of their time, as an interpolator hands the drive the
#: setpoint of the next cycle: the controller has setpoint k when state k comes
LEAD = 1


class SetpointGenerator(SuiteNode):
    NODE_PARAMETERS = CELL_PARAMETERS

    def __init__(self) -> None:
        super().__init__("setpoint_generator")
        self.stage = self.machine.setpoint_stage()
        self.d_sp = self.rates.divider(self.rates.setpoint_hz)
        self.n_sp = -(-self.n_ticks // self.d_sp)       # ceil: one setpoint per d_sp ticks
        qos = stream_qos(self.mode)
        self.pub = self.create_publisher(self.setpoint_msg, "setpoint", qos)
        self.j = 0
        self.clock_tick = 0
        self.loop = LoopTimer(1.0 / self.rates.setpoint_hz, self.loop_time)
        self.running = False
        self.follow_run_status()
        clock = self.create_subscription(Clock, "clock", self.on_clock, qos)   # this machine's own
        self.announce_ready_when([(self.pub, "setpoint")], [clock])
        self.watch_lockstep_progress("/clock from plant_integrator")
        self.cell = None
        if self.mode == "realtime":
            if self.setpoint_record is SetpointSample:
                self.cell = CellInterfaces(self)
            else:
                self.get_logger().info("cell interfaces need an AxisSetpoint stream: not available "
                                       f"for {self.cfg.machine}")

    def on_status(self, msg) -> None:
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
            self.publish_ahead()
        else:
            now = self.loop_time()
            self.t_start = origin if 0.0 < origin <= now else now
            if self.cell is not None:
                self.cell.start()
            self.on_tick()          # the first samples now: state 0 is on its way already
            self.create_timer(1.0 / self.rates.setpoint_hz, self.on_tick)

    def on_clock(self, msg: Clock) -> None:
        if self.mode != "lockstep" or not self.running:
            return
        self.progressed()
        ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        self.clock_tick = ns // (1_000_000_000 // self.rates.control_hz)
        self.publish_ahead()

    def publish_ahead(self) -> None:
        ahead = (LOOKAHEAD + self.rates.divider(self.rates.clock_hz)) // self.d_sp
        limit = min(self.n_sp, self.clock_tick // self.d_sp + ahead)
        while self.j < limit:
            try:
                self.publish_stream(self.pub, "setpoint", record_to_msg(self.stage.sample(self.j), self.setpoint_msg))
            except RCLError:
                # the reliable keep-all history is full (a slow listener on a loaded machine):
                # sample j is published again on the next clock; nothing is skipped
                self.warn_once("history_full", "setpoint history full: publishing resumes on the next clock")
                return
            self.j += 1

    def on_tick(self) -> None:
        """Realtime: the samples due at this wall time. A late timer publishes the ones it
        missed, up to CATCH_UP, and skips older ones (the seq gap shows it) rather than
        shifting the profile in time."""
        self.loop.tick()
        due = min(int((self.loop_time() - self.t_start) * self.rates.setpoint_hz) + LEAD, self.n_sp - 1)
        self.j = max(self.j, due - CATCH_UP + 1)
        while self.j <= due:
            sample = self.stage.sample(self.j) if self.cell is None else self.cell.sample(self.j)
            self.publish_stream(self.pub, "setpoint", record_to_msg(sample, self.setpoint_msg))
            self.j += 1

    def now(self) -> float:
        """Realtime: the generator's time since the start [s] (its setpoint stamps' clock)."""
        return self.loop_time() - self.t_start if self.running else 0.0

    def diagnostic_values(self) -> dict:
        vals = super().diagnostic_values()
        if self.cell is not None:
            vals.update(self.cell.diagnostic_values())
        return vals

    def work_complete(self) -> bool:
        return self.j >= self.n_sp

    def on_run_end(self) -> None:
        if self.cell is not None:
            self.cell.run_ended()
        self.pub.wait_for_all_acked(Duration(seconds=1.0))
        self.finish(0)


def main(args=None) -> int:
    return run_node(SetpointGenerator, args)


if __name__ == "__main__":
    raise SystemExit(main())
