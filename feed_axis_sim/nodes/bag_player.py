"""bag_player: publishes the topics of a recorded bag back onto the graph.

Parameters (node-level): ``bag`` (the bag's folder), ``topics`` (names to play; default
all), ``rate`` (playback speed factor, default 1), ``clock`` (also publish /clock from the
recorded time), ``wait`` (seconds to wait for every played topic to have a subscriber
before the first message, default 2), ``linger`` (seconds the publishers stay after the
last message, so late-joining transient-local readers still receive what they keep,
default 0). Messages go out as the recorded CDR bytes in log-time order
(:func:`feed_axis_sim.bag.reader.iter_raw`, the reader every tool reads bags with: a split bag
as one, a bag whose recorder was killed up to its last complete chunk), at their recorded
time offsets divided by ``rate`` (wall clock). Each topic is published with the QoS its publishers offered
when it was recorded (:func:`feed_axis_sim.bag.qos.playback_profile`: reliability,
durability, deadline and liveliness as recorded; so run_status is replayed transient local);
a topic recorded without profiles, or with offers that disagree, goes out reliable and
keep-all.
"""
from __future__ import annotations

import sys
import time
from typing import Any

import rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from feed_axis_sim import exit_codes
from feed_axis_sim.bag.errors import BagError
from feed_axis_sim.params import ParameterError
from feed_axis_sim.bag.cdr import little_endian
from feed_axis_sim.bag.qos import playback_profile
from feed_axis_sim.bag.reader import iter_raw, survey
from feed_axis_sim.nodes.interfaces import message_class
from feed_axis_sim.nodes.qos import stream_qos, to_rclpy
from feed_axis_sim.basics.timebase import seconds, split_ns

__all__ = ["BagPlayer", "message_class", "playback_qos", "main"]


def playback_qos(profiles: list[Any]) -> Any:
    """The rclpy profile a topic recorded with ``profiles`` is replayed with."""
    p = playback_profile(profiles)
    return to_rclpy(p) if p is not None else stream_qos("lockstep")


def _importable(msgtype: str) -> bool:
    try:
        message_class(msgtype)
    except (ImportError, AttributeError, ValueError):
        return False
    return True


class BagPlayer(Node):
    def __init__(self) -> None:
        super().__init__("bag_player")
        self.bag: str = str(self.declare_parameter("bag", "").value)
        declared: list[Any] = list(self.declare_parameter("topics", [""]).value)
        topics = [str(t) for t in declared]
        self.rate = float(self.declare_parameter("rate", 1.0).value)
        self.with_clock = bool(self.declare_parameter("clock", False).value)
        self.wait = float(self.declare_parameter("wait", 2.0).value)
        self.linger = float(self.declare_parameter("linger", 0.0).value)
        if not self.bag:
            raise ParameterError("bag", "bag_player needs the bag's folder")
        if self.rate <= 0:
            raise ParameterError("rate", f"must be > 0, got {self.rate}")
        if self.wait < 0 or self.linger < 0:
            raise ParameterError("wait" if self.wait < 0 else "linger", f"must be >= 0 s, got {min(self.wait, self.linger)}")
        self.survey = survey(self.bag)
        if not self.survey.complete:
            self.get_logger().warning(f"bag '{self.bag}' ends early ({self.survey.error or 'no footer'}): "
                                      "playing what its complete chunks hold")
        types = self.survey.topics
        named = [x for x in topics if x]
        self.topics: list[str] = [t for t in types if not named or t in topics]
        if not named:
            # every topic by default, but those whose message package is not installed here
            # (tf2_msgs of a bag's tf: :mod:`feed_axis_sim.bag.scene`), named once
            missing = [t for t in self.topics if not _importable(types[t])]
            if missing:
                self.get_logger().warning("not played (message package not installed): " + ", ".join(
                    f"{t} ({types[t]})" for t in missing))
            self.topics = [t for t in self.topics if t not in missing]
        recorded = self.survey.qos()
        self.qos = {t: playback_qos(recorded.get(t, [])) for t in self.topics}
        self.pubs: dict[str, Any] = {t: self.create_publisher(message_class(types[t]), t, self.qos[t])
                                     for t in self.topics}
        self.clock_pub = self.create_publisher(Clock, "/clock", 10) if self.with_clock else None
        self.finished = False
        self.count = 0

    def wait_for_subscribers(self) -> None:
        """Wait up to ``wait`` s until every played topic is matched, so its first messages reach a reader."""
        deadline = time.monotonic() + self.wait
        while not all(p.get_subscription_count() for p in self.pubs.values()):
            if time.monotonic() >= deadline:
                unmatched = [t for t, p in self.pubs.items() if not p.get_subscription_count()]
                self.get_logger().warning(f"no subscriber after {self.wait:g} s on {', '.join(unmatched)}; playing anyway")
                return
            rclpy.spin_once(self, timeout_sec=0.05)
        time.sleep(0.2)  # let the readers' side of the match complete too

    def play(self) -> int:
        t0_bag = None
        t0_wall = time.monotonic()
        for topic, _, t, raw in iter_raw(self.bag, self.topics, self.survey):
            if t0_bag is None:
                t0_bag = t
            due = t0_wall + seconds(t - t0_bag) / self.rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            little_endian(raw, topic)       # a payload subscribers cannot decode ends the replay, named
            if self.clock_pub is not None:
                c = Clock()
                c.clock.sec, c.clock.nanosec = split_ns(t)
                self.clock_pub.publish(c)
            self.pubs[topic].publish(raw)
            self.count += 1
        return self.count


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    try:
        node = BagPlayer()
        node.wait_for_subscribers()
        n = node.play()
        node.get_logger().info(f"played {n} messages from {node.bag}")
        for p in node.pubs.values():
            p.wait_for_all_acked(rclpy.duration.Duration(seconds=2.0))
        end = time.monotonic() + node.linger
        while time.monotonic() < end:       # transient local: late readers get the kept samples
            rclpy.spin_once(node, timeout_sec=min(0.1, max(0.0, end - time.monotonic())))
        node.destroy_node()
        return 0
    except (ParameterError, BagError) as err:      # the exit-code table: a refused parameter, a bag problem
        print(f"[bag_player] error: {err}", file=sys.stderr)
        return exit_codes.PARAMETER if isinstance(err, ParameterError) else exit_codes.BAG
    except KeyboardInterrupt:
        return 0
    finally:
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
