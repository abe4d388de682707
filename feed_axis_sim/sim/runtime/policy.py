"""Realtime input policy: when a stream is stale, when a sample is from the future."""
from __future__ import annotations

__all__ = ["STALE_S", "FUTURE_S", "newest_seq"]

#: realtime: an input older than this is stale (its producer died or stalled)
STALE_S = 0.1

#: realtime: how far ahead of the run's clock a sample's stamp may be before it is refused as
#: from the future (the nodes read one monotonic clock: this covers only reading and scheduling)
FUTURE_S = 0.5


def newest_seq(now: float, origin: float, period: float) -> int:
    """The largest seq a stream of ``period`` [s] can have reached at ``now`` [s] when its
    sample k is of k periods after the plant's tick 0 at ``origin`` [s], FUTURE_S ahead."""
    return int((now - origin + FUTURE_S) / period)
