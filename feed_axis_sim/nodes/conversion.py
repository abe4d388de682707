"""Record <-> ROS message, bit-exact: the rclpy side of the field plan shared with the bag
writer (:mod:`feed_axis_sim.bag.record_fields`), between the core's records
(:mod:`feed_axis_sim.basics.records`) and the generated messages of the same field names."""
from __future__ import annotations

import array
from typing import Any

import numpy as np

from feed_axis_sim.bag.record_fields import FieldKind, field_plan, record_items
from feed_axis_sim.basics.timebase import split_ns, stamp_of

__all__ = ["stamp_of", "msg_to_record", "record_to_msg"]


def msg_to_record(msg: Any, rec_cls: type, origin_ns: int = 0) -> Any:
    """The record of a received message (inverse of :func:`record_to_msg`, bit-exact floats);
    its ``stamp_ns`` relative to ``origin_ns`` (the run's tick 0 on ROS time in realtime)."""
    kw: dict[str, Any] = {"stamp_ns": stamp_of(msg) - origin_ns}
    for name, kind in field_plan(rec_cls):
        v = getattr(msg, name)
        if isinstance(v, array.array):         # float64[]
            v = np.frombuffer(v, dtype=np.float64).copy() if kind is FieldKind.ARRAY else tuple(v)
        elif isinstance(v, np.ndarray):        # float64[N]
            v = tuple(float(e) for e in v)
        elif isinstance(v, list):              # string[]
            v = tuple(v)
        kw[name] = v
    return rec_cls(**kw)


def record_to_msg(rec: Any, msg_cls: type, origin_ns: int = 0) -> Any:
    """A ROS message from a record of :mod:`feed_axis_sim.basics.records` (same field names),
    stamped ``origin_ns + rec.stamp_ns`` (the run's tick 0 on ROS time in realtime)."""
    msg = msg_cls()
    msg.header.stamp.sec, msg.header.stamp.nanosec = split_ns(origin_ns + rec.stamp_ns)
    for name, kind, v in record_items(rec):
        if kind is FieldKind.ARRAY:
            v = array.array("d", np.asarray(v, dtype=np.float64).tobytes())
        elif kind is FieldKind.FLOATS:
            # rclpy keeps float64[N] as a numpy array and float64[] as array.array
            v = np.array(v, dtype=np.float64) if isinstance(getattr(msg, name), np.ndarray) else array.array("d", v)
        elif kind is FieldKind.STRINGS:
            v = list(v)
        setattr(msg, name, v)
    return msg
