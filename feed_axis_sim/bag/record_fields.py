"""The field plan between the core's records (:mod:`feed_axis_sim.basics.records`) and messages.

A record's fields but ``stamp_ns`` (which goes into ``header.stamp``) are the message's
fields of the same names; each is one of four kinds, read from the record class's
annotations once per class. Both converters (the rclpy edge, :mod:`feed_axis_sim.nodes.conversion`,
and the bag writer, :func:`feed_axis_sim.bag.writer.record_to_message`) walk this plan and
differ only in the container each kind becomes.
"""
from __future__ import annotations

import dataclasses
import enum
import typing
from typing import Any, Iterator

import numpy as np

from feed_axis_sim.basics.timebase import stamp_of

__all__ = ["FieldKind", "field_plan", "record_items", "message_to_record"]


class FieldKind(enum.Enum):
    """How a record field maps onto its message field."""

    SCALAR = "scalar"       #: bool, int, float, str -> the same primitive
    FLOATS = "floats"       #: tuple of floats -> float64[] or float64[N]
    STRINGS = "strings"     #: tuple of str -> string[]
    ARRAY = "array"         #: np.ndarray -> float64[] (bit-exact)


def _kind(hint: Any) -> FieldKind:
    origin = typing.get_origin(hint) or hint
    if isinstance(origin, type) and issubclass(origin, np.ndarray):
        return FieldKind.ARRAY
    if origin is tuple:
        return FieldKind.STRINGS if str in typing.get_args(hint) else FieldKind.FLOATS
    return FieldKind.SCALAR


_PLANS: dict[type, tuple[tuple[str, FieldKind], ...]] = {}


def field_plan(rec_cls: type) -> tuple[tuple[str, FieldKind], ...]:
    """(name, kind) of each field of a record class but ``stamp_ns``, in declaration order.

    Cached per class: the conversions run for every message on the nodes' critical path.
    """
    plan = _PLANS.get(rec_cls)
    if plan is None:
        hints = typing.get_type_hints(rec_cls)          # the annotations resolved (aliases included)
        plan = _PLANS[rec_cls] = tuple((f.name, _kind(hints[f.name])) for f in dataclasses.fields(rec_cls)
                                       if f.name != "stamp_ns")
    return plan


def record_items(rec: Any) -> Iterator[tuple[str, FieldKind, Any]]:
    """(name, kind, value) of each message field of a record."""
    for name, kind in field_plan(type(rec)):
        yield name, kind, getattr(rec, name)


def message_to_record(msg: Any, rec_cls: type) -> Any:
    """The record of a message decoded by rosbags (a bag's): float64 arrays as tuples of
    floats or, where the record declares an ndarray, a float64 array; string arrays as tuples.

    Parameters
    ----------
    msg : object
        A rosbags message with a ``std_msgs/Header header`` and the record's field names.
    rec_cls : type
        A record class of :mod:`feed_axis_sim.basics.records`.
    """
    kw: dict[str, Any] = {"stamp_ns": stamp_of(msg)}
    for name, kind in field_plan(rec_cls):
        v = getattr(msg, name)
        if kind is FieldKind.ARRAY:
            v = np.array(v, dtype=np.float64)
        elif kind is FieldKind.FLOATS:
            v = tuple(float(x) for x in v)
        elif kind is FieldKind.STRINGS:
            v = tuple(str(x) for x in v)
        kw[name] = v
    return rec_cls(**kw)
