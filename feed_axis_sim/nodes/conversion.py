"""Record <-> ROS message, bit-exact: the one converter between the core's records
(:mod:`feed_axis_sim.sim.records`) and the generated messages of the same field names."""
from __future__ import annotations

import array
import dataclasses
import functools
from typing import Any

import numpy as np

__all__ = ["stamp_of", "msg_to_record", "record_to_msg"]


def stamp_of(msg: Any) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@functools.cache
def _field_plan(rec_cls: type) -> tuple[tuple[str, bool], ...]:
    """(name, declared as np.ndarray) of each field of a record class but ``stamp_ns``: the
    conversions run for every message on the critical path, dataclasses.fields() each time
    cost a quarter of them."""
    return tuple((f.name, f.type is np.ndarray or f.type == "np.ndarray")
                 for f in dataclasses.fields(rec_cls) if f.name != "stamp_ns")


def msg_to_record(msg: Any, rec_cls: type) -> Any:
    """The record of a received message (inverse of :func:`record_to_msg`, bit-exact floats)."""
    kw: dict[str, Any] = {"stamp_ns": stamp_of(msg)}
    for name, as_ndarray in _field_plan(rec_cls):
        v = getattr(msg, name)
        if isinstance(v, array.array):
            v = np.frombuffer(v, dtype=np.float64).copy() if as_ndarray else tuple(v)
        elif isinstance(v, np.ndarray):
            v = tuple(float(e) for e in v)
        elif isinstance(v, list):
            v = tuple(v)
        kw[name] = v
    return rec_cls(**kw)


def record_to_msg(rec: Any, msg_cls: type) -> Any:
    """A ROS message from a record of :mod:`feed_axis_sim.sim.records` (same field names)."""
    msg = msg_cls()
    sec, nsec = divmod(rec.stamp_ns, 1_000_000_000)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
    for k, _ in _field_plan(type(rec)):
        v = getattr(rec, k)
        if isinstance(v, np.ndarray):
            v = array.array("d", v.tobytes()) if v.ndim else float(v)
        elif isinstance(v, tuple) and v and isinstance(v[0], float):
            cur = getattr(msg, k)
            v = np.array(v) if isinstance(cur, np.ndarray) else array.array("d", v)
        elif isinstance(v, tuple):
            v = list(v)
        setattr(msg, k, v)
    return msg
