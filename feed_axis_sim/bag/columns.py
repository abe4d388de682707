"""Blocks of one topic's messages read as columns, decoded in bulk where the CDR layout allows.

A block of raw payloads (:class:`RawMessage`) whose messages share one layout (same type,
length, length prefixes and byte order) is decoded with a few numpy views at the field
offsets of its first message; the offsets are trusted only where they reproduce rosbags'
decoding of that message. Anything else (big-endian payloads, a layout that varies within
the block, a type the walker does not know) is decoded message by message with rosbags,
so a block never decodes to other values than rosbags would give.
"""
from __future__ import annotations

import struct
from typing import Any, Sequence

import numpy as np

from feed_axis_sim.bag.cdr import CDR_LE, little_endian
from feed_axis_sim.basics.timebase import NS_PER_S, stamp_of

__all__ = ["CdrLayout", "ColumnBlock", "RawMessage", "BlockDecoder", "columns_of",
           "UnsupportedLayout"]

_PRIM = {"bool": ("?", 1), "int8": ("i1", 1), "uint8": ("u1", 1), "byte": ("u1", 1), "char": ("u1", 1),
         "int16": ("<i2", 2), "uint16": ("<u2", 2), "int32": ("<i4", 4), "uint32": ("<u4", 4),
         "int64": ("<i8", 8), "uint64": ("<u8", 8), "float32": ("<f4", 4), "float64": ("<f8", 8)}
_U32 = struct.Struct("<I")
#: layouts kept per decoder (one per message type and length)
MAX_LAYOUTS = 256


class UnsupportedLayout(Exception):
    """The column walker cannot lay out this message (it is decoded by rosbags instead)."""


def columns_of(msgs: Sequence[Any], name: str, width: int | None = None) -> np.ndarray:
    """Field ``name`` of objects with the message field names as floats.

    Returns
    -------
    ndarray
        (n,) of a scalar field, (n, width) of a vector field; a width that changes within
        ``msgs`` is padded with NaN to the widest (or ``width``).
    """
    vals = [getattr(m, name) for m in msgs]
    if not vals:
        return np.zeros((0,))
    if np.ndim(vals[0]) == 0:
        return np.asarray(vals, dtype=float)
    try:
        return np.asarray(vals, dtype=float).reshape(len(vals), -1)
    except ValueError:      # ragged: pad with NaN
        w = width or max(len(v) for v in vals)
        out = np.full((len(vals), w), np.nan)
        for i, v in enumerate(vals):
            out[i, :len(v)] = v[:w]
        return out


class RawMessage:
    """A message not decoded yet: its type, CDR bytes, the typestore that knows the type, its topic."""

    __slots__ = ("msgtype", "data", "ts", "topic")

    def __init__(self, msgtype: str, data: bytes, ts: Any, topic: str = "") -> None:
        self.msgtype, self.data, self.ts, self.topic = msgtype, data, ts, topic

    def decode(self) -> Any:
        """The message, decoded by rosbags (either byte order)."""
        little_endian(self.data, self.topic)          # a clear error for an unknown encapsulation
        return self.ts.deserialize_cdr(self.data, self.msgtype)


class CdrLayout:
    """Byte offsets of the primitive fields in one little-endian CDR (XCDR1) message.

    Valid for every message of the same type and length whose encapsulation and length
    prefixes (strings, sequences) hold the same bytes: :meth:`decode` checks those per block.

    Raises
    ------
    UnsupportedLayout
        Big-endian, too short, or a field type the walker does not lay out.
    """

    def __init__(self, ts: Any, msgtype: str, data: bytes) -> None:
        if data[:2] != CDR_LE:
            raise UnsupportedLayout("not CDR_LE")
        self.size = len(data)
        self.fields: dict[str, tuple[int, str, int | None]] = {}   # name -> (offset, dtype, count)
        self.prefix_bytes: list[int] = [0, 1]                     # the encapsulation's representation
        self._data = data
        self._walk(ts, msgtype, 0, "")
        self.prefix_idx = np.array(self.prefix_bytes, dtype=np.intp)
        del self._data

    def _u32(self, pos: int) -> int:
        if pos + 8 > len(self._data):
            raise UnsupportedLayout("short message")
        self.prefix_bytes.extend(range(pos + 4, pos + 8))
        return int(_U32.unpack_from(self._data, pos + 4)[0])

    def _walk(self, ts: Any, msgtype: str, pos: int, prefix: str) -> int:
        # rosbags' Nodetype: 1 BASE, 2 NAME (nested message), 3 ARRAY, 4 SEQUENCE
        for name, (nt, det) in ts.fielddefs[msgtype][1]:
            full = prefix + name
            if nt == 2:
                pos = self._walk(ts, det, pos, full + ".")
            elif nt == 1:
                tname = det[0]
                if tname == "string":
                    pos = (pos + 3) & ~3
                    pos += 4 + self._u32(pos)
                elif tname in _PRIM:
                    dt, sz = _PRIM[tname]
                    pos = (pos + sz - 1) & ~(sz - 1)
                    self.fields[full] = (pos + 4, dt, None)
                    pos += sz
                else:
                    raise UnsupportedLayout(tname)
            elif nt in (3, 4):
                (snt, sdet), n = det
                if nt == 4:
                    pos = (pos + 3) & ~3
                    n = self._u32(pos)
                    pos += 4
                if snt == 1 and sdet[0] == "string":
                    for _ in range(n):
                        pos = (pos + 3) & ~3
                        pos += 4 + self._u32(pos)
                elif snt == 1 and sdet[0] in _PRIM:
                    dt, sz = _PRIM[sdet[0]]
                    if n:
                        pos = (pos + sz - 1) & ~(sz - 1)
                    self.fields[full] = (pos + 4, dt, n)
                    pos += n * sz
                else:
                    raise UnsupportedLayout("array of messages")
            else:
                raise UnsupportedLayout(str(nt))
        return pos

    def decode(self, datas: Sequence[bytes]) -> dict[str, np.ndarray] | None:
        """Columns of a block (field name -> (n,) or (n, count) array), or None when a
        message's length, encapsulation or length prefixes differ from the layout's."""
        n = len(datas)
        if any(len(d) != self.size for d in datas):
            return None
        arr = np.frombuffer(b"".join(datas), dtype=np.uint8).reshape(n, self.size)
        pre = arr[:, self.prefix_idx]
        if not (pre == pre[0]).all():
            return None
        out = {}
        for name, (off, dt, count) in self.fields.items():
            width = np.dtype(dt).itemsize * (1 if count is None else count)
            col = np.ascontiguousarray(arr[:, off:off + width]).view(dt)
            out[name] = col.reshape(n) if count is None else col.reshape(n, count)
        return out


class ColumnBlock:
    """A block of one topic's messages in time order, read as columns.

    Built from objects with the message field names (records, decoded messages) or from
    columns decoded in bulk; :meth:`col` gives the same float64 values either way.
    """

    def __init__(self, objs: list[Any] | None = None, cols: dict[str, np.ndarray] | None = None,
                 first: Any = None, n: int = 0) -> None:
        self._objs, self._cols = objs, cols
        self.first = first if first is not None else (objs[0] if objs else None)
        self.n = len(objs) if objs is not None else n

    def __len__(self) -> int:
        return self.n

    @property
    def bulk(self) -> bool:
        """Decoded in bulk (numpy views), not message by message."""
        return self._cols is not None

    def has(self, name: str) -> bool:
        """Whether the messages have the field ``name``."""
        if self._cols is not None:
            return name in self._cols
        return hasattr(self.first, name)

    def col(self, name: str) -> np.ndarray:
        """Field ``name`` as float64: (n,) of a scalar field, (n, width) of a vector one."""
        if self._cols is not None:
            c = self._cols[name]
            return c.astype(float) if c.dtype != np.float64 else c
        assert self._objs is not None
        return columns_of(self._objs, name)

    def stamps(self) -> np.ndarray:
        """(n,) header stamps [ns], int64."""
        if self._cols is not None:
            return (self._cols["header.stamp.sec"].astype(np.int64) * NS_PER_S
                    + self._cols["header.stamp.nanosec"].astype(np.int64))
        assert self._objs is not None
        return np.array([stamp_of(m) for m in self._objs], dtype=np.int64)

    def objects(self) -> list[Any]:
        """The messages as objects (a block built from objects only)."""
        if self._objs is None:
            raise UnsupportedLayout("objects of a column block")
        return self._objs


class BlockDecoder:
    """Turns a list of payloads (objects or :class:`RawMessage`) into a :class:`ColumnBlock`."""

    def __init__(self) -> None:
        self.layouts: dict[tuple[str, int], CdrLayout | None] = {}
        self.slow: set[str] = set()

    def _layout(self, raw: RawMessage, first: Any) -> CdrLayout | None:
        if raw.data[:2] != CDR_LE:
            return None                 # big-endian: rosbags decodes it
        key = (raw.msgtype, len(raw.data))
        if key not in self.layouts:
            lay = None
            if raw.msgtype not in self.slow and len(self.layouts) < MAX_LAYOUTS:
                try:
                    lay = CdrLayout(raw.ts, raw.msgtype, raw.data)
                    cols = lay.decode([raw.data])
                    if cols is None:
                        raise UnsupportedLayout("no columns")
                    # trust the layout only if it reproduces rosbags' decoding of this message
                    for name, c in cols.items():
                        v = first
                        for part in name.split("."):
                            v = getattr(v, part)
                        if not np.array_equal(np.asarray(v).reshape(-1), c.reshape(-1)):
                            raise UnsupportedLayout(f"field {name} differs")
                except (UnsupportedLayout, KeyError, AttributeError, ValueError, struct.error):
                    lay = None
                    self.slow.add(raw.msgtype)
            self.layouts[key] = lay
        return self.layouts[key]

    def block(self, payloads: list[Any]) -> ColumnBlock:
        """The block of ``payloads`` (one topic, time order)."""
        p0 = payloads[0]
        if not isinstance(p0, RawMessage):
            return ColumnBlock(objs=payloads)
        first = p0.decode()
        if all(isinstance(p, RawMessage) and p.msgtype == p0.msgtype for p in payloads):
            lay = self._layout(p0, first)
            if lay is not None:
                cols = lay.decode([p.data for p in payloads])
                if cols is not None:
                    return ColumnBlock(cols=cols, first=first, n=len(payloads))
        return ColumnBlock(objs=[first] + [p.decode() if isinstance(p, RawMessage) else p
                                           for p in payloads[1:]])
