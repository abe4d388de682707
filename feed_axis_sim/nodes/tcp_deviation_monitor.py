"""tcp_deviation_monitor: deviation of the actual tool point from the nominal one.

Listens to setpoints and states (off the critical path), publishes ``tcp_deviation`` at the
monitor rate with running peak and RMS and the tolerance-tunnel flag.
"""
from __future__ import annotations

from typing import Any

from feed_axis_sim.msg import PlantState, TcpDeviation
from rclpy.duration import Duration

from feed_axis_sim.nodes.run import run_node
from feed_axis_sim.nodes.suite_node import FLUSH_S, SuiteNode
from feed_axis_sim.nodes.qos import stream_qos
from feed_axis_sim.nodes.scene import TcpFramePublisher
from feed_axis_sim.sim.runtime import STALE_S, LoopTimer, SetpointJoin
from feed_axis_sim.sim.inputs import InputCheck, SequenceCheck
from feed_axis_sim.monitor.deviation import MonitorParams
from feed_axis_sim.monitor.run_peaks import FollowingErrorPeak
from feed_axis_sim.basics.records import DeviationSample, StateSample
from feed_axis_sim.basics.timebase import period_ns


class TcpDeviationMonitor(SuiteNode):
    def __init__(self) -> None:
        super().__init__("tcp_deviation_monitor")
        self.stage = self.machine.monitor_stage()
        self.d_sp = self.rates.divider(self.rates.setpoint_hz)
        self.d_mon = self.rates.divider(self.rates.monitor_hz)
        qos = stream_qos(self.mode)
        self.pub = self.create_publisher(TcpDeviation, "tcp_deviation", qos)
        subs = [self.stream_subscription(self.setpoint_msg, "setpoint", self.on_setpoint, qos),
                self.stream_subscription(PlantState, "state", self.on_state, qos)]
        self.join = SetpointJoin(self.d_sp, self.mode == "lockstep", self.deviation, handle_in_realtime=True,
                                 setpoint_period_ns=period_ns(self.rates.setpoint_hz), clock=self.loop_time_ns)
        self.check = InputCheck(self.machine)
        lockstep = self.mode == "lockstep"
        self.seq_state = SequenceCheck(next_only=lockstep, resync_s=None if lockstep else STALE_S)
        self.seq_setpoint = None if lockstep else SequenceCheck(resync_s=STALE_S)   # lockstep: the join
        self.breaches = 0
        self.last: DeviationSample | None = None
        self.fe_peak = FollowingErrorPeak()
        self.loop = LoopTimer(period_ns(self.rates.monitor_hz), self.loop_time_ns)     # realtime: per state handled
        # tcp_nominal and tcp_actual on tf where tf2_msgs is importable (nodes/scene.py)
        self.tcp_frames = TcpFramePublisher(self)
        self.follow_run_status()
        self.enable_runtime_parameters("monitor", MonitorParams, self.stage.set_params)
        self.announce_ready_when([(self.pub, "tcp_deviation")], subs)
        self.watch_lockstep_progress("state from plant_integrator")

    def on_setpoint(self, msg: Any) -> None:
        sp = self.accept("setpoint", msg, self.setpoint_record, self.check.setpoint, self.seq_setpoint,
                         1.0 / self.rates.setpoint_hz)
        if sp is None:
            return
        self.join.add_setpoint(sp)

    def on_state(self, msg: PlantState) -> None:
        st = self.accept("state", msg, StateSample, self.check.state, self.seq_state, self.rates.control_period)
        if st is None:
            return
        self.progressed()
        if st.seq % self.d_mon == 0:
            self.join.add_state(st)

    def deviation(self, sp: Any, st: StateSample) -> None:
        if self.mode == "realtime":
            self.loop.tick()
        dev = self.stage.update(sp, st, st.seq // self.d_mon)
        self.fe_peak.feed(sp, st)
        self.publish_stream(self.pub, "tcp_deviation", self.to_msg(dev, TcpDeviation))
        self.tcp_frames.publish(dev)
        self.last = dev
        if dev.breach:
            self.breaches += 1
            self.warn_once("tunnel", f"TCP deviation outside the tolerance tunnel of "
                           f"{dev.tolerance * 1e6:.1f} um (contour monitoring)")

    def diagnostic_values(self) -> dict[str, Any]:
        """The tolerance tunnel: breaches so far, peak |deviation| per direction [um]."""
        vals = super().diagnostic_values()
        vals["tolerance_breaches"] = self.breaches
        if self.last is not None:
            vals.update({f"peak_{a}_um": f"{p * 1e6:.3f}" for a, p in zip("xyz", self.last.peak)})
            vals["tolerance_um"] = f"{self.last.tolerance * 1e6:.3f}"
        return vals

    def node_report(self) -> dict[str, Any]:
        """Adds the run's peaks (what the summary shows when nothing was recorded)."""
        out = super().node_report()
        out["metrics"] = {"following_error_peak_m": self.fe_peak.result(), "tolerance_breaches": self.breaches,
                          "tcp_deviation_peak_m": list(self.last.peak) if self.last is not None else []}
        return out

    def work_complete(self) -> bool:
        return self.join.n_done >= -(-self.n_ticks // self.d_mon)

    def on_run_end(self) -> None:
        self.pub.wait_for_all_acked(Duration(seconds=FLUSH_S))
        self.finish(0)


def main(args: list[str] | None = None) -> int:
    return run_node(TcpDeviationMonitor, args)


if __name__ == "__main__":
    raise SystemExit(main())
