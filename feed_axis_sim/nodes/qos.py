"""QoS of the suite's streams and of run_status."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["RECORDER_DEPTH", "stream_qos", "status_qos"]


#: realtime: samples a recording reader queues while its executor is busy elsewhere (a
#: composed process serves every node from one thread)
RECORDER_DEPTH = 1000


def stream_qos(mode: str, depth: int = 10) -> QoSProfile:
    """Lockstep: reliable and keep-all, nothing may be lost. Realtime: latest values, best
    effort (as sensor data): a stalled reader must never block its writer, and a lost sample
    shows as a gap in ``seq``; ``depth`` samples queue at a reader."""
    if mode == "lockstep":
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT)


def status_qos() -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
