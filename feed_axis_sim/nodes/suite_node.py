"""SuiteNode: the base of the suite's nodes (parameters, status, diagnostics, the start-up
handshake, the end of a run).

Nodes are thin: they build their stage from the machine with the same parameter file as the
batch path, convert messages to records at the edge and back, and leave every number to the
core; what a node decides about time, order and silence is in :mod:`feed_axis_sim.sim.runtime`.
"""
from __future__ import annotations

import dataclasses
import gc
import json
import math
import os
import time
from typing import Any, Callable

import feed_axis_sim.msg as fam
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.task import Future

from feed_axis_sim import exit_codes
from feed_axis_sim.bag.selection import records_at_start
from feed_axis_sim.graph import CONSUMERS, PRODUCERS, RECORDER, awaits_publisher, run_peers
from feed_axis_sim.nodes import stop
from feed_axis_sim.nodes.conversion import msg_to_record, record_to_msg
from feed_axis_sim.nodes.parameters import SuiteParameters
from feed_axis_sim.nodes.qos import status_qos
from feed_axis_sim.nodes.scheduling import REALTIME_CRITICAL, scheduling, set_realtime_priority
from feed_axis_sim.params import RunConfig, parse_run_config, unflatten
from feed_axis_sim.sim.inputs import SequenceCheck
from feed_axis_sim.sim.machine import Machine
from feed_axis_sim.sim.machines import build_machine
from feed_axis_sim.basics.records import StatusSample
from feed_axis_sim.sim.runtime.notices import Notices
from feed_axis_sim.sim.runtime.policy import newest_seq
from feed_axis_sim.sim.runtime.run_end import RunEnd
from feed_axis_sim.sim.runtime.startup import StartupReport, describe_wait, missing_of
from feed_axis_sim.sim.runtime.status import StatusSource
from feed_axis_sim.sim.runtime.watchdog import LOCKSTEP_STALL_S, ProgressWatchdog
from feed_axis_sim.basics.timebase import seconds, stamp_of

__all__ = ["FLUSH_S", "NO_END_TICKS", "SuiteNode"]

#: the tick count of a run with no end (``duration`` < 0): beyond any run (about 70 million
#: years at 1 kHz), an int, so that every count stays an integer
NO_END_TICKS = 2 ** 61

#: how long a finishing node waits for its reliable readers to acknowledge what it published
#: [s]: at once when they have; a recorder on a loaded machine lags seconds, and what is not
#: acknowledged when the process leaves is lost to it
FLUSH_S = 10.0


class SuiteNode(SuiteParameters):
    """Base of the suite's nodes: loads and validates the machine's parameters on start-up."""

    def __init__(self, name: str) -> None:
        # the overrides arrive declared; read_parameters declares them again with descriptors
        super().__init__(name, automatically_declare_parameters_from_overrides=True)
        flat, self.suite = self.read_parameters()
        self.status_file = str(self.suite["status_file"])
        self.cfg: RunConfig = parse_run_config(unflatten(flat), "ros parameters")
        self.machine: Machine = build_machine(self.cfg)
        self.mode = self.cfg.clock_mode
        self.rates = self.cfg.rates
        # a run with no end (duration < 0, realtime): ticks without a bound, until it is stopped
        self.endless = not math.isfinite(self.machine.duration)
        self.n_ticks = NO_END_TICKS if self.endless else int(round(self.machine.duration * self.rates.control_hz))
        # realtime on an external /clock (a cell simulator, a bag played with --clock): the
        # loops pace on ROS time; the node's timers follow it by themselves
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self._held: list[tuple[Callable[[Any], None], Any]] = []
        if self.mode == "lockstep":
            self.stamp_origin_ns = 0
        self.notices = Notices()
        self.status_source = StatusSource(name, self.cfg.machine, self.mode)
        self.run_end = RunEnd()
        if self.mode == "realtime" and name in REALTIME_CRITICAL and self.cfg.ros.realtime_priority:
            refused = set_realtime_priority(self.cfg.ros.realtime_priority)
            if refused:
                self.warn_once("priority", f"ros.realtime_priority {self.cfg.ros.realtime_priority}: "
                               f"SCHED_FIFO refused ({refused}); running at normal priority")
        msgtype, self.setpoint_record = self.machine.setpoint_type
        self.setpoint_msg = getattr(fam, msgtype.rsplit("/", 1)[-1])
        self.finished = False
        self.exit_code = 0
        self.finished_future: Future[int] = Future()  # done when the node finishes (run_nodes spins until then)
        self.published: dict[str, int] = {}  # stream -> samples published
        self.pub_status = self.create_publisher(fam.RunStatus, "run_status", status_qos())
        # /diagnostics (absolute, as diagnostic aggregators expect), 1 Hz, from every node
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(1.0, self.publish_diagnostics)

    @property
    def faults(self) -> list[str]:
        """The faults on /diagnostics (the last few)."""
        return self.notices.faults

    @property
    def warnings(self) -> list[str]:
        """The warnings on /diagnostics (the last few)."""
        return self.notices.warnings

    @property
    def rejections(self) -> dict[str, int]:
        """Incoming samples dropped at the edge, per topic and kind."""
        return self.notices.rejections

    def loop_time_ns(self) -> int:
        """[ns] The clock of the realtime loops: the wall clock (monotonic), or ROS time from
        the external /clock with use_sim_time."""
        if self.use_sim_time:
            return int(self.get_clock().now().nanoseconds)
        return time.perf_counter_ns()

    def clock_running(self) -> bool:
        """With use_sim_time, ROS time is 0 until the first /clock arrives: do not start before."""
        return not self.use_sim_time or self.get_clock().now().nanoseconds > 0

    def diagnostic_values(self) -> dict[str, Any]:
        """Key values this node reports on /diagnostics (override to add): what it dropped at
        its edge, and in realtime the period statistics of its loop, for the whole run and
        for the second since the last report (window_*)."""
        vals: dict[str, Any] = {"mode": self.mode, "machine": self.cfg.machine, **self.rejections}
        loop = getattr(self, "loop", None)
        if self.mode == "realtime" and loop is not None:
            vals.update({k: f"{v:.6g}" for k, v in loop.stats().items()})
            vals.update({f"window_{k}": f"{v:.6g}" for k, v in loop.window_stats().items()})
        return vals

    def publish_diagnostics(self) -> None:
        st = DiagnosticStatus()
        st.name = f"{self.get_namespace().rstrip('/')}/{self.get_name()}"
        st.hardware_id = self.cfg.machine
        if self.faults:
            st.level, st.message = DiagnosticStatus.ERROR, "; ".join(self.faults[-3:])
        elif self.warnings:
            st.level, st.message = DiagnosticStatus.WARN, "; ".join(self.warnings[-3:])
        else:
            st.level, st.message = DiagnosticStatus.OK, "running"
        st.values = [KeyValue(key=str(k), value=str(v)) for k, v in self.diagnostic_values().items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)

    def warn_once(self, key: str | None, text: str) -> None:
        """A warning on the log and on /diagnostics, logged once per key (every time for
        key None); /diagnostics keeps the last ten."""
        if self.notices.warn(key, text):
            self.get_logger().warning(text)

    def publish_stream(self, pub: Any, topic: str, msg: Any) -> None:
        """Publish a sample of one of the suite's streams, counted (the summary sets the
        recorder's counts against these)."""
        pub.publish(msg)
        self.published[topic] = self.published.get(topic, 0) + 1

    def reject(self, topic: str, reason: str) -> None:
        """An incoming sample dropped at the edge (:mod:`feed_axis_sim.sim.inputs`): counted
        per topic and kind, warned (logged once per kind) and on /diagnostics."""
        key, text = self.notices.reject(topic, reason)
        self.warn_once(key, text)

    def recorder_present(self) -> bool:
        """Is a recorder node in this machine's namespace (discovered on the graph)?"""
        return (RECORDER, self.get_namespace()) in self.get_node_names_and_namespaces()

    def run_peers(self) -> tuple[str, ...]:
        """The nodes this run's start waits for (:func:`~feed_axis_sim.graph.run_peers`)."""
        return run_peers(str(self.suite["wait_for"]), bool(self.suite["record"]) or self.recorder_present())

    def expected_subscribers(self, topic: str) -> int:
        """Subscribers a writer of ``topic`` waits for: the graph's consumers, and the recorder
        when one is on the graph and records the topic."""
        recorded = records_at_start(self.cfg.recording, topic, self.get_namespace()) and \
            (self.suite["record"] or self.recorder_present())
        return len(CONSUMERS.get(topic, ())) + recorded

    def announce_ready_when(self, pubs: list[tuple[Any, str]], subs: list[Any]) -> None:
        """Start-up handshake: publish "ready" (STARTING) once every publisher (with its topic)
        sees the subscribers the graph gives it and every subscription that
        :func:`~feed_axis_sim.graph.awaits_publisher` sees a publisher. Both sides must have
        matched: a reader drops samples of a writer it has not discovered yet. Meanwhile the
        node logs every REPORT_EVERY_S what has arrived and what it still waits for, naming
        only the nodes missing from the graph (:meth:`start_wait`); its executable said at
        once which peers it waits for (:func:`feed_axis_sim.nodes.entry.announce_start`).
        Waiting longer than ``startup_timeout``
        from the process's start stops the node (exit 1), naming what it waits for."""
        peers = self.run_peers()
        self._ready_spec = (pubs, [s for s in subs
                                   if awaits_publisher(s.topic_name.rsplit("/", 1)[-1], self.mode, peers)])
        self._startup = ProgressWatchdog(float(self.suite["startup_timeout"]), since_ns=stop.STARTED_NS)
        self._wait_report = StartupReport()
        self._ready_timer = self.create_timer(0.005, self._check_ready)

    _ready_done = False

    def unmatched(self) -> bool:
        """Does the start-up handshake still wait for a match (cheap: the match counts only)?"""
        pubs, subs = self._ready_spec
        return (any(p.get_subscription_count() < self.expected_subscribers(topic) for p, topic in pubs)
                or any(s.get_publisher_count() < 1 for s in subs))

    def _graph_nodes(self, infos: Any) -> list[str]:
        ns = self.get_namespace()
        return [i.node_name for i in infos if i.node_namespace == ns]

    def start_wait(self) -> tuple[list[str], list[str]]:
        """(what the handshake waits for, the peers that have arrived): a node missing from the
        graph is named with its roles ("axis_controller (publisher of 'command')"); a peer that
        is on the graph but not matched yet is "the match of '<topic>' with <node>"; the other
        peers have arrived."""
        pubs, subs = self._ready_spec
        roles: dict[str, list[str]] = {}
        matching: list[str] = []
        expected: list[str] = []
        for p, topic in pubs:
            want = list(CONSUMERS.get(topic, ()))
            if self.expected_subscribers(topic) > len(want):
                want.append(RECORDER)
            expected += want
            if p.get_subscription_count() >= self.expected_subscribers(topic):
                continue
            absent = missing_of(want, self._graph_nodes(self.get_subscriptions_info_by_topic(p.topic_name)))
            for n in absent:
                roles.setdefault(n, []).append(f"subscriber of '{topic}'")
            if not absent:
                matching.append(f"the match of '{topic}' with {', '.join(want)}")
        for s in subs:
            topic = s.topic_name.rsplit("/", 1)[-1]
            producer = PRODUCERS.get(topic, "?")
            expected.append(producer)
            if s.get_publisher_count() >= 1:
                continue
            if producer in self._graph_nodes(self.get_publishers_info_by_topic(s.topic_name)):
                matching.append(f"the match of '{topic}' with {producer}")
            else:
                roles.setdefault(producer, []).append(f"publisher of '{topic}'")
        missing = [f"{n} ({', '.join(r)})" for n, r in roles.items()] + matching
        waiting = set(roles) | {m.rsplit(" with ", 1)[-1] for m in matching}
        arrived = list(dict.fromkeys(n for n in expected if n not in waiting and n != self.get_name()))
        return missing, arrived

    def log_wait(self, missing: list[str], arrived: list[str]) -> None:
        """One line of the start-up wait on the log (INFO): what is missing, what has arrived."""
        if missing:
            self.get_logger().info(describe_wait(missing, arrived, self._startup.silent_for(),
                                                 self._startup.timeout))

    def _check_ready(self) -> None:
        if self._ready_done:
            return
        if self.unmatched():
            expired = self._startup.expired()
            if expired or self._wait_report.due():
                missing, arrived = self.start_wait()
                if expired:
                    self._ready_timer.cancel()
                    self.give_up(f"the run did not start within {self._startup.timeout:g} s of the process's "
                                 "start: waiting for " + "; ".join(missing))
                elif missing:
                    self.log_wait(missing, arrived)
            return
        self._ready_done = True
        self._ready_timer.cancel()
        # What start-up allocated (numpy, scipy, numba, rclpy: a few 1e5 objects) moves to
        # the permanent generation: a full collection in a loop no longer traverses it.
        gc.freeze()
        # Also warms rclpy's logging: its first call looks the caller up with
        # inspect.getmodule over every loaded module (~0.1 s with scipy and numba loaded),
        # which must not happen inside a realtime loop.
        self.get_logger().info(f"ready: {self.cfg.machine}, {self.mode}")
        self.publish_status(StatusSample.STARTING, "ready")
        self.on_ready()

    def on_ready(self) -> None:
        """Called once this node's own topics are matched. The run starts with the plant's
        RUNNING: a node that does not hear it within the start-up timeout stops; meanwhile
        it says every REPORT_EVERY_S that it waits for it."""
        self._startup.feed()
        self._wait_report.restart()
        self._start_timer = self.create_timer(1.0, self._check_started)

    def _check_started(self) -> None:
        if self._cpu0 is not None:
            self._start_timer.cancel()
            return
        plant = "plant_integrator"
        what = (f"{plant} (not on the graph)" if (plant, self.get_namespace()) not in
                self.get_node_names_and_namespaces() else f"the run's start (RUNNING from {plant})")
        if self._startup.expired():
            self._start_timer.cancel()
            self.give_up(f"ready, but the run did not start within {self._startup.timeout:g} s: waiting for {what}")
        elif self._wait_report.due():
            self.log_wait([what], [])

    def give_up(self, text: str) -> None:
        """A bounded wait ran out: say what for, stop with exit code 1."""
        self.get_logger().error(text)
        self.notices.fault(text)
        self.publish_status(StatusSample.FAULT, text)
        self.finish(exit_codes.FAILED)

    def watch_lockstep_progress(self, what: str) -> None:
        """Lockstep: once the run has started, stop (exit 1) when ``what`` (the input this
        node waits for, with its producer) has not come for LOCKSTEP_STALL_S; call
        :meth:`progressed` on every input that moves the run on."""
        if self.mode != "lockstep":
            return
        self._progress = ProgressWatchdog(LOCKSTEP_STALL_S)
        self._progress_what = what
        self.create_timer(1.0, self._check_progress)

    _progress: ProgressWatchdog | None = None

    def progressed(self) -> None:
        if self._progress is not None:
            self._progress.feed()

    def _check_progress(self) -> None:
        if self.finished or self._cpu0 is None or self.run_end.announced or self._progress is None:
            if self._cpu0 is None and self._progress is not None:
                self._progress.feed()       # not started yet: the start-up timeout watches
            return
        if self._progress.expired():
            self.give_up(f"lockstep stalled: no {self._progress_what} for {self._progress.silent_for():.0f} s")

    def publish_status(self, state: int, message: str = "") -> None:
        rec = self.status(state, message=message)
        if self.mode == "realtime":         # an event of this node, at its ROS time
            rec = dataclasses.replace(rec, stamp_ns=self.ros_now_ns())
        self.pub_status.publish(record_to_msg(rec, fam.RunStatus))

    def ros_now_ns(self) -> int:
        """[ns] The node clock's time: the wall clock, or /clock with use_sim_time."""
        return int(self.get_clock().now().nanoseconds)

    #: [ns] the ROS time of the run's tick 0, every stream's stamp origin: 0 in lockstep
    #: (simulated time from 0); realtime: the plant's clock reading at tick 0, carried by the
    #: header stamp of its RUNNING status (None until then)
    stamp_origin_ns: int | None = None

    def to_msg(self, rec: Any, msg_cls: type) -> Any:
        """The message of a stream record, stamped on the run's timebase: ``stamp_origin_ns``
        + the record's stamp (seq x period), so that in realtime every stamp is ROS time and
        the samples of one tick carry one stamp across streams."""
        return record_to_msg(rec, msg_cls, self.stamp_origin_ns or 0)

    #: realtime: stream samples held until the run's tick 0 is known, at most this many
    HOLD_MAX = 64

    def stream_subscription(self, msg_type: Any, topic: str, callback: Callable[[Any], None], qos: Any) -> Any:
        """A subscription to one of the suite's streams. Realtime: a sample that arrives before
        the plant's RUNNING (topics are not ordered against each other) is held, up to
        HOLD_MAX, and handed to ``callback`` once the stamp origin is known."""
        def on_message(msg: Any) -> None:
            if self.stamp_origin_ns is None:
                if len(self._held) < self.HOLD_MAX:
                    self._held.append((callback, msg))
                return
            callback(msg)
        return self.create_subscription(msg_type, topic, on_message, qos)

    def set_stamp_origin(self, origin_ns: int) -> None:
        """The run's tick 0 on ROS time is known: the samples held meanwhile are handled."""
        if self.stamp_origin_ns is not None:
            return
        self.stamp_origin_ns = int(origin_ns)
        held, self._held = self._held, []
        for callback, msg in held:
            callback(msg)

    def status(self, state: int, sim_time: float = 0.0, wall: float = 0.0, cycles: int = 0,
               message: str = "", origin: float = 0.0) -> StatusSample:
        return self.status_source.sample(state, sim_time, wall, cycles, message, origin)

    def follow_run_status(self) -> None:
        """Finish when the plant integrator reports DONE or FAULT (lockstep and realtime)."""
        self._sub_status = self.create_subscription(fam.RunStatus, "run_status", self._on_status,
                                                    status_qos())

    #: realtime: the plant's tick 0 on the loop clock, once known
    run_origin: float | None = None

    def in_sequence(self, check: SequenceCheck | None, seq: int, period: float) -> str:
        """"" when ``check`` (None: none) takes ``seq`` of a stream of ``period`` [s] now, else
        why not. Realtime: not beyond the largest seq the stream can have reached (its sample
        k is of k periods after the plant's tick 0), FUTURE_S ahead, once that origin is known."""
        if check is None:
            return ""
        now = seconds(self.loop_time_ns())
        newest = (None if self.mode != "realtime" or self.run_origin is None
                  else newest_seq(now, self.run_origin, period))
        return check.accept(seq, now, newest)

    def accept(self, topic: str, msg: Any, record_cls: type, check: Callable[[Any], str],
               seq_check: SequenceCheck | None, period: float) -> Any | None:
        """The record of an incoming ``msg`` of ``topic`` if the edge takes it: ``check`` (the
        values, :class:`~feed_axis_sim.sim.inputs.InputCheck`) and :meth:`in_sequence` (``seq_check``,
        a stream of ``period`` [s]); else None, rejected (counted, warned)."""
        rec = msg_to_record(msg, record_cls, self.stamp_origin_ns or 0)
        reason = check(rec) or self.in_sequence(seq_check, rec.seq, period)
        if reason:
            self.reject(topic, reason)
            return None
        return rec

    def _on_status(self, msg: Any) -> None:
        if (msg.node == "plant_integrator" and msg.state == StatusSample.FAULT and self._cpu0 is None
                and not self.finished and self.get_name() != "plant_integrator"):
            # the plant gave up before tick 0: this run never started, nothing here succeeded
            return self.give_up(f"the run did not start: plant_integrator: {msg.message}")
        if msg.node == "plant_integrator" and msg.state == StatusSample.RUNNING:
            if msg.origin_s > 0.0 and self.run_origin is None:
                self.run_origin = msg.origin_s
                self.set_stamp_origin(stamp_of(msg))      # realtime: tick 0 on ROS time
            self.mark_run_start()
        self.on_status(msg)
        if msg.node == "plant_integrator" and msg.state in (StatusSample.DONE, StatusSample.FAULT):
            if self.run_end.done():
                self._end_timer = self.create_timer(0.01, self._check_end)

    @property
    def _run_end(self) -> float | None:
        """[s] The plant's DONE on the monotonic clock (None before): the recorder's wait for
        its last messages counts from it."""
        return None if self.run_end.done_ns is None else float(seconds(self.run_end.done_ns))

    def on_status(self, msg: Any) -> None:
        """Every run_status message, before the end-of-run handling."""

    def work_complete(self) -> bool:
        """Lockstep: has this node handled every tick of the run? (DONE can overtake the
        last stream message: topics are not ordered against each other.)"""
        return True

    def _check_end(self) -> None:
        if self.finished:
            return
        if self.run_end.over(self.mode == "realtime", self.work_complete()):
            self.on_run_end()

    def on_run_end(self) -> None:
        """The run is over: flush what we published and finish."""
        self.finish(0)

    _cpu0: float | None = None
    _wall0: float | None = None

    @property
    def run_started(self) -> bool:
        """Whether the run reached tick 0 (the plant's RUNNING heard, or, the plant, sent)."""
        return self._cpu0 is not None

    def mark_run_start(self) -> None:
        if self._cpu0 is None:
            self._cpu0, self._wall0 = time.process_time(), time.perf_counter()

    def node_report(self) -> dict[str, Any]:
        """What this node measured, for the launcher's summary (override to add): CPU time
        during the run (start-up excluded) and its share of the run's wall time, the samples
        published per stream, its process."""
        out: dict[str, Any] = {"cpu_s": time.process_time(), "exit_code": self.exit_code,
                               "published": dict(self.published), "pid": os.getpid()}
        if self._cpu0 is not None and self._wall0 is not None:
            run_cpu, run_wall = time.process_time() - self._cpu0, time.perf_counter() - self._wall0
            out.update(cpu_run_s=run_cpu, cpu_share=run_cpu / run_wall if run_wall > 0 else 0.0)
        loop = getattr(self, "loop", None)
        if loop is not None and loop.cycles:
            out["loop"] = loop.stats()
        out["scheduling"] = scheduling()
        return out

    def on_stop_request(self) -> bool:
        """SIGINT or SIGTERM (the first): True when this node ends the run in order now and
        :func:`~feed_axis_sim.nodes.run.run_nodes` should let it finish (bounded); False: it
        stops at once (the default)."""
        return False

    def close_outputs(self) -> None:
        """Close what the node wrote (the recorder: its bag); :func:`run_node` calls it before
        the DDS teardown, which may hang."""

    def finish(self, code: int = 0) -> None:
        self.finished = True
        self.exit_code = code
        if not self.finished_future.done():
            self.finished_future.set_result(code)
        if self.status_file:       # the launcher collects <status_file>.<node>.json
            try:
                with open(f"{self.status_file}.{self.get_name()}.json", "w") as f:
                    json.dump(self.node_report(), f)
            except OSError as err:
                self.get_logger().warning(f"cannot write the node report: {err}")
