"""recorder: writes every topic of the run to ``<record_dir>/<run_name>/`` (rosbag2 layout, MCAP).

Subscriptions take the CDR bytes as they arrive (``raw=True``) and the bag stores them
unchanged; the log time of a message is its header stamp (simulated time in lockstep), read
in the byte order its encapsulation header names (:mod:`feed_axis_sim.bag.cdr`); a payload
in another representation than CDR_LE / CDR_BE is logged once per topic and not recorded.
The run's parameters, machine, clock mode, rates, version and command line go into the
bag's metadata. In lockstep the recorder ends once the plant reports DONE and every stream
holds duration x rate messages; in realtime shortly after DONE. A bag that exists already
is refused at start-up with one line and exit code 3; without ``run_name`` the bag gets a
fresh name.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import feed_axis_sim.msg as fam

from feed_axis_sim import exit_codes
from feed_axis_sim.bag.cdr import CdrError, header_stamp_ns
from feed_axis_sim.bag.errors import BagError
from feed_axis_sim.bag.writer import BagWriter, check_record_dir, run_info
from feed_axis_sim.nodes.run import run_node
from feed_axis_sim.nodes.suite_node import SuiteNode
from feed_axis_sim.nodes.qos import RECORDER_DEPTH, status_qos, stream_qos
from feed_axis_sim.params import to_plain
from feed_axis_sim.sim.machines import topic_types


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
    def __init__(self) -> None:
        super().__init__("recorder")
        record_dir = str(self.suite["record_dir"]) or "bags"
        self.path = bag_path(record_dir, str(self.suite["run_name"]), self.cfg.machine)
        ns = self.get_namespace().rstrip("/")
        topics = {t: f"{ns}/{t}" for t in self.cfg.recording.topics}
        info = run_info(self.cfg.machine, self.mode, self.cfg.sections, to_plain(self.rates),
                        sys.argv, self.cfg.source)
        types = topic_types(self.machine)
        self.bag: BagWriter | None = None
        self.expected: dict[str, int] = {}
        self.refused: dict[str, int] = {}     # per topic: payloads in an encapsulation not read
        try:
            check_record_dir(record_dir)
            # refuses a bag that exists already before it creates anything
            self.bag = BagWriter(self.path, {topics[t]: types[t][0] for t in topics}, info,
                                 compression=self.cfg.recording.compression,
                                 flush_after=topics.get("command"))
        except BagError as err:
            # one line and the bag code; run_node sees the node finished and ends it
            self.get_logger().error(str(err))
            self.finish(exit_codes.BAG)
            return
        d = {"setpoint": self.rates.divider(self.rates.setpoint_hz),
             "tcp_deviation": self.rates.divider(self.rates.monitor_hz)}
        # duration x rate per stream; run_status is not a stream
        self.expected = {} if self.endless else {topics[t]: -(-self.n_ticks // d.get(t, 1))
                                                 for t in topics if t != "run_status"}
        self._last_total, self._last_progress = -1, 0.0
        self.subs = []
        for t, name in topics.items():
            msg_cls = getattr(fam, types[t][0].rsplit("/", 1)[-1])
            qos = status_qos() if t == "run_status" else stream_qos(self.mode, RECORDER_DEPTH)
            self.subs.append(self.create_subscription(
                msg_cls, t, lambda data, name=name: self.on_message(name, data), qos, raw=True))
        self.follow_run_status()
        self.announce_ready_when([], self.subs)
        self.watch_lockstep_progress("message on the suite's topics")
        self.create_timer(0.02, self.check_end)

    def on_message(self, topic: str, data: bytes) -> None:
        self.progressed()
        if self.bag is None or self.bag.closed:       # late samples after the end
            return
        try:
            stamp = header_stamp_ns(data, topic)
        except CdrError as err:
            # stored without a readable stamp it would misplace the message in time: refused, counted
            if topic not in self.refused:
                self.get_logger().error(f"{err}; such messages are not recorded")
            self.refused[topic] = self.refused.get(topic, 0) + 1
            return
        self.bag.write_cdr(topic, stamp, data)

    def check_end(self) -> None:
        bag = self.bag
        if self._run_end is None or self.finished or bag is None:
            return
        complete = all(bag.counts[t] >= n for t, n in self.expected.items())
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
            bag.close()
            if self.mode == "lockstep" and not complete:
                missing = {t: n - bag.counts[t] for t, n in self.expected.items() if bag.counts[t] < n}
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
        return out

    def close_outputs(self) -> None:
        if self.bag is not None:      # None: refused at start-up, nothing was written
            self.bag.close()          # SIGINT or an error: what was written stays readable

    def destroy_node(self) -> None:
        self.close_outputs()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(Recorder, args)


if __name__ == "__main__":
    raise SystemExit(main())
