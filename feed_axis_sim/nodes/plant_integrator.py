"""plant_integrator: integrates the machine's plant between commands; owns /clock in lockstep.

Period k is integrated with the command of its slot, command k - d (d =
``rates.command_delay_ticks``, :class:`~feed_axis_sim.sim.runtime.slot.CommandSlots`), held at
the finer plant step. Lockstep: publishes state k, waits until command k - d is here,
integrates, publishes state k+1 and /clock. Realtime: a wall-clock timer at the control rate
integrates the periods that are due, each with its slot's command if it arrived in time,
else the last one held (a missed slot, counted); ``rates.command_watchdog_ticks`` misses in a
row put the drive in its safe state (zero volts, or zero speed where the drive closes the
velocity loop) until commands arrive in their slots again.
"""
from __future__ import annotations

import array
import dataclasses
import json
import math
import os
import time
from typing import Any

import numpy as np
from feed_axis_sim.msg import DriveCommand, PlantState, RunStatus
from rclpy.clock import Clock as RosClock
from rclpy.clock_type import ClockType
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from feed_axis_sim import exit_codes
from feed_axis_sim.control.cascade import CascadeGains
from feed_axis_sim.description.model import screw_ratios, slide_forces
from feed_axis_sim.models.base import DivergenceError
from feed_axis_sim.nodes.run import run_node
from feed_axis_sim.nodes.suite_node import FLUSH_S, SuiteNode
from feed_axis_sim.nodes.qos import stream_qos
from feed_axis_sim.nodes.scene import publish_description
from feed_axis_sim.sim.runtime import STALE_S, LoopTimer
from feed_axis_sim.sim.runtime.pacing import PeriodsDue
from feed_axis_sim.sim.runtime.slot import CommandSlots
from feed_axis_sim.basics.timebase import period_ns, seconds, split_ns
from feed_axis_sim.sim.inputs import InputCheck, SequenceCheck
from feed_axis_sim.sim.machine import RealtimeWarmUp
from feed_axis_sim.basics.records import CommandSample, StateSample, StatusSample


#: [s] between the last peer's ready and tick 0
SETTLE_S = 0.2


class PlantIntegrator(SuiteNode):
    def __init__(self) -> None:
        super().__init__("plant_integrator")
        self.stage = self.machine.plant_stage()
        qos = stream_qos(self.mode)
        self.pub_state = self.create_publisher(PlantState, "state", qos)
        # relative: /clock in the root namespace (what use_sim_time nodes read), /NS/clock for a
        # namespaced machine, so two machines in one graph keep their own simulated time.
        # Lockstep only (simulated time), or realtime with publish_clock (the plant's ROS time
        # of each tick); never over an external /clock
        self.pub_clock = (self.create_publisher(Clock, "clock", qos)
                          if not self.use_sim_time and (self.mode == "lockstep" or self.suite["publish_clock"])
                          else None)
        self.pub_joints = self.create_publisher(JointState, "joint_states", 10)
        # joint_states.effort: the force at each slide [N], the motor torque through the screw
        self.screw_ratios = np.asarray(screw_ratios(self.cfg, self.machine))
        # the machine's URDF on robot_description, latched (nodes/scene.py)
        self.pub_description = publish_description(self)
        self.d_joints = self.rates.divider(self.rates.joint_states_hz)
        self.joint_names = list(self.cfg.ros.joint_names)
        self.sub_cmd = self.stream_subscription(DriveCommand, "command", self.on_command, qos)
        self.x = self.stage.initial_state()
        self.u = np.zeros(self.stage.n_inputs)
        self.k = 0
        self.d_clock = self.rates.divider(self.rates.clock_hz)
        self.check = InputCheck(self.machine)
        lockstep = self.mode == "lockstep"
        self.slots = CommandSlots(self.rates.command_delay_ticks, self.stage.zero_command(),
                                  math.inf if lockstep else self.rates.command_watchdog_ticks)
        # lockstep: the commands come in order, each once; realtime: increasing, resync when silent
        self.seq_cmd = None if lockstep else SequenceCheck(resync_s=STALE_S, repeat=True)
        self.next_cmd = 0           # lockstep: the seq of the next command
        self.loop = LoopTimer(period_ns(self.rates.control_hz), self.loop_time_ns)
        self.pace = PeriodsDue(self.rates.control_hz, self.n_ticks, self.loop_time_ns)
        self.wall_start = 0.0
        self.started_at = 0.0
        self.started = False
        self._last_progress = 0.0
        self.ready_peers: set[str] = set()
        self.self_ready = False
        self._settled_at: float | None = None
        self.follow_run_status()
        if self.stage.drive is not None and len(self.stage.drive.ctrls) == 1:
            # the drive closes the velocity loop: controller.k_p, k_i and V_max change here (kv
            # and k_FF on axis_controller, which runs the position loop)
            self.enable_runtime_parameters("controller", CascadeGains, self.stage.drive.set_gains)
        # the handshake (and its first line: what the plant waits for) before the warm-up, which
        # takes a second on a loaded machine; "ready" comes from a timer, after it
        self.announce_ready_when([(self.pub_state, "state")], [self.sub_cmd])
        self.watch_lockstep_progress("command from axis_controller")
        self.stage.warm_up()        # start-up work, not the first period's (lockstep or realtime)
        if self.mode == "realtime" and isinstance(self.machine, RealtimeWarmUp):
            self.machine.warm_up_realtime()     # the gantry's bins along its move, before the handshake

    def on_ready(self) -> None:
        self.self_ready = True
        self._startup.feed()
        self._wait_report.restart()
        # on the steady clock: with use_sim_time ROS time stands still until the first /clock
        self._peer_timer = self.create_timer(0.05, self.try_start, clock=RosClock(clock_type=ClockType.STEADY_TIME))

    def on_status(self, msg: Any) -> None:
        if msg.state == StatusSample.STARTING and msg.message == "ready":
            self.ready_peers.add(msg.node)
            self.try_start()

    def waiting_for(self) -> tuple[list[str], list[str]]:
        """(what tick 0 waits for, the peers that have said ready). Tick 0 waits for the
        peers (``wait_for`` if given, else the graph's nodes and any recorder on the graph)
        until each has said ready, then for the state's subscribers. Only what is missing is
        named: a peer not on the graph; peers on the graph that are not ready yet wait
        themselves and log what for, so they are named only when nothing else is missing."""
        peers = [n for n in self.run_peers() if n != self.get_name()]
        pending = [n for n in peers if n not in self.ready_peers]
        ready = [n for n in peers if n in self.ready_peers]
        if pending:
            ns = self.get_namespace()
            on_graph = {n for n, nns in self.get_node_names_and_namespaces() if nns == ns}
            absent = [n for n in pending if n not in on_graph]
            if absent:
                up = [n for n in pending if n in on_graph]
                return ([f"{n} (not on the graph)" for n in absent],
                        ready + [f"{n} (up, waiting itself)" for n in up])
            return [f"'ready' from {', '.join(pending)} (up; each logs what it waits for)"], ready
        if self.pub_state.get_subscription_count() < self.expected_subscribers("state"):
            return ["the state's subscribers to match"], ready
        return [], ready

    def try_start(self) -> None:
        if self.started or not self.self_ready:
            return
        waiting, arrived = self.waiting_for()
        if waiting:
            self._settled_at = None
            if self._startup.expired():
                self._peer_timer.cancel()
                self.give_up(f"the run did not start within {self._startup.timeout:g} s: waiting for "
                             + "; ".join(waiting))
            elif self._wait_report.due():
                self.log_wait(waiting, arrived)
            return
        # every peer said ready: give a writer that matched its readers only now (a recorder
        # discovered late) a moment for the reverse match before tick 0
        now = time.monotonic()
        if self._settled_at is None:
            self._settled_at = now
        if now - self._settled_at < SETTLE_S or (self.mode == "realtime" and not self.clock_running()):
            return
        self._peer_timer.cancel()
        self.started = True
        self.mark_run_start()
        self.wall_start = time.perf_counter()
        start_ns = self.pace.start()
        # the stamps' origin: the node clock at tick 0 (ROS time, read at the loop clock's
        # reading; with use_sim_time both are the external /clock); lockstep: 0
        origin_ns = start_ns if self.use_sim_time else self.ros_now_ns()
        self.t_start = float(seconds(start_ns))
        self.run_origin = self.t_start
        if self.mode == "realtime":
            self.set_stamp_origin(origin_ns)
        self.started_at = time.time()
        self.publish_status(StatusSample.RUNNING)      # realtime: with t_start, the suite's tick 0
        self.publish_state()
        if self.mode == "lockstep":
            self.step_lockstep()                         # d > 0: the first d slots need no command
        else:
            self.loop_timer = self.create_timer(self.rates.control_period, self.on_tick)

    def publish_state(self) -> None:
        st = self.stage.observe(self.x, self.u, self.k, self.rates.control_hz)
        self.publish_stream(self.pub_state, "state", self.to_msg(st, PlantState))
        if self.k % self.d_joints == 0:
            self.publish_joint_states(st)
        if self.k % self.d_clock == 0 and self.pub_clock is not None:
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = split_ns((self.stamp_origin_ns or 0) + st.stamp_ns)
            self.pub_clock.publish(clock)
        now = time.perf_counter()
        if self.status_file and now - self._last_progress > 0.2:
            self._last_progress = now
            self.write_status_file(done=False)

    def publish_joint_states(self, st: StateSample) -> None:
        """sensor_msgs/JointState: one joint per axis; position [m] and velocity [m/s] are the
        drives' feedback, effort the force at the slide [N], the motor torque through the screw
        (F = T / h, h = lead / 2π; the motor torque itself is in ``state``)."""
        force = slide_forces(self.screw_ratios, st.motor_torque)
        js = JointState(name=self.joint_names, position=array.array("d", st.axis_position.tobytes()),
                        velocity=array.array("d", st.axis_velocity.tobytes()),
                        effort=array.array("d", force.tobytes()))
        js.header.stamp.sec, js.header.stamp.nanosec = split_ns((self.stamp_origin_ns or 0) + st.stamp_ns)
        js.header.frame_id = self.cfg.ros.frame_id
        self.pub_joints.publish(js)

    def advance(self) -> bool:
        """Integrate period k with its slot's command (realtime: reports a watchdog trip)."""
        cmd, event = self.slots.take(self.k)
        if event.kind == "fault":
            text = event.describe(self.rates.control_period, speed=self.stage.drive is not None)
            self.get_logger().error(text)
            self.notices.fault(text)
            # RUNNING, not FAULT: the run goes on in the safe state, and recovers when commands return
            self.publish_status(StatusSample.RUNNING, text)
        elif event.kind == "resumed":
            self.publish_status(StatusSample.RUNNING, "commands resumed")
        try:
            self.x = self.stage.advance(self.x, cmd)
        except DivergenceError as err:
            self.get_logger().error(str(err))
            self.notices.fault(str(err))
            self.publish_status(StatusSample.FAULT, str(err))
            self.done(exit_codes.DIVERGED)
            return False
        self.u = self.stage.applied
        self.k += 1
        return True

    def on_command(self, msg: DriveCommand) -> None:
        cmd = self.accept("command", msg, CommandSample, self.check.command, self.seq_cmd, self.rates.control_period)
        if cmd is None:
            return
        if self.mode == "realtime":
            self.slots.put(cmd)         # after its slot: dropped and counted, never applied late
            return
        if self.finished:
            return
        if cmd.seq != self.next_cmd:
            # a duplicate or a foreign writer's sample: dropped; if the command never comes, the
            # launcher's stall detection stops the run naming the controller
            self.reject("command", f"out of sequence: seq {cmd.seq}, expected {self.next_cmd}")
            return
        self.next_cmd += 1
        self.progressed()
        self.slots.put(cmd)
        self.step_lockstep()

    def step_lockstep(self) -> None:
        """Integrate every period whose slot's command is here (d > 0: several in a row)."""
        while not self.finished and self.slots.ready(self.k):
            if not self.advance():
                return
            if self.k < self.n_ticks:
                self.publish_state()
            else:
                self.done(0)

    def on_tick(self) -> None:
        """Realtime: simulated time follows the wall clock. A late timer does not stretch
        time: the plant catches up the periods that are due (each with its slot's command)
        and counts them (:class:`~feed_axis_sim.sim.runtime.pacing.PeriodsDue`)."""
        self.loop.tick()
        due = self.pace.due()
        steps = 0
        while self.k < due:
            if not self.advance():
                return
            steps += 1
        self.pace.integrated(steps)
        if self.k < self.n_ticks:
            if steps:
                self.publish_state()
        else:
            self.loop_timer.cancel()
            self.done(0)

    def loop_report(self) -> dict[str, Any]:
        """The loop's periods, the periods caught up late, and the command slots: hit, missed
        (the last command held), the longest run of misses, watchdog trips, commands that
        arrived after their slot."""
        return {**self.loop.stats(), "caught_up_periods": self.pace.caught_up, **self.slots.report(),
                "command_delay_ticks": self.slots.delay, "late_commands": self.slots.late}

    def diagnostic_values(self) -> dict[str, Any]:
        vals = super().diagnostic_values()
        if self.mode == "realtime":
            vals.update(caught_up_periods=self.pace.caught_up, late_commands=self.slots.late,
                        **self.slots.report())
        return vals

    def node_report(self) -> dict[str, Any]:
        out = super().node_report()
        out["metrics"] = {"energy_motoring_J": float(self.stage.energy.sum())}
        return out

    def sim_time(self) -> float:
        return self.k * self.rates.control_period

    def publish_status(self, state: int, message: str = "") -> None:
        wall = time.perf_counter() - self.wall_start if self.wall_start else 0.0
        origin = self.t_start if self.mode == "realtime" and self.started else 0.0
        rec = self.status(state, self.sim_time(), wall, self.k, message, origin)
        if self.mode == "realtime" and not self.started:        # before tick 0: at its ROS time
            rec = dataclasses.replace(rec, stamp_ns=self.ros_now_ns())
        # realtime: stamped t0 + k x period on ROS time (RUNNING: t0 itself, the run's origin)
        self.pub_status.publish(self.to_msg(rec, RunStatus))

    def on_run_end(self) -> None:
        pass        # the plant ends the run itself

    def on_stop_request(self) -> bool:
        """Realtime, once running (a run with no end ends this way): the run ends here as at
        its last tick, DONE with the loop statistics, so every node finishes in order and the
        recorder closes a bag that holds what was published. Lockstep stops at once."""
        if self.mode != "realtime" or not self.started or self.finished:
            return False
        if getattr(self, "loop_timer", None) is not None:
            self.loop_timer.cancel()
        self.done(0)
        return True

    def write_status_file(self, done: bool) -> None:
        wall = time.perf_counter() - self.wall_start
        data: dict[str, Any] = {"sim_time_s": self.sim_time(), "wall_time_s": wall, "ticks": self.k,
                "started_at": self.started_at,
                "total_ticks": None if self.endless else self.n_ticks, "done": done, "exit_code": self.exit_code}
        if self.mode == "realtime":
            data["loop"] = self.loop_report()
        tmp = self.status_file + ".tmp"
        with open(tmp, "w") as f:
            json.dump(data, f)
        os.replace(tmp, self.status_file)

    def done(self, code: int) -> None:
        if code == 0:
            # realtime: the loop statistics travel in the bag, inside the DONE status
            loop = {"loop": self.loop_report()} if self.mode == "realtime" else None
            self.publish_status(StatusSample.DONE, json.dumps(loop) if loop else "")
        self.exit_code = code
        if self.status_file:
            self.write_status_file(done=True)
        self.pub_status.wait_for_all_acked(Duration(seconds=FLUSH_S))
        self.pub_state.wait_for_all_acked(Duration(seconds=FLUSH_S))
        self.finish(code)


def main(args: list[str] | None = None) -> int:
    return run_node(PlantIntegrator, args)


if __name__ == "__main__":
    raise SystemExit(main())
