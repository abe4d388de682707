"""QoS of the suite's streams and of run_status."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["stream_qos", "status_qos"]


def stream_qos(mode: str) -> QoSProfile:
    """Lockstep: reliable and keep-all, nothing may be lost. Realtime: latest values, best
    effort (as sensor data): a stalled reader must never block its writer, and a lost sample
    shows as a gap in ``seq``."""
    if mode == "lockstep":
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


def status_qos() -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
