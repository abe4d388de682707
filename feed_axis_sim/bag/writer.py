"""Write runs as rosbag2 bags with MCAP storage (metadata.yaml + .mcap), self-describing.

The MCAP goes through ``mcap``'s public :class:`mcap.writer.Writer` (chunks of ~1 MiB,
zstd or none; its ``flush`` closes the open chunk, which keeps a killed recorder's loss
to one flush interval); metadata.yaml is written on close in the rosbag2 format (version 9)
that ``ros2 bag`` and rosbags read: per topic the offered QoS profiles and the type hash,
the files of a split bag, ``ros_distro``. Besides the topics, every bag carries in metadata.yaml
``custom_data``: the run's full parameter set (YAML), the machine, clock mode, rates,
project version and command line, so ``analyze`` needs nothing but the bag.
"""
from __future__ import annotations

import os
import re
import shutil
import sys
import time
from functools import lru_cache
from pathlib import Path
from typing import IO, Any, Mapping, Sequence

import numpy as np
import yaml
from mcap.writer import CompressionType, Writer

from feed_axis_sim import __version__
from feed_axis_sim.bag.errors import BagError
from feed_axis_sim.bag.msgdefs import UnknownType, full_text, installed_hash
from feed_axis_sim.bag.qos import Qos, parse_profiles, profiles_list, profiles_yaml
from feed_axis_sim.bag.reader import ReadState, iter_mcap_raw
from feed_axis_sim.bag.record_fields import FieldKind, record_items
from feed_axis_sim.bag.typestore import typestore
from feed_axis_sim.basics.timebase import split_ns

__all__ = ["BagWriter", "run_info", "record_to_message", "repair", "check_record_dir", "CHUNK_SIZE",
           "ROSBAG2_VERSION", "ros_distro"]

#: uncompressed bytes per MCAP chunk (rosbag2's and mcap's default); a chunk is also closed
#: every ``flush_interval``, whichever comes first
CHUNK_SIZE = 2**20
#: the rosbag2 metadata.yaml format written
ROSBAG2_VERSION = 9
#: the wall clock of the flush interval [s]
_clock = time.monotonic
#: bytes of an MCAP message record besides its data (opcode, length, channel, sequence, two times)
_MESSAGE_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8


@lru_cache(maxsize=1)
def ros_distro() -> str:
    """The ROS distribution: ``ROS_DISTRO`` as a sourced ROS sets it, else the distribution
    of the installed rclpy wheel (``ros-<distro>-rclpy``), else ""."""
    env = os.environ.get("ROS_DISTRO", "")
    if env:
        return env
    from importlib.metadata import distributions
    for dist in distributions():
        m = re.fullmatch(r"ros[-_]([a-z]+)[-_]rclpy", (dist.metadata["Name"] or "").lower())
        if m:
            return m.group(1)
    return ""


def run_info(machine: str, clock_mode: str, sections: Mapping[str, Any], rates: Mapping[str, Any],
             command_line: list[str] | None = None, source: str = "") -> dict[str, str]:
    """custom_data entries (rosbag2 keeps string -> string)."""
    return {
        "feed_axis_sim.version": __version__,
        "feed_axis_sim.machine": machine,
        "feed_axis_sim.clock_mode": clock_mode,
        "feed_axis_sim.rates": yaml.dump(dict(rates), Dumper=_RosDumper, sort_keys=False),
        "feed_axis_sim.parameters": yaml.dump(_plain(sections), Dumper=_RosDumper, sort_keys=False),
        "feed_axis_sim.command_line": " ".join(command_line if command_line is not None else sys.argv),
        "feed_axis_sim.parameter_file": source,
    }


class _RosDumper(yaml.SafeDumper):
    """PyYAML's safe dumper, quoting the strings that ROS's YAML (1.1 with ``y``/``n`` booleans,
    basics.rosyaml) would read as booleans, so a joint named ``y`` reads back as ``'y'``."""


_RosDumper.add_representer(str, lambda d, v: d.represent_scalar(
    "tag:yaml.org,2002:str", v, style="'" if v in ("y", "Y", "n", "N") else None))


def _plain(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def record_to_message(ts: Any, msgtype: str, record: Any) -> Any:
    """A rosbags message object of ``msgtype`` from a record of :mod:`feed_axis_sim.basics.records`.

    The fields follow :func:`~feed_axis_sim.bag.record_fields.field_plan`; rosbags takes
    float64 arrays as numpy arrays and string arrays as lists.
    """
    Time = ts.types["builtin_interfaces/msg/Time"]
    Header = ts.types["std_msgs/msg/Header"]
    sec, nsec = split_ns(record.stamp_ns)
    kw: dict[str, Any] = {"header": Header(stamp=Time(sec=sec, nanosec=nsec), frame_id="")}
    for name, kind, v in record_items(record):
        if kind is FieldKind.FLOATS or kind is FieldKind.ARRAY:
            v = np.asarray(v, dtype=np.float64)
        elif kind is FieldKind.STRINGS:
            v = list(v)
        elif isinstance(v, np.generic):
            v = v.item()
        kw[name] = v
    return ts.types[msgtype](**kw)


class BagWriter:
    """A rosbag2 bag (metadata.yaml + one or more .mcap) written through ``mcap``'s public writer.

    Topics are declared up front (name -> message type) or while writing (:meth:`add_topic`,
    a topic the recorder discovers). Each type's schema is its ``.msg`` text as installed,
    comments included, with its dependencies after rosbag2's delimiter lines
    (:func:`feed_axis_sim.bag.msgdefs.full_text`; the ``ros2msg`` definition rosbags
    generates where no ``.msg`` is installed); each channel's encoding is ``cdr`` and its
    metadata, as rosbag2_storage_mcap writes it, ``offered_qos_profiles`` (the publishers'
    profiles, rosbag2's YAML) and ``topic_type_hash`` (RIHS01). ``write_record`` serialises
    a record of :mod:`feed_axis_sim.basics.records`; ``write_cdr`` stores CDR bytes as received
    (the recorder node need not deserialise).

    With ``max_bag_size`` or ``max_bag_duration`` the bag is split as ``ros2 bag record
    --max-bag-size/--max-bag-duration`` splits it: files ``<bag>_0.mcap``, ``<bag>_1.mcap``
    ..., the next one opened before the message that would be the first past a limit, each
    a complete MCAP with every schema and channel, metadata.yaml's ``files`` listing all.

    Parameters
    ----------
    path : path
        The bag folder (must not exist unless ``overwrite``).
    topics : mapping
        Topic name -> message type.
    info : mapping
        custom_data (string -> string), also written at open as ``custom_data.yaml``.
    overwrite : bool
        Replace an existing bag.
    compression : str
        ``none`` or ``zstd`` (per MCAP chunk).
    flush_interval : float
        [s] wall: the open chunk is closed and pushed to the file at least this often, so
        a writer killed with SIGKILL loses at most that much (``repair`` restores the rest).
    definitions : mapping, optional
        Message type -> its ``.msg`` text to store as the schema instead of the installed
        one (``repair`` keeps the definitions of the bag it rewrites).
    flush_after : str, optional
        A topic: a due flush waits for its next message (up to a second ``flush_interval``).
        Closing a chunk costs about 0.9 us per message it holds (mcap's message index, in
        Python: bench/bag_flush.py); the recorder names the last message of a control period
        (the command), so the flush falls into the period's slack instead of delaying the
        next tick.
    qos : mapping, optional
        Topic -> the offered QoS profiles of its publishers (default: none recorded).
    type_hashes : mapping, optional
        Topic -> its type's RIHS01 hash as the publishers report it (default: the installed
        type's).
    max_bag_size : int
        [bytes] split once the current file holds this much (the open chunk counted
        uncompressed); 0: no split by size.
    max_bag_duration : float
        [s] split once the newest log time is this far past the newest one when the current
        file began (topics arrive out of step with each other: a lagging topic's message does
        not split the bag); 0: no split by time.
    """

    def __init__(self, path: str | Path, topics: Mapping[str, str], info: Mapping[str, str],
                 overwrite: bool = False, compression: str = "none", flush_interval: float = 0.5,
                 definitions: Mapping[str, str] | None = None, flush_after: str | None = None,
                 qos: Mapping[str, Sequence[Qos]] | None = None, type_hashes: Mapping[str, str] | None = None,
                 max_bag_size: int = 0, max_bag_duration: float = 0.0) -> None:
        self.path = Path(path)
        if compression not in ("none", "zstd"):
            raise BagError(f"bag '{self.path}': compression '{compression}' is not one of none, zstd")
        if max_bag_size < 0 or max_bag_duration < 0:
            raise BagError(f"bag '{self.path}': max_bag_size and max_bag_duration must be >= 0")
        if self.path.exists():
            if not overwrite:
                raise BagError(f"bag '{self.path}' exists already (choose another run name)")
            shutil.rmtree(self.path)
        self._ts = typestore()
        self._info = {str(k): str(v) for k, v in info.items()}
        self.compression = compression
        self.max_bag_size = int(max_bag_size)
        self.max_bag_duration_ns = int(round(max_bag_duration * 1e9))
        self.split = bool(self.max_bag_size or self.max_bag_duration_ns)
        self._definitions = dict(definitions or {})
        self._types: dict[str, str] = {}
        self._qos: dict[str, list[Qos]] = {}
        self._hashes: dict[str, str] = {}
        self._schema_text: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        self.files: list[dict[str, Any]] = []      # per finished file: path, start, duration, count
        self._t_min, self._t_max = 2**63 - 1, 0
        self.flush_interval = flush_interval
        self.flush_after = flush_after
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        try:
            self.path.mkdir(parents=True)
            # the run's description beside the MCAP from the start (metadata.yaml comes on
            # close), so a killed recording still says what it was
            (self.path / "custom_data.yaml").write_text(yaml.safe_dump(self._info, sort_keys=False))
        except OSError as err:
            raise BagError(f"cannot create bag '{self.path}': {err.strerror or err}") from err
        self._open_file()
        for name, msgtype in topics.items():
            self.add_topic(name, msgtype, (qos or {}).get(name, ()), (type_hashes or {}).get(name))
        self._last_flush = _clock()

    # -- files ---------------------------------------------------------------------------
    def _open_file(self, start: int | None = None) -> None:
        """The next file; ``start``: the newest log time as it begins (None: the bag's first)."""
        n = len(self.files)
        self.mcap_path = self.path / (f"{self.path.name}_{n}.mcap" if self.split else f"{self.path.name}.mcap")
        try:
            self._stream = open(self.mcap_path, "xb")
        except OSError as err:
            raise BagError(f"cannot create bag '{self.path}': {err.strerror or err}") from err
        # chunks are closed here (flush at CHUNK_SIZE pending bytes), so the file's size is known
        self._writer = Writer(self._stream, chunk_size=2**62,
                              compression=CompressionType.ZSTD if self.compression == "zstd" else CompressionType.NONE)
        self._writer.start(profile="ros2", library=f"feed_axis_sim {__version__}")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._file_count = 0
        self._file_t_min, self._file_t_max = 2**63 - 1, 0
        self._file_start = start
        self._pending = 0
        for name in self._types:
            self._register(name)

    def _finish_file(self) -> None:
        """Summary, footer and the rosbag2 metadata record of the current file; it is closed."""
        writer, self._writer = self._writer, None
        assert writer is not None and self._stream is not None
        start = self._file_t_min if self._file_count else 0
        self.files.append({"path": self.mcap_path.name, "starting_time": {"nanoseconds_since_epoch": start},
                           "duration": {"nanoseconds": max(0, self._file_t_max - start) if self._file_count else 0},
                           "message_count": self._file_count})
        # as rosbag2's MCAP storage does: the bag's metadata also inside each file
        writer.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(self._metadata(), sort_keys=False)})
        writer.finish()  # type: ignore[no-untyped-call]  # mcap's public API, untyped
        self._stream.close()
        self._stream = None

    def _file_size(self) -> int:
        assert self._stream is not None
        return self._stream.tell() + self._pending

    def _split_due(self, t: int) -> bool:
        if not self._file_count:
            return False
        if self.max_bag_size and self._file_size() >= self.max_bag_size:
            return True
        start = self._file_t_min if self._file_start is None else self._file_start
        return bool(self.max_bag_duration_ns and max(t, self._t_max) - start >= self.max_bag_duration_ns)

    # -- topics --------------------------------------------------------------------------
    def add_topic(self, name: str, msgtype: str, qos: Sequence[Qos] = (), type_hash: str | None = None) -> None:
        """Declare a topic (its channel, and its type's schema if new); a topic declared
        already keeps its first declaration."""
        if self._writer is None:
            raise BagError(f"bag '{self.path}' is closed")
        if name in self._types:
            return
        self._types[name] = msgtype
        self._qos[name] = list(qos)
        self._hashes[name] = type_hash or self._hash(msgtype)
        self.counts[name] = 0
        self._register(name)

    def _definition(self, msgtype: str) -> str:
        text = self._schema_text.get(msgtype)
        if text is None:
            text = self._definitions.get(msgtype)
            if not text:
                try:
                    text = full_text(msgtype)
                except UnknownType:
                    try:
                        text = self._ts.generate_msgdef(msgtype, ros_version=2)[0]
                    except KeyError as err:
                        raise BagError(f"bag '{self.path}': no definition of {msgtype} (not installed on "
                                       "the package path)") from err
            self._schema_text[msgtype] = text
        return text

    def _register(self, name: str) -> None:
        assert self._writer is not None
        msgtype = self._types[name]
        if msgtype not in self._schemas:
            self._schemas[msgtype] = self._writer.register_schema(msgtype, "ros2msg", self._definition(msgtype).encode())
        self._channels[name] = self._writer.register_channel(
            name, "cdr", self._schemas[msgtype],
            {"offered_qos_profiles": profiles_yaml(self._qos[name]), "topic_type_hash": self._hashes[name]})

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> message type of every declared topic."""
        return dict(self._types)

    @property
    def closed(self) -> bool:
        """The bag was finished (nothing more can be written)."""
        return self._writer is None

    def write_record(self, topic: str, record: Any) -> None:
        """Serialise ``record`` (CDR_LE) onto ``topic``, logged at its stamp."""
        msgtype = self._types[topic]
        msg = record_to_message(self._ts, msgtype, record)
        self.write_cdr(topic, record.stamp_ns, self._ts.serialize_cdr(msg, msgtype))

    def write_cdr(self, topic: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """Store a serialised message (encapsulation header included) logged at ``stamp_ns``."""
        if self._writer is None:
            raise BagError(f"bag '{self.path}' is closed")
        t = int(stamp_ns)
        try:
            if self.split and self._split_due(t):
                self._finish_file()
                self._open_file(max(t, self._t_max))
                self._last_flush = _clock()
            assert self._writer is not None
            payload = bytes(data)
            self._writer.add_message(self._channels[topic], log_time=t, data=payload, publish_time=t)
        except OSError as err:
            raise BagError(f"cannot write to bag '{self.path}': {err.strerror or err}") from err
        self.counts[topic] += 1
        self._file_count += 1
        self._pending += len(payload) + _MESSAGE_OVERHEAD
        self._t_min, self._t_max = min(self._t_min, t), max(self._t_max, t)
        self._file_t_min, self._file_t_max = min(self._file_t_min, t), max(self._file_t_max, t)
        if self._pending >= CHUNK_SIZE:
            self.flush()
            return
        since = _clock() - self._last_flush
        if since > self.flush_interval and (topic == self.flush_after or self.flush_after is None
                                            or since > 2.0 * self.flush_interval):
            self.flush()

    def flush(self) -> None:
        """Close the open chunk and push it to the file (``mcap.writer.Writer.flush``)."""
        if self._writer is not None:
            try:
                self._writer.flush()  # type: ignore[no-untyped-call]  # mcap's public API, untyped
            except OSError as err:
                raise BagError(f"cannot write to bag '{self.path}': {err.strerror or err}") from err
            self._pending = 0
        self._last_flush = _clock()

    def _metadata(self) -> dict[str, Any]:
        count = sum(self.counts.values())
        start = self._t_min if count else 0
        duration = max(0, self._t_max - self._t_min) if count else 0
        return {
            "version": ROSBAG2_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": name, "type": msgtype, "serialization_format": "cdr",
                                    "offered_qos_profiles": profiles_list(self._qos[name]),
                                    "type_description_hash": self._hashes[name]},
                 "message_count": self.counts[name]}
                for name, msgtype in self._types.items()],
            "compression_format": "",           # chunk compression is the storage's own
            "compression_mode": "",
            "relative_file_paths": [f["path"] for f in self.files],
            "files": list(self.files),
            "custom_data": self._info or None,
            "ros_distro": ros_distro(),
        }

    def _hash(self, msgtype: str) -> str:
        """RIHS01 of the installed type; rosbags' for a type of the project not installed;
        "" for a foreign one (a repaired bag's)."""
        h = installed_hash(msgtype)
        if h:
            return h
        try:
            return str(self._ts.hash_rihs01(msgtype))
        except KeyError:
            return ""

    def close(self) -> None:
        """Finish the MCAP (summary, footer) and write metadata.yaml; idempotent."""
        if self._writer is None:
            return
        try:
            self._finish_file()
            meta = {"rosbag2_bagfile_information": self._metadata()}
            tmp = self.path / "metadata.yaml.tmp"
            tmp.write_text(yaml.safe_dump(meta, sort_keys=False))
            tmp.replace(self.path / "metadata.yaml")
        except OSError as err:
            raise BagError(f"cannot finish bag '{self.path}': {err.strerror or err}") from err

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def check_record_dir(directory: str | Path) -> None:
    """Refuse, before anything runs, a record directory that cannot take a bag."""
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = d / f".feed_axis_sim_write_test_{os.getpid()}"
        probe.write_bytes(b"\0" * 65536)
        probe.unlink()
    except OSError as err:
        raise BagError(f"cannot record to '{d}': {err.strerror or err}") from err
    free = shutil.disk_usage(d).free
    if free < 64 * 2**20:
        raise BagError(f"cannot record to '{d}': only {free / 2**20:.0f} MiB free")


def repair(path: str | Path, out: str | Path | None = None) -> tuple[Path, dict[str, int], str]:
    """Rewrite a bag whose writer was killed (MCAP without summary, no metadata.yaml) into a
    complete one that standard readers open.

    Parameters
    ----------
    path : path
        The bag folder.
    out : path, optional
        The new bag (default ``<path>_repaired``).

    Returns
    -------
    tuple
        (new bag, messages per topic, why the old file ended: a read error, "complete" or "").
        The new bag (one file) holds every message of the old one's complete chunks, of
        every file of a split bag, in time order, their schemas, each channel's QoS profiles
        and type hash, and the run description from ``custom_data.yaml``.
    """
    src = Path(path)
    dst = Path(out) if out is not None else src.with_name(src.name + "_repaired")
    side = src / "custom_data.yaml"
    info = yaml.safe_load(side.read_text()) if side.is_file() else {}
    state = ReadState()
    msgs = list(iter_mcap_raw(src, state))
    topics: dict[str, str] = {}
    for topic, msgtype, _, _ in msgs:
        topics.setdefault(topic, msgtype)
    meta = state.channel_metadata
    with BagWriter(dst, topics, {str(k): str(v) for k, v in (info or {}).items()},
                   definitions={t: d for t, d in state.schemas.items() if d},
                   qos={t: parse_profiles(meta.get(t, {}).get("offered_qos_profiles")) for t in topics},
                   type_hashes={t: meta.get(t, {}).get("topic_type_hash", "") for t in topics}) as bag:
        for topic, _, t, data in sorted(msgs, key=lambda m: m[2]):
            bag.write_cdr(topic, t, data)
        counts = dict(bag.counts)
    return dst, counts, state.error or ("complete" if state.complete else "")
