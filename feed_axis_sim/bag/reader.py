"""Read runs back, through one reader: every consumer (analyze, compare, repair, read_run,
replay) reads a bag with :func:`iter_mcap_raw`, ``mcap``'s non-seeking stream reader over the
bag's files in recording order, tolerant of a file whose writer was killed.

On it: raw payloads in time order (:func:`iter_raw`, what the bag player publishes), decoded
messages in time order (:func:`iter_messages`, :func:`read_run`) or in file order
(:func:`iter_bag`, :func:`iter_payloads` for the column decoder), a bag's topics and their
recorded QoS (:func:`survey`), and the run description (metadata.yaml, or the
custom_data.yaml a killed writer leaves).
"""
from __future__ import annotations

import heapq
import io
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Generator, Iterable, Iterator

import yaml

from feed_axis_sim.bag.cdr import header_stamp_seq, little_endian, shift_header_stamp
from feed_axis_sim.bag.columns import RawMessage
from feed_axis_sim.basics.timebase import stamp_of
from feed_axis_sim.bag.errors import BagError
from feed_axis_sim.bag.qos import Qos, parse_profiles
from feed_axis_sim.bag.typestore import BagTypes
from feed_axis_sim.basics.rosyaml import load_ros_yaml

__all__ = ["RecordedRun", "read_run", "iter_messages", "iter_raw", "topic_types", "iter_mcap_raw",
           "ReadState", "survey", "mcap_files", "iter_bag", "iter_payloads",
           "bag_custom_data", "stamp_origin_ns"]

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


def _metadata(folder: Path) -> dict[str, Any] | None:
    """metadata.yaml's ``rosbag2_bagfile_information`` of a bag folder; None without the file.

    Raises
    ------
    BagError
        A metadata.yaml that is not YAML.
    """
    meta = folder / "metadata.yaml"
    if not meta.is_file():
        return None
    try:
        data = yaml.safe_load(meta.read_text()) or {}
    except yaml.YAMLError as err:
        raise BagError(f"cannot read '{meta}': {err}") from err
    return dict(data.get("rosbag2_bagfile_information") or {})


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
    meta = _metadata(folder)
    if meta is not None:
        return {str(k): str(v) for k, v in (meta.get("custom_data") or {}).items()}
    side = folder / "custom_data.yaml"
    if side.is_file():
        try:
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
    try:
        meta = _metadata(path) or {}
    except BagError:
        meta = {}              # a broken metadata.yaml: the files by their index
    named = [path / str(p) for p in meta.get("relative_file_paths") or []]
    if named and all(f.is_file() for f in named):
        return named
    return files


@dataclass
class ReadState:
    """What a tolerant read learnt of a bag, and how far it got."""

    complete: bool = False          # the footer was reached (the writer closed every file)
    error: str = ""                 # why reading stopped early
    schemas: dict[str, str] = field(default_factory=dict)   # message type -> its .msg text in the file
    #: topic -> its MCAP channel metadata (offered_qos_profiles, topic_type_hash)
    channel_metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    files: int = 0                  # files read (a split bag has several)
    #: topic -> message type, in the order of their channels in the bag
    topics: dict[str, str] = field(default_factory=dict)
    #: [ns] per unit read (a chunk, or a message outside one), in file order: its earliest log time
    starts: list[int] = field(default_factory=list)

    def qos(self) -> dict[str, list[Qos]]:
        """Topic -> the offered QoS profiles recorded in its channel's metadata ([] where none).

        Raises
        ------
        BagError
            Profiles that do not parse.
        """
        return {t: parse_profiles(self.channel_metadata.get(t, {}).get("offered_qos_profiles"))
                for t in self.topics}


#: (topic, message type, log time [ns], CDR bytes)
Raw = tuple[str, str, int, bytes]


def iter_mcap_raw(path: str | Path, state: ReadState | None = None) -> Iterator[Raw]:
    """(topic, message type, log time [ns], CDR bytes) in file order, tolerant of a cut file.

    Reads with ``mcap``'s non-seeking :class:`~mcap.stream_reader.StreamReader`, so neither
    the summary nor the footer is needed: a file whose writer was killed yields every
    message of its complete chunks and then stops (``state.error`` says why). The files of
    a split bag are read one after the other; ``state.complete`` holds when every one of
    them ends in its footer.

    Raises
    ------
    BagError
        Neither an .mcap file nor a bag folder with one.
    """
    for unit in _units(path, state if state is not None else ReadState()):
        yield from unit


def _units(path: str | Path, state: ReadState, contents: bool = True) -> Iterator[list[Raw]]:
    """The messages of the bag's units (a chunk, or a message outside one) in file order; each
    unit's earliest log time is appended to ``state.starts`` as it is read. Without
    ``contents`` the chunks are not opened: only their bounds (no messages, and no channel or
    schema that stands inside a chunk)."""
    files = mcap_files(Path(path))
    complete = True
    for f in files:
        ok = yield from _file_units(f, state, len(files) > 1, contents)
        complete = complete and ok
        state.files += 1
    state.complete = complete


def _file_units(path: Path, state: ReadState, named: bool, contents: bool) -> Generator[list[Raw], None, bool]:
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Footer, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}

    def take(rec: Any, out: list[Raw]) -> None:
        if isinstance(rec, Message):
            topic, msgtype = channels[rec.channel_id]
            out.append((topic, msgtype, rec.log_time, rec.data))
        elif isinstance(rec, Schema):
            schemas[rec.id] = rec.name
            state.schemas[rec.name] = rec.data.decode("utf-8", "replace") if rec.encoding == "ros2msg" else ""
        elif isinstance(rec, Channel):
            channels[rec.id] = (rec.topic, schemas.get(rec.schema_id, ""))
            state.channel_metadata.setdefault(rec.topic, dict(rec.metadata))
            state.topics.setdefault(rec.topic, channels[rec.id][1])

    footer = False
    with open(path, "rb") as fh:
        reader = StreamReader(fh, emit_chunks=True, validate_crcs=False)
        try:
            for rec in reader.records:
                unit: list[Raw] = []
                if isinstance(rec, Chunk):
                    state.starts.append(rec.message_start_time)
                    if contents:
                        _chunk_contents(rec, channels, take, unit)
                elif isinstance(rec, Footer):
                    footer = True
                elif isinstance(rec, Message):
                    state.starts.append(rec.log_time)
                    if contents:
                        take(rec, unit)
                else:
                    take(rec, unit)
                if unit:
                    yield unit
        except (McapError, EOFError, ValueError, OSError, KeyError, struct.error, RuntimeError) as err:
            # a cut file ends inside a record (EndOfFile, short read) or inside a chunk
            # (bad length, a decompressor's error): what came before stays valid
            why = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
            state.error = f"{path.name}: {why}" if named else why
    return footer


#: an MCAP record's opcode and length; a message's channel, sequence and log time
_RECORD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQ")
_MESSAGE_HEAD = 22          # channel (2), sequence (4), log time (8), publish time (8)


def _chunk_contents(chunk: Any, channels: dict[int, tuple[str, str]], take: Callable[[Any, list[Raw]], None],
                    unit: list[Raw]) -> None:
    """The records of a chunk into ``unit``: its messages unpacked in place (mcap's
    ``breakup_chunk`` builds an object per message, most of a read's time), its schemas and
    channels through ``take`` as mcap reads them."""
    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap.records import Channel, Schema
    from mcap.stream_reader import get_chunk_data_stream

    stream, size = get_chunk_data_stream(chunk)
    data = stream.read(size)
    pos = 0
    while pos < size:
        op, length = _RECORD.unpack_from(data, pos)
        pos += _RECORD.size
        end = pos + length
        if end > size:
            raise ValueError(f"a record of {length} bytes runs past the end of its chunk")
        if op == Opcode.MESSAGE:
            channel, _, log_time = _MESSAGE.unpack_from(data, pos)
            topic, msgtype = channels[channel]
            unit.append((topic, msgtype, log_time, data[pos + _MESSAGE_HEAD:end]))
        elif op == Opcode.SCHEMA or op == Opcode.CHANNEL:
            record = (Schema if op == Opcode.SCHEMA else Channel).read(ReadDataStream(io.BytesIO(data[pos:end])))
            take(record, unit)
        pos = end


def survey(path: str | Path) -> ReadState:
    """A bag read through once without decoding: its topics and types, their channels' QoS,
    its schemas and the log-time bounds :func:`iter_raw` orders by.

    Raises
    ------
    BagError
        Neither an .mcap file nor a bag folder with one.
    """
    state = ReadState()
    for _ in _units(path, state):
        pass
    return state


def topic_types(path: str | Path) -> dict[str, str]:
    """Topic -> message type of a bag (a cut one: of what its complete chunks hold)."""
    return survey(path).topics


def iter_raw(path: str | Path, topics: Iterable[str] | None = None, surveyed: ReadState | None = None,
             state: ReadState | None = None) -> Iterator[Raw]:
    """(topic, message type, log time [ns], CDR bytes) in log-time order, streamed; messages of
    one log time in file order (the order they were recorded in). A cut file: what its
    complete chunks hold.

    Parameters
    ----------
    path : path
        The bag folder or an .mcap file.
    topics : iterable of str, optional
        Only these topics (default every one).
    surveyed : ReadState, optional
        The bag's :func:`survey` (its units' bounds are read here when not given): every
        unit's earliest log time, so a message is released as soon as no later unit can hold
        an earlier one.
    state : ReadState, optional
        Filled by this read (schemas, how far it got).

    Raises
    ------
    BagError
        Neither an .mcap file nor a bag folder with one.
    """
    if surveyed is None:            # the bounds alone: the chunks' headers, not their contents
        surveyed = ReadState()
        for _ in _units(path, surveyed, contents=False):
            pass
    starts = surveyed.starts
    floors = list(starts)
    for i in range(len(floors) - 2, -1, -1):       # the earliest log time of this unit or any later
        floors[i] = min(floors[i], floors[i + 1])
    wanted = None if topics is None else set(topics)
    state = state if state is not None else ReadState()
    held: list[tuple[int, int, Raw]] = []
    n = 0
    for unit in _units(path, state):
        j = len(state.starts) - 1          # this unit's place among the bag's units
        # a unit the survey did not see (the bag grew since): no later bound than its own start
        floor = floors[j] if j < len(floors) else state.starts[j]
        while held and held[0][0] <= floor:
            yield heapq.heappop(held)[2]
        for m in unit:
            if wanted is None or m[0] in wanted:
                heapq.heappush(held, (m[2], n, m))
                n += 1
    while held:
        yield heapq.heappop(held)[2]


def _decoded(raw: Iterable[Raw], schemas: dict[str, str], origin: int) -> Iterator[tuple[str, int, Any]]:
    """(topic, log time [ns], message) of raw messages, decoded with the bag's own definitions
    (:class:`~feed_axis_sim.bag.typestore.BagTypes`); header stamps and log times moved to
    the run's tick 0 ``origin``.

    Raises
    ------
    CdrError
        A payload in another encapsulation than CDR_LE / CDR_BE (names the topic).
    """
    types = BagTypes(schemas)
    shift: dict[tuple[str, str], bool] = {}
    for topic, msgtype, t, data in raw:
        little_endian(data, topic)
        ts = types.get(msgtype)
        if origin and shift.setdefault((topic, msgtype), _header_first(ts, msgtype)):
            data = shift_header_stamp(data, -origin, topic)
        yield topic, t - origin, ts.deserialize_cdr(data, msgtype)


def iter_messages(path: str | Path, topics: list[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """(topic, log time [ns], message) in log-time order (:func:`iter_raw`), streamed; stamps
    and log times relative to the run's tick 0 (:func:`stamp_origin_ns`).

    Raises
    ------
    BagError
        Not a bag; a payload in another encapsulation than CDR (``CdrError``).
    """
    state = ReadState()
    yield from _decoded(iter_raw(path, topics, state=state), state.schemas, stamp_origin_ns(path))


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
    for topic, t, msg in _decoded(iter_mcap_raw(path, state), state.schemas, stamp_origin_ns(path)):
        yield topic, _stamp(msg, t), msg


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
    """A bag read whole (short runs: tests, replay), messages keyed by topic base name, each
    topic's in log-time order (:func:`iter_messages`); a cut bag: what its complete chunks hold.

    Raises
    ------
    BagError
        Not a bag; a payload in another encapsulation than CDR (``CdrError``).
    """
    path = Path(path)
    info = bag_custom_data(path)
    msgs: dict[str, list[Any]] = {}
    for topic, _, msg in iter_messages(path, topics):
        # keyed by the topic's base name: a bag holds one machine, whatever its namespace
        msgs.setdefault(topic.rsplit("/", 1)[-1], []).append(msg)
    return RecordedRun(path, info, msgs)
