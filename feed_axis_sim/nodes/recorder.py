"""recorder: writes the run's topics to ``<record_dir>/<run_name>/`` (rosbag2 layout, MCAP).

What it records follows ``ros2 bag record`` (``recording.topics``, ``recording.regex``,
``recording.exclude_regex``; :class:`feed_axis_sim.bag.selection.TopicSelection`): the
suite's streams it names are subscribed at start (the plant waits for their readers); every
other selected topic once the graph, polled every ``recording.polling_interval``, shows a
publisher for it, with a QoS that matches every offer (rosbag2's ``adapt_request_to_offers``).
A topic's type must be installed on the package path (its ``.msg`` and Python module); one
that is not is named once (log, /diagnostics, the node report's ``skipped``) and not
recorded. Subscriptions take the CDR bytes as they arrive (``raw=True``) and the bag stores
them unchanged, each channel with its publishers' offered QoS profiles and type hash as the
graph reports them (the history of the suite's own streams as the suite declares it: DDS
does not carry it). The log time of a stream message is its header stamp (simulated time in
lockstep), read in the byte order its encapsulation header names
(:mod:`feed_axis_sim.bag.cdr`); a payload in another representation than CDR_LE / CDR_BE
is logged once per topic and not recorded. Other topics are logged at the run's time as
recorded when they arrive (the newest stream stamp), so the bag keeps one timebase; those
arriving before the first stream message wait for it. ``recording.max_bag_size`` /
``max_bag_duration`` split the bag (:class:`feed_axis_sim.bag.writer.BagWriter`).
The run's parameters, machine, clock mode, rates, version and command line go into the
bag's metadata. In lockstep the recorder ends once the plant reports DONE and every stream
holds duration x rate messages; in realtime shortly after DONE. A bag that exists already
is refused at start-up with one line and exit code 3; without ``run_name`` the bag gets a
fresh name.
"""
from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path
from typing import Any, Callable

from feed_axis_sim import exit_codes
from feed_axis_sim.bag.cdr import CdrError, header_stamp_ns
from feed_axis_sim.bag.errors import BagError
from feed_axis_sim.bag.msgdefs import UnknownType, full_text
from feed_axis_sim.bag.qos import QosHistory, derived_profile, status_profile, stream_profile
from feed_axis_sim.bag.scene import SceneWriter, scene_topics
from feed_axis_sim.description.scene import run_scene
from feed_axis_sim.bag.selection import TopicSelection, records_at_start
from feed_axis_sim.bag.writer import BagWriter, check_record_dir, run_info
from feed_axis_sim.nodes.interfaces import message_class
from feed_axis_sim.nodes.run import run_node
from feed_axis_sim.nodes.suite_node import SuiteNode
from feed_axis_sim.nodes.qos import RECORDER_DEPTH, adapted_request, offered, status_qos, stream_qos
from feed_axis_sim.params import to_plain
from feed_axis_sim.sim.machines import topic_types


#: messages of other topics held before the first stream message (then logged at its stamp)
EARLY_LIMIT = 10000


def bag_path(record_dir: str, run_name: str, machine: str) -> Path:
    """``record_dir/run_name``; without a run name a fresh one, ``<machine>_%Y%m%d_%H%M%S``
    as the launcher names runs, with ``_2``, ``_3`` ... when that bag exists already."""
    if run_name:
        return Path(record_dir) / run_name
    stem = Path(record_dir) / time.strftime(f"{machine}_%Y%m%d_%H%M%S")
    path, n = stem, 1
    while path.exists():
        n += 1
        path = stem.with_name(f"{stem.name}_{n}")
    return path


class Recorder(SuiteNode):
    """The run's recorder: the suite's streams, and any topic of the graph that
    ``recording.topics`` names or ``recording.regex`` matches (see the module's doc)."""

    def __init__(self) -> None:
        super().__init__("recorder")
        rec = self.cfg.recording
        record_dir = str(self.suite["record_dir"]) or "bags"
        self.path = bag_path(record_dir, str(self.suite["run_name"]), self.cfg.machine)
        ns = self.get_namespace().rstrip("/")
        self.selection = TopicSelection.from_params(rec, ns)
        info = run_info(self.cfg.machine, self.mode, self.cfg.sections, to_plain(self.rates),
                        sys.argv, self.cfg.source)
        types = topic_types(self.machine)
        #: the suite's streams by absolute name: (relative name, message type)
        self.streams = {f"{ns}/{t}": (t, types[t][0]) for t in types}
        self.bag: BagWriter | None = None
        self.scene: SceneWriter | None = None
        self.expected: dict[str, int] = {}
        self.refused: dict[str, int] = {}     # per topic: payloads in an encapsulation not read
        self.skipped: dict[str, str] = {}     # topic -> why it is not recorded (named once)
        self.recorded: dict[str, str] = {}    # topic -> message type, subscribed
        try:
            check_record_dir(record_dir)
            # refuses a bag that exists already before it creates anything
            self.bag = BagWriter(self.path, {}, info, compression=rec.compression,
                                 flush_after=f"{ns}/command", max_bag_size=rec.max_bag_size,
                                 max_bag_duration=rec.max_bag_duration)
        except BagError as err:
            # one line and the bag code; run_node sees the node finished and ends it
            self.get_logger().error(str(err))
            self.finish(exit_codes.BAG)
            return
        d = {"setpoint": self.rates.divider(self.rates.setpoint_hz),
             "tcp_deviation": self.rates.divider(self.rates.monitor_hz)}
        named_streams = [t for t in rec.topics if t in types and records_at_start(rec, t, ns)]
        #: called with (topic, log time [ns], CDR bytes) after each recorded message: a stream
        #: derived from the recorded ones (declared with ``bag.add_topic``) is written from here
        self.derived: list[Callable[[str, int, bytes], None]] = []
        # the scene (robot_description, tf_static, tf) computed from the recorded states and
        # deviations (feed_axis_sim/description/scene.py, bag/scene.py): a 3D view plays the bag without tf2_msgs
        frames, why = run_scene(self.cfg) if "state" in named_streams else (None, "")
        if why:
            self.get_logger().warning(why)
        if frames is not None:
            for name, msgtype in scene_topics(ns).items():
                self.bag.add_topic(name, msgtype, [derived_profile(name)])
            self.scene = SceneWriter(frames, self.bag.write_cdr, ns)
            self.derived.append(self.scene.record_cdr)
        # duration x rate per stream; run_status is not a stream
        self.expected = {} if self.endless else {f"{ns}/{t}": -(-self.n_ticks // d.get(t, 1))
                                                 for t in named_streams if t != "run_status"}
        self._last_total, self._last_progress = -1, 0.0
        self.subs: list[Any] = []
        self._pending: set[str] = set()       # streams whose channel comes with their first message
        #: the run's time as recorded: the newest stream stamp, the log time of every other
        #: topic's message (one timebase in the bag, simulated in lockstep)
        self._run_time: int | None = None
        self._early: list[tuple[str, bytes]] = []
        # the suite's named streams at once (the plant waits for their readers); their
        # channels are declared at the first message, with the offers the graph then shows
        for t in named_streams:
            name = f"{ns}/{t}"
            qos = status_qos() if t == "run_status" else stream_qos(self.mode, RECORDER_DEPTH)
            self._subscribe(name, types[t][0], qos, declare=False)
        self.follow_run_status()
        self.announce_ready_when([], self.subs)
        self.watch_lockstep_progress("message on the suite's topics")
        self.create_timer(0.02, self.check_end)
        # ros2 bag record polls the graph: topics appearing later are picked up (only while
        # a named topic is missing, or for the whole run with a regex)
        self._poll = self.create_timer(rec.polling_interval, self.discover)
        self.discover()

    def _subscribe(self, name: str, msgtype: str, qos: Any, declare: bool) -> None:
        """A raw subscription on ``name``; with ``declare`` its channel now (a discovered
        topic: its publishers are known), else at its first message."""
        msg_cls = message_class(msgtype)
        self.recorded[name] = msgtype
        if declare:
            self._declare(name)
        else:
            self._pending.add(name)
        self.subs.append(self.create_subscription(
            msg_cls, name, lambda data, name=name: self.on_message(name, data), qos, raw=True))

    def _declare(self, name: str) -> None:
        """The topic's channel, with its publishers' offered profiles and type hash.

        DDS discovery does not carry a writer's history (rmw reports ``unknown``, depth 0);
        for the suite's own streams the recorder knows it (:mod:`feed_axis_sim.bag.qos`)
        and records it where the offer is the suite's; other topics keep ``unknown``, as
        rosbag2 records them.
        """
        assert self.bag is not None
        profiles, type_hash, _ = offered(self, name)
        if name in self.streams:
            rel = self.streams[name][0]
            own = status_profile() if rel == "run_status" else stream_profile(self.mode)
            profiles = [p._replace(history=own.history, depth=own.depth)
                        if p.history == QosHistory.UNKNOWN and (p.reliability, p.durability)
                        == (own.reliability, own.durability) else p for p in profiles]
        self.bag.add_topic(name, self.recorded[name], profiles, type_hash or None)

    def skip(self, topic: str, why: str) -> None:
        """Name a topic that is not recorded, once (log and /diagnostics)."""
        if topic not in self.skipped:
            self.skipped[topic] = why
            self.warn_once(f"skip:{topic}", f"not recording '{topic}': {why}")

    def discover(self) -> None:
        """Subscribe to every selected topic the graph shows with a publisher."""
        if self.bag is None or self.bag.closed:
            return
        ns = self.get_namespace().rstrip("/")
        for name, types in self.get_topic_names_and_types():
            if name in self.recorded or name in self.skipped or not self.selection.selects(name) \
                    or name in self.bag.topics:     # a topic the recorder derives (the scene's tf)
                continue
            if name in self.streams and records_at_start(self.cfg.recording, self.streams[name][0], ns):
                continue                # subscribed at start
            profiles, _, _ = offered(self, name)
            if not profiles:
                continue                # no publisher yet (ros2 bag record waits for one too)
            if len(types) != 1:
                self.skip(name, f"it carries several types ({', '.join(types)})")
                continue
            msgtype = types[0]
            try:
                full_text(msgtype)      # the schema: the .msg and what it uses, installed
                message_class(msgtype)
            except (UnknownType, ImportError, AttributeError, ValueError) as err:
                self.skip(name, f"type {msgtype} is not installed on the package path ({err})")
                continue
            self._subscribe(name, msgtype, adapted_request(profiles), declare=True)
            self.get_logger().info(f"recording '{name}' ({msgtype})")
        if not self.selection.open_ended and all(n in self.recorded or n in self.skipped
                                                 for n in self.selection.names if self.selection.selects(n)):
            self._poll.cancel()         # every named topic found: nothing left to look for

    def on_message(self, topic: str, data: bytes) -> None:
        self.progressed()
        bag = self.bag
        if bag is None or bag.closed:       # late samples after the end
            return
        if topic in self.streams:
            try:
                stamp = header_stamp_ns(data, topic)
            except CdrError as err:
                # stored without a readable stamp it would misplace the message in time: refused, counted
                if topic not in self.refused:
                    self.get_logger().error(f"{err}; such messages are not recorded")
                self.refused[topic] = self.refused.get(topic, 0) + 1
                return
            self._run_time = max(self._run_time or stamp, stamp)
        elif self._run_time is None:
            # another topic before the first stream message: held until the run's time is known
            if len(self._early) < EARLY_LIMIT:
                self._early.append((topic, bytes(data)))
            return
        else:
            stamp = self._run_time
        if topic in self._pending:
            self._declare(topic)
            self._pending.discard(topic)
        bag.write_cdr(topic, stamp, data)
        for derive in self.derived:
            derive(topic, stamp, data)
        if self._early:
            early, self._early = self._early, []
            for t, d in early:
                self.on_message(t, d)

    def check_end(self) -> None:
        bag = self.bag
        if self._run_end is None or self.finished or bag is None:
            return
        complete = all(bag.counts.get(t, 0) >= n for t, n in self.expected.items())
        total = sum(bag.counts.values())
        now = time.monotonic()
        if total != self._last_total:        # still receiving: DDS repairs lost samples late
            self._last_total, self._last_progress = total, now
        waited = now - self._run_end
        if self.mode == "realtime" and waited < 0.3:
            return
        # lockstep: wait while messages still arrive, give up after 5 s without any
        stalled = now - max(self._last_progress, self._run_end) > 5.0
        if complete or self.mode == "realtime" or stalled or waited > 120.0:
            self.close_outputs()
            if self.mode == "lockstep" and not complete:
                missing = {t: n - bag.counts.get(t, 0) for t, n in self.expected.items()
                           if bag.counts.get(t, 0) < n}
                self.get_logger().error(f"bag {self.path} is missing messages: {missing}")
                self.finish(exit_codes.BAG)
            else:
                self.finish(0)

    def on_run_end(self) -> None:
        pass        # check_end decides, from the message counts

    def on_stop_request(self) -> bool:
        """Realtime, once the run has started: record on until the plant's DONE (it ends the
        run on the same signal) and close then, bounded by run_nodes' STOP_GRACE_S."""
        return self.mode == "realtime" and self._cpu0 is not None and not self.finished

    def node_report(self) -> dict[str, Any]:
        out = super().node_report()
        counts = self.bag.counts if self.bag is not None else {}
        out["messages"] = dict(counts)
        out["expected"] = dict(self.expected)
        out["lost"] = {t: max(0, n - counts.get(t, 0)) for t, n in self.expected.items()}
        if self.refused:
            out["refused"] = dict(self.refused)
        if self.skipped:
            out["skipped"] = dict(self.skipped)
        if self.bag is not None:
            out["files"] = [f["path"] for f in self.bag.files] or [self.bag.mcap_path.name]
        return out

    def close_outputs(self) -> None:
        if self.bag is not None and not self.bag.closed and self._early:
            # no stream message came at all: the others at the recorder's clock
            self._run_time = self.get_clock().now().nanoseconds
            early, self._early = self._early, []
            for t, d in early:
                self.on_message(t, d)
        if self.bag is not None:      # None: refused at start-up, nothing was written
            self.bag.close()          # SIGINT or an error: what was written stays readable
            if not self.run_started and self.path.exists() and not self._recorded_data():
                # the run never reached tick 0 (a node missing, refused or stopped) and nothing
                # but the handshake's statuses came: no run to keep, the name stays free
                shutil.rmtree(self.path, ignore_errors=True)
                self.get_logger().info(f"the run did not start: no bag written at {self.path}")

    def _recorded_data(self) -> bool:
        """Whether the bag holds a message other than a status or the machine's description."""
        ns = self.get_namespace().rstrip("/")
        handshake = {f"{ns}/run_status", *scene_topics(ns)}
        return any(n for t, n in self.bag.counts.items() if t not in handshake) if self.bag is not None else False

    def destroy_node(self) -> None:
        self.close_outputs()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(Recorder, args)


if __name__ == "__main__":
    raise SystemExit(main())
