"""Read runs back: messages per topic, raw payloads for the column decoder, and the run
description (metadata.yaml, or the custom_data.yaml a killed writer leaves)."""
from __future__ import annotations

import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generator, Iterator

import yaml
from rosbags.highlevel import AnyReader

from feed_axis_sim.bag.cdr import header_stamp_seq, little_endian, shift_header_stamp
from feed_axis_sim.bag.columns import RawMessage
from feed_axis_sim.basics.timebase import stamp_of
from feed_axis_sim.bag.errors import BagError
from feed_axis_sim.bag.typestore import BagTypes, typestore
from feed_axis_sim.basics.rosyaml import load_ros_yaml

__all__ = ["RecordedRun", "read_run", "iter_messages", "iter_raw", "topic_types", "iter_mcap_raw",
           "ReadState", "mcap_file", "mcap_files", "topic_qos", "iter_bag", "iter_payloads", "bag_custom_data",
           "stamp_origin_ns"]

#: how many messages from a bag's start :func:`stamp_origin_ns` reads for the plant's RUNNING
ORIGIN_SCAN = 10_000


@dataclass
class RecordedRun:
    """A bag read whole: its custom_data and its messages per topic."""

    path: Path
    info: dict[str, str]                 # custom_data
    messages: dict[str, list[Any]]       # topic base name -> deserialised messages in time order

    @property
    def machine(self) -> str:
        """The recorded machine's name ("" when the bag does not say)."""
        return self.info.get("feed_axis_sim.machine", "")

    @property
    def clock_mode(self) -> str:
        """The run's clock mode as recorded ("" when the bag does not say)."""
        return self.info.get("feed_axis_sim.clock_mode", "")

    @property
    def parameters(self) -> dict[str, Any]:
        """The run's parameter sections, parsed from the recorded YAML ({} when absent)."""
        return dict(load_ros_yaml(self.info.get("feed_axis_sim.parameters", "{}")) or {})


def _custom_data(path: Path) -> dict[str, str]:
    meta = path / "metadata.yaml"
    if not meta.is_file():
        raise BagError(f"'{path}' is not a rosbag2 bag (no metadata.yaml)")
    return bag_custom_data(path)


def bag_custom_data(path: str | Path) -> dict[str, str]:
    """The run description of a bag folder (or of the folder of an .mcap file).

    From metadata.yaml's ``custom_data``; without metadata.yaml (written on close only) from
    the ``custom_data.yaml`` the writer stores at open; empty without either.

    Raises
    ------
    BagError
        A description file that is not YAML.
    """
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    meta, side = folder / "metadata.yaml", folder / "custom_data.yaml"
    try:
        if meta.is_file():
            data = yaml.safe_load(meta.read_text()) or {}
            return {str(k): str(v) for k, v in (data.get("rosbag2_bagfile_information", {})
                                                .get("custom_data") or {}).items()}
        if side.is_file():
            return {str(k): str(v) for k, v in (yaml.safe_load(side.read_text()) or {}).items()}
    except yaml.YAMLError as err:
        raise BagError(f"cannot read the run description of '{folder}': {err}") from err
    return {}


def stamp_origin_ns(path: str | Path) -> int:
    """[ns] The run's tick 0 on the timebase of its stamps: the header stamp of the plant's
    first RUNNING status of a realtime run, which is stamped on ROS time (t0 + seq x period);
    0 for a lockstep run (simulated time from 0), and for a realtime one recorded before
    stamps were ROS time (its RUNNING is stamped 0). 0 when none is found among the first ORIGIN_SCAN messages (a run
    that never started, a foreign bag).

    The readers of the analysis (:func:`iter_payloads`, :func:`iter_bag`,
    :func:`iter_messages`) give every stamp relative to it, so a realtime bag is analysed,
    compared and replayed on the same timebase as a lockstep or batch one."""
    state = ReadState()
    types = BagTypes(state.schemas)
    try:
        for n, (topic, msgtype, _, data) in enumerate(iter_mcap_raw(path, state)):
            if n >= ORIGIN_SCAN:
                break
            if topic.rstrip("/").rsplit("/", 1)[-1] != "run_status":
                continue
            little_endian(data, topic)
            msg = types.get(msgtype).deserialize_cdr(data, msgtype)
            if getattr(msg, "node", "") == "plant_integrator" and int(getattr(msg, "state", -1)) == 1:
                return stamp_of(msg) if getattr(msg, "mode", "") == "realtime" else 0
    except (BagError, KeyError, ValueError, TypeError, AttributeError):
        pass            # unreadable or foreign: read on the stamps as recorded
    return 0


def _header_first(ts: Any, msgtype: str) -> bool:
    """The type starts with ``std_msgs/Header header`` (its stamp can be moved)."""
    try:
        f = ts.fielddefs[msgtype][1]
        return bool(f[0][0] == "header" and f[0][1][1] == "std_msgs/msg/Header")
    except (KeyError, IndexError, TypeError):
        return False


def iter_messages(path: str | Path, topics: list[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """(topic, log time [ns], message) in time order, streamed; stamps and log times relative
    to the run's tick 0 (:func:`stamp_origin_ns`)."""
    path = Path(path)
    origin = stamp_origin_ns(path) if path.exists() else 0
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            conns = [c for c in reader.connections if topics is None or c.topic in topics]
            shift = {c.topic: bool(origin) and _header_first(reader.typestore, c.msgtype) for c in conns}
            for conn, t, raw in reader.messages(connections=conns):
                if shift[conn.topic]:
                    raw, t = shift_header_stamp(raw, -origin, conn.topic), t - origin
                yield conn.topic, t, reader.deserialize(raw, conn.msgtype)
    except BagError:
        raise
    except Exception as err:  # rosbags raises its own families; name the bag
        raise BagError(f"cannot read bag '{path}': {err}") from err


def _file_index(f: Path) -> tuple[int, str]:
    m = re.search(r"_(\d+)\.mcap$", f.name)
    return (int(m.group(1)) if m else -1, f.name)


def mcap_files(path: str | Path) -> list[Path]:
    """The .mcap files of a bag folder in recording order (or the file itself).

    A split bag's files (``<bag>_0.mcap``, ``<bag>_1.mcap`` ...) in the order of
    metadata.yaml's ``relative_file_paths``, or of their index where the writer never closed.

    Raises
    ------
    BagError
        Neither an .mcap file nor a folder with one.
    """
    path = Path(path)
    if path.is_file():
        return [path]
    files = sorted(path.glob("*.mcap"), key=_file_index) if path.is_dir() else []
    if not files:
        raise BagError(f"'{path}' is neither an .mcap file nor a bag folder with one")
    meta = path / "metadata.yaml"
    if meta.is_file():
        try:
            listed = (yaml.safe_load(meta.read_text()) or {}).get("rosbag2_bagfile_information", {}) \
                .get("relative_file_paths") or []
        except yaml.YAMLError:
            listed = []
        named = [path / str(p) for p in listed]
        if named and all(f.is_file() for f in named):
            return named
    return files


def mcap_file(path: Path) -> Path:
    """The .mcap of a single-file bag folder (or the file itself).

    Raises
    ------
    BagError
        No .mcap, or a split bag (several files: :func:`mcap_files`).
    """
    files = mcap_files(path)
    if len(files) > 1:
        raise BagError(f"bag '{path}' is split into {len(files)} files; read it with mcap_files")
    return files[0]


@dataclass
class ReadState:
    """How far a tolerant read got."""

    complete: bool = False          # the footer was reached (the writer closed every file)
    error: str = ""                 # why reading stopped early
    schemas: dict[str, str] = field(default_factory=dict)   # message type -> its .msg text in the file
    #: topic -> its MCAP channel metadata (offered_qos_profiles, topic_type_hash)
    channel_metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    files: int = 0                  # files read (a split bag has several)


def iter_mcap_raw(path: str | Path, state: ReadState | None = None
                  ) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, message type, log time [ns], CDR bytes) in file order, tolerant of a cut file.

    Reads with ``mcap``'s non-seeking :class:`~mcap.stream_reader.StreamReader`, so neither
    the summary nor the footer is needed: a file whose writer was killed yields every
    message of its complete chunks and then stops (``state.error`` says why). The files of
    a split bag are read one after the other; ``state.complete`` holds when every one of
    them ends in its footer.
    """
    state = state if state is not None else ReadState()
    files = mcap_files(Path(path))
    complete = True
    for f in files:
        ok = yield from _iter_one(f, state, len(files) > 1)
        complete = complete and ok
        state.files += 1
    state.complete = complete


def _iter_one(path: Path, state: ReadState, named: bool) -> Generator[tuple[str, str, int, bytes], None, bool]:
    from mcap.exceptions import McapError
    from mcap.records import Channel, Footer, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    footer = False
    with open(path, "rb") as fh:
        reader = StreamReader(fh, validate_crcs=False)
        try:
            for rec in reader.records:
                if isinstance(rec, Message):
                    topic, msgtype = channels[rec.channel_id]
                    yield topic, msgtype, rec.log_time, rec.data
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                    state.schemas[rec.name] = rec.data.decode("utf-8", "replace") if rec.encoding == "ros2msg" else ""
                elif isinstance(rec, Channel):
                    channels[rec.id] = (rec.topic, schemas.get(rec.schema_id, ""))
                    state.channel_metadata.setdefault(rec.topic, dict(rec.metadata))
                elif isinstance(rec, Footer):
                    footer = True
        except (McapError, EOFError, ValueError, OSError, KeyError, struct.error, RuntimeError) as err:
            # a cut file ends inside a record (EndOfFile, short read) or inside a chunk
            # (bad length, a decompressor's error): what came before stays valid
            why = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
            state.error = f"{path.name}: {why}" if named else why
    return footer


def topic_types(path: str | Path) -> dict[str, str]:
    """Topic -> message type of a bag."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"bag '{path}' does not exist")
    with AnyReader([Path(path)], default_typestore=typestore()) as reader:
        return {c.topic: c.msgtype for c in reader.connections}


def topic_qos(path: str | Path) -> dict[str, list[Any]]:
    """Topic -> the offered QoS profiles recorded for it (rosbags' ``Qos``; [] where none),
    as rosbag2 reads them (metadata.yaml, else each MCAP channel's metadata)."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"bag '{path}' does not exist")
    out: dict[str, list[Any]] = {}
    with AnyReader([path], default_typestore=typestore()) as reader:
        for c in reader.connections:
            out.setdefault(c.topic, list(getattr(c.ext, "offered_qos_profiles", []) or []))
    return out


def iter_raw(path: str | Path, topics: list[str] | None = None) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, message type, log time [ns], CDR bytes) in time order, streamed."""
    path = Path(path)
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            conns = [c for c in reader.connections if topics is None or c.topic in topics]
            for conn, t, raw in reader.messages(connections=conns):
                yield conn.topic, conn.msgtype, t, raw
    except Exception as err:
        raise BagError(f"cannot read bag '{path}': {err}") from err


def iter_bag(path: str | Path, state: ReadState | None = None) -> Iterator[tuple[str, int, Any]]:
    """(topic, header stamp [ns], deserialised message) in file order, tolerant of a cut file;
    stamps relative to the run's tick 0 (:func:`stamp_origin_ns`).

    Messages are decoded with the definitions the bag carries (its MCAP schemas), so a bag
    stays readable after a .msg file of the project has changed; the project's typestore
    is the fallback for a schema without text.

    Raises
    ------
    CdrError
        A payload in another encapsulation than CDR_LE / CDR_BE (names the topic).
    """
    state = state if state is not None else ReadState()
    types = BagTypes(state.schemas)
    origin = stamp_origin_ns(path)
    shift: dict[tuple[str, str], bool] = {}
    for topic, msgtype, t, data in iter_mcap_raw(path, state):
        little_endian(data, topic)
        ts = types.get(msgtype)
        if origin and shift.setdefault((topic, msgtype), _header_first(ts, msgtype)):
            data = shift_header_stamp(data, -origin, topic)
        msg = ts.deserialize_cdr(data, msgtype)
        yield topic, _stamp(msg, t - origin), msg


def _stamp(msg: Any, log_time: int) -> int:
    """The header stamp [ns] of a message with a header; the log time of one without
    (std_msgs/String, tf2_msgs/TFMessage: the scene topics of :mod:`feed_axis_sim.bag.scene`)."""
    return stamp_of(msg) if hasattr(msg, "header") or hasattr(msg, "stamp_ns") else int(log_time)


def _stream_layout(ts: Any, msgtype: str) -> bool:
    """The type starts with ``std_msgs/Header header`` and ``uint64 seq`` (the suite's streams)."""
    try:
        f = ts.fielddefs[msgtype][1]
        return bool(f[0][0] == "header" and f[0][1][1] == "std_msgs/msg/Header"
                    and f[1][0] == "seq" and f[1][1][1][0] == "uint64")
    except (KeyError, IndexError, TypeError):
        return False


def iter_payloads(path: str | Path, state: ReadState, decoded: frozenset[str] = frozenset({"run_status"})
                  ) -> Iterator[tuple[str, int, int, Any, str]]:
    """(topic, header stamp [ns], seq, payload, node) in file order, tolerant of a cut file;
    stamps relative to the run's tick 0 (:func:`stamp_origin_ns`, the payloads' own too).

    The payload of a stream type (header and uint64 seq first) stays raw CDR
    (:class:`~feed_axis_sim.bag.columns.RawMessage`, decoded later in column blocks);
    topics whose base name is in ``decoded`` and foreign types are decoded here (``node``:
    their ``node`` field, else "").

    Raises
    ------
    CdrError
        A payload in another encapsulation than CDR_LE / CDR_BE (names the topic).
    """
    types = BagTypes(state.schemas)
    origin = stamp_origin_ns(path)
    known: dict[tuple[str, str], tuple[Any, bool, bool]] = {}
    for topic, msgtype, t, data in iter_mcap_raw(path, state):
        entry = known.get((topic, msgtype))
        if entry is None:
            ts = types.get(msgtype)
            base = topic.rstrip("/").rsplit("/", 1)[-1]
            entry = known[(topic, msgtype)] = (ts, base not in decoded and _stream_layout(ts, msgtype),
                                                bool(origin) and _header_first(ts, msgtype))
        ts, stream, shifted = entry
        if shifted:         # the run's own timebase: from its tick 0
            data = shift_header_stamp(data, -origin, topic)
        if stream:
            head = header_stamp_seq(data, topic)
            if head is not None:
                yield topic, head[0], head[1], RawMessage(msgtype, data, ts, topic), ""
                continue
        little_endian(data, topic)
        msg = ts.deserialize_cdr(data, msgtype)
        yield topic, _stamp(msg, t - origin), int(getattr(msg, "seq", 0)), msg, str(getattr(msg, "node", ""))


def read_run(path: str | Path, topics: list[str] | None = None) -> RecordedRun:
    """A bag read whole (short runs: tests, replay), messages keyed by topic base name."""
    path = Path(path)
    info = _custom_data(path)
    msgs: dict[str, list[Any]] = {}
    for topic, _, msg in iter_messages(path, topics):
        # keyed by the topic's base name: a bag holds one machine, whatever its namespace
        msgs.setdefault(topic.rsplit("/", 1)[-1], []).append(msg)
    return RecordedRun(path, info, msgs)
