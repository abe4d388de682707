"""QoS of the suite's streams and of run_status, and the conversion between rclpy's profiles
and the bag's (:mod:`feed_axis_sim.bag.qos`, rosbags' ``Qos``)."""
from __future__ import annotations

from typing import Any

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy)

from feed_axis_sim.bag.qos import INFINITE, Qos, status_profile, stream_profile
from rosbags.interfaces import QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

__all__ = ["RECORDER_DEPTH", "stream_qos", "status_qos", "to_rclpy", "from_rclpy", "offered", "adapted_request"]


#: realtime: samples a recording reader queues while its executor is busy elsewhere (a
#: composed process serves every node from one thread)
RECORDER_DEPTH = 1000
_INFINITE_NS = INFINITE.sec * 1_000_000_000 + INFINITE.nsec


def stream_qos(mode: str, depth: int = 10) -> QoSProfile:
    """Lockstep: reliable and keep-all, nothing may be lost. Realtime: latest values, best
    effort (as sensor data): a stalled reader must never block its writer, and a lost sample
    shows as a gap in ``seq``; ``depth`` samples queue at a reader."""
    return to_rclpy(stream_profile("lockstep" if mode == "lockstep" else "realtime", depth))


def status_qos() -> QoSProfile:
    """run_status: reliable, transient local, keep-all."""
    return to_rclpy(status_profile())


def _ns(t: QosTime) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nsec)


def _time(d: Any) -> QosTime:
    ns = int(d.nanoseconds)
    if ns <= 0 or ns >= _INFINITE_NS:       # 0: rmw's "unspecified", i.e. its default, infinite
        return INFINITE
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def to_rclpy(q: Qos) -> QoSProfile:
    """The rclpy profile of a bag profile (an ``unknown`` policy as the system default;
    infinite durations as rclpy's default, which is infinite)."""
    def policy(enum: Any, value: Any) -> Any:
        return enum.SYSTEM_DEFAULT if value.name in ("UNKNOWN", "MANUAL_BY_NODE") else enum[value.name]

    kw: dict[str, Any] = {
        "history": policy(HistoryPolicy, q.history), "depth": int(q.depth),
        "reliability": policy(ReliabilityPolicy, q.reliability),
        "durability": policy(DurabilityPolicy, q.durability),
        "liveliness": policy(LivelinessPolicy, q.liveliness),
        "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}
    for name in ("deadline", "lifespan", "liveliness_lease_duration"):
        t = getattr(q, name)
        if t != INFINITE and _ns(t) > 0:
            kw[name] = Duration(nanoseconds=_ns(t))
    return QoSProfile(**kw)


def from_rclpy(p: QoSProfile) -> Qos:
    """The bag profile of an rclpy profile (an endpoint's, as the graph reports it)."""
    return Qos(QosHistory[p.history.name], int(p.depth), QosReliability[p.reliability.name],
               QosDurability[p.durability.name], _time(p.deadline), _time(p.lifespan),
               QosLiveliness[p.liveliness.name], _time(p.liveliness_lease_duration),
               bool(p.avoid_ros_namespace_conventions))


def offered(node: Any, topic: str) -> tuple[list[Qos], str, list[str]]:
    """(the publishers' profiles, their type hash, their types) of ``topic`` as the graph
    reports them to ``node`` (rmw does not carry the history: ``unknown``, depth 0)."""
    infos = node.get_publishers_info_by_topic(topic)
    hashes = [str(i.topic_type_hash) for i in infos if str(i.topic_type_hash).startswith("RIHS")]
    return [from_rclpy(i.qos_profile) for i in infos], (hashes[0] if hashes else ""), [i.topic_type for i in infos]


def adapted_request(profiles: list[Qos], depth: int = RECORDER_DEPTH) -> QoSProfile:
    """A recording subscription that matches every offer (rosbag2's
    ``adapt_request_to_offers``): reliable when every publisher is, transient local when
    every publisher is, else best effort / volatile; keep-last ``depth``."""
    reliable = bool(profiles) and all(p.reliability == QosReliability.RELIABLE for p in profiles)
    latched = bool(profiles) and all(p.durability == QosDurability.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
