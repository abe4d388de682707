"""axis_controller: the drive's position/velocity cascade (or the machine's own controller).

Lockstep: for each state k, waits for the setpoint it holds (tick k // d_sp), computes
command k and publishes it: the only hop on the critical path besides the plant's.
Realtime: each state k is answered at once with command k from the latest setpoint, as a
drive samples its encoder and computes in the same cycle; the plant applies it from its next
tick, so the loop is the sampled-data loop of lockstep as long as the hop beats a period. A
watchdog timer goes to the safe state when the states stop.
"""
from __future__ import annotations

from typing import Any

from feed_axis_sim.msg import DriveCommand, PlantState
from rclpy.duration import Duration

from feed_axis_sim.nodes.run import run_node
from feed_axis_sim.nodes.suite_node import FLUSH_S, SuiteNode
from feed_axis_sim.nodes.qos import stream_qos
from feed_axis_sim.sim.runtime import STALE_S, LoopTimer, SetpointJoin
from feed_axis_sim.sim.runtime.alarm import DriveAlarm
from feed_axis_sim.sim.runtime.safe_command import safe_command
from feed_axis_sim.sim.runtime.stale import StaleInputs
from feed_axis_sim.control.cascade import CascadeGains
from feed_axis_sim.control.guard import LimitsParams
from feed_axis_sim.sim.inputs import InputCheck, SequenceCheck
from feed_axis_sim.sim.machine import LimitedController, ResettableController, TunableController
from feed_axis_sim.basics.records import CommandSample, StateSample, StatusSample
from feed_axis_sim.basics.timebase import period_ns

WATCHDOG_S = 0.01       # [s] realtime: how often silent inputs are looked for (a tenth of STALE_S)


class AxisController(SuiteNode):
    def __init__(self) -> None:
        super().__init__("axis_controller")
        self.stage = self.machine.controller_stage()
        self.d_sp = self.rates.divider(self.rates.setpoint_hz)
        qos = stream_qos(self.mode)
        self.pub_cmd = self.create_publisher(DriveCommand, "command", qos)
        subs = [self.stream_subscription(self.setpoint_msg, "setpoint", self.on_setpoint, qos),
                self.stream_subscription(PlantState, "state", self.on_state, qos)]
        self.last_cmd: CommandSample | None = None
        self.stale = StaleInputs(("setpoint", "state"), self.loop_time_ns)
        self.join = SetpointJoin(self.d_sp, self.mode == "lockstep", self.command, handle_in_realtime=False,
                                 setpoint_period_ns=period_ns(self.rates.setpoint_hz), clock=self.loop_time_ns)
        # what the stage can use (malformed samples are dropped here); in lockstep every state
        # comes in order, in realtime the latest counts and a silent stream resyncs
        self.check = InputCheck(self.machine)
        lockstep = self.mode == "lockstep"
        self.seq_state = SequenceCheck(next_only=lockstep, resync_s=None if lockstep else STALE_S)
        self.seq_setpoint = None if lockstep else SequenceCheck(resync_s=STALE_S)   # lockstep: the join
        self.loop = LoopTimer(period_ns(self.rates.control_hz), self.loop_time_ns)     # realtime: per state answered
        self.follow_run_status()
        if isinstance(self.stage, TunableController):      # a cascade controller: gains change at runtime
            self.enable_runtime_parameters("controller", CascadeGains, self.stage.set_gains)
        if isinstance(self.stage, LimitedController):      # contour monitoring: its limits too
            self.enable_runtime_parameters("limits", LimitsParams, self.stage.set_limits)
        self.alarm = DriveAlarm()       # commands saturated and in alarm, the latched alarm
        self.announce_ready_when([(self.pub_cmd, "command")], subs)
        self.watch_lockstep_progress("state from plant_integrator")
        if self.mode == "realtime":
            self.create_timer(WATCHDOG_S, self.on_watchdog)

    def on_setpoint(self, msg: Any) -> None:
        sp = self.accept("setpoint", msg, self.setpoint_record, self.check.setpoint, self.seq_setpoint,
                         1.0 / self.rates.setpoint_hz)
        if sp is None:
            return
        self.fresh("setpoint")
        self.join.add_setpoint(sp)

    def on_state(self, msg: PlantState) -> None:
        st = self.accept("state", msg, StateSample, self.check.state, self.seq_state, self.rates.control_period)
        if st is None:
            return
        self.progressed()
        self.fresh("state")
        self.join.add_state(st)
        if self.mode == "realtime":
            self.respond(st)

    def command(self, sp: Any, st: StateSample) -> None:
        cmd = self.stage.update(sp, st)
        self.alarm.count(cmd)
        self.publish_stream(self.pub_cmd, "command", self.to_msg(cmd, DriveCommand))

    def respond(self, st: StateSample) -> None:
        """Realtime: command k for state k, from setpoint k (the generator runs a sample ahead).
        A missed setpoint is bridged by continuing the last one's motion; a stale setpoint
        stream (the generator went silent) stops there and holds (SetpointJoin.setpoint_for)."""
        self.loop.tick()
        if self.join.latest_setpoint is None:
            return
        self.last_cmd = cmd = self.stage.update(self.join.setpoint_for(st), st)
        self.alarm.count(cmd)
        self.publish_stream(self.pub_cmd, "command", self.to_msg(cmd, DriveCommand))
        edge = self.alarm.edge(cmd, str(self.stage.report().get("alarm", "")))
        if edge:        # a drive-state change on run_status, for the cell (MoveAxes, RESET)
            self.publish_status(StatusSample.RUNNING, edge)

    def on_watchdog(self) -> None:
        """Realtime: each silent input reported on its own (a dead generator must be named
        even while the plant is silent too); a state older than STALE_S (the plant went
        silent) gives zero volts, so the integrator is never fed a command of stale data."""
        sp, st = self.join.latest_setpoint, self.join.latest_state
        if sp is None or st is None or self.finished:
            return
        last = {"setpoint": (sp.seq, "setpoint_generator"), "state": (st.seq, "plant_integrator")}
        for what, age in self.stale.went_stale():
            seq, producer = last[what]
            self.report_stale(what, producer, age, seq)
        if self.stale.stale["state"] and self.last_cmd is not None:
            cmd = safe_command(self.last_cmd, st.seq, self.rates.control_hz)
            self.publish_stream(self.pub_cmd, "command", self.to_msg(cmd, DriveCommand))

    def report_stale(self, what: str, producer: str, age: float, seq: int) -> None:
        """At once, on run_status, /diagnostics and the log."""
        text = f"{what} stale for {age * 1e3:.0f} ms (last seq {seq}): {producer} silent, safe state"
        self.notices.fault(text)
        self.get_logger().error(text)
        self.publish_status(StatusSample.RUNNING, text)

    def fresh(self, what: str) -> None:
        if self.stale.arrived(what):
            self.publish_status(StatusSample.RUNNING, f"{what} resumed")

    def on_status(self, msg: Any) -> None:
        # the generator's run_control RESET (realtime): a drive alarm is acknowledged once the
        # axis stands at the setpoint the generator took over
        if msg.node == "setpoint_generator" and msg.message.startswith("reset") and isinstance(self.stage, ResettableController):
            self.stage.request_reset()

    def diagnostic_values(self) -> dict[str, Any]:
        vals = super().diagnostic_values()
        if isinstance(self.stage, TunableController):
            g = self.stage.gains
            vals.update(kv_per_min=g.kv_per_min, k_FF=g.k_FF, k_p=g.k_p, k_i=g.k_i)
        report = self.stage.report()
        vals.update(report)
        change = self.alarm.latch(str(report.get("alarm", "")))
        if change.cleared and self.notices.clear_fault(change.cleared):     # acknowledged by a reset
            self.get_logger().info(f"alarm reset: {change.cleared}")
        if change.raised:
            self.notices.fault(change.raised)
            self.get_logger().error(change.raised)
        for event, n in report.items():
            if event.startswith("setpoint"):
                self.warn_once(event, f"{event} ({n} times)")
        return vals

    def node_report(self) -> dict[str, Any]:
        out = super().node_report()
        out["metrics"] = {"saturated_ticks": self.alarm.saturated_ticks, "alarm_ticks": self.alarm.alarm_ticks}
        return out

    def work_complete(self) -> bool:
        return self.join.n_done >= self.n_ticks

    def on_run_end(self) -> None:
        self.pub_cmd.wait_for_all_acked(Duration(seconds=FLUSH_S))
        if self.mode == "realtime":
            self.get_logger().info(f"loop: {self.loop.stats()}")
        self.finish(0)


def main(args: list[str] | None = None) -> int:
    return run_node(AxisController, args)


if __name__ == "__main__":
    raise SystemExit(main())
