"""The CDR encapsulation header and the header stamp of a serialised message.

A ROS 2 message on the wire (and in a bag) is CDR after a 4-byte encapsulation header:
two bytes naming the representation and two option bytes. The project reads plain CDR
(XCDR1) in either byte order, ``CDR_BE`` (``00 00``) and ``CDR_LE`` (``00 01``); any other
representation (parameter lists, XCDR2) is refused with an error naming the topic, so a
payload is never decoded with the wrong rules.
"""
from __future__ import annotations

import struct

from feed_axis_sim.bag.errors import BagError
from feed_axis_sim.basics.timebase import split_ns, to_ns

__all__ = ["CDR_BE", "CDR_LE", "CdrError", "little_endian", "header_stamp_ns", "header_stamp_seq",
           "shift_header_stamp", "ENCAPSULATION_NAMES"]

CDR_BE = b"\x00\x00"
CDR_LE = b"\x00\x01"
#: representation identifiers of the DDS-XTYPES spec (for the error message)
ENCAPSULATION_NAMES = {
    b"\x00\x00": "CDR_BE", b"\x00\x01": "CDR_LE", b"\x00\x02": "PL_CDR_BE", b"\x00\x03": "PL_CDR_LE",
    b"\x00\x06": "CDR2_BE", b"\x00\x07": "CDR2_LE", b"\x00\x08": "D_CDR2_BE", b"\x00\x09": "D_CDR2_LE",
    b"\x00\x0a": "PL_CDR2_BE", b"\x00\x0b": "PL_CDR2_LE",
}

# header.stamp.sec (int32), .nanosec (uint32), len(frame_id) (uint32), right after the encapsulation
_HEAD = {True: struct.Struct("<iII"), False: struct.Struct(">iII")}
_STAMP = {True: struct.Struct("<iI"), False: struct.Struct(">iI")}
_SEQ = {True: struct.Struct("<Q"), False: struct.Struct(">Q")}


class CdrError(BagError):
    """A payload whose encapsulation the project does not read; the message names the topic."""


def little_endian(data: bytes | memoryview, topic: str) -> bool:
    """Byte order of a CDR payload from its encapsulation header.

    Parameters
    ----------
    data : bytes
        The serialised message, encapsulation header included.
    topic : str
        Where it came from (named in the error).

    Returns
    -------
    bool
        True for ``CDR_LE``, False for ``CDR_BE``.

    Raises
    ------
    CdrError
        Shorter than the header, or another representation than plain CDR.
    """
    head = bytes(data[:2])
    if head == CDR_LE:
        return True
    if head == CDR_BE:
        return False
    if len(data) < 4:
        raise CdrError(f"topic '{topic}': a {len(data)}-byte payload has no CDR encapsulation header")
    name = ENCAPSULATION_NAMES.get(head, "unknown")
    raise CdrError(f"topic '{topic}': unsupported CDR encapsulation {head.hex(' ')} ({name}); "
                   "only CDR_LE (00 01) and CDR_BE (00 00) are read")


def header_stamp_ns(data: bytes | memoryview, topic: str) -> int:
    """``header.stamp`` [ns] of a message whose first field is a ``std_msgs/Header``.

    Raises
    ------
    CdrError
        Unsupported encapsulation, or a payload too short to hold the stamp.
    """
    le = little_endian(data, topic)
    if len(data) < 12:
        raise CdrError(f"topic '{topic}': a {len(data)}-byte payload cannot hold header.stamp")
    sec, nsec = _STAMP[le].unpack_from(data, 4)
    return to_ns(sec, nsec)


def header_stamp_seq(data: bytes | memoryview, topic: str) -> tuple[int, int] | None:
    """(``header.stamp`` [ns], ``seq``) of a message laid out as ``Header header; uint64 seq; ...``.

    None when the payload is too short for that layout (the caller decodes it in full).

    Raises
    ------
    CdrError
        Unsupported encapsulation.
    """
    le = little_endian(data, topic)
    if len(data) < 16:
        return None
    sec, nsec, flen = _HEAD[le].unpack_from(data, 4)
    off = 4 + ((12 + flen + 7) & ~7)        # seq: 8-aligned after frame_id (length includes its NUL)
    if off + 8 > len(data):
        return None
    return to_ns(sec, nsec), int(_SEQ[le].unpack_from(data, off)[0])


def shift_header_stamp(data: bytes | memoryview, delta_ns: int, topic: str) -> bytes:
    """The payload of a message whose first field is a ``std_msgs/Header`` with
    ``header.stamp`` moved by ``delta_ns`` [ns] (the rest unchanged): a realtime run read on
    its own timebase, from its tick 0 (:func:`feed_axis_sim.bag.reader.stamp_origin_ns`).

    Raises
    ------
    CdrError
        Unsupported encapsulation, or a payload too short to hold the stamp.
    """
    stamp = header_stamp_ns(data, topic)
    out = bytearray(data)
    _STAMP[little_endian(data, topic)].pack_into(out, 4, *split_ns(stamp + delta_ns))
    return bytes(out)
