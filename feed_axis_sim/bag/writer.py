"""Write runs as rosbag2 bags with MCAP storage (metadata.yaml + .mcap), self-describing.

The MCAP goes through ``mcap``'s public :class:`mcap.writer.Writer` (chunks of ~1 MiB,
zstd or none; its ``flush`` closes the open chunk, which keeps a killed recorder's loss
to one flush interval); metadata.yaml is written on close in the rosbag2 format (version 9)
that ``ros2 bag`` and rosbags read. Besides the topics, every bag carries in metadata.yaml
``custom_data``: the run's full parameter set (YAML), the machine, clock mode, rates,
project version and command line, so ``analyze`` needs nothing but the bag.
"""
from __future__ import annotations

import os
import shutil
import sys
import time
from pathlib import Path
from typing import IO, Any, Mapping

import numpy as np
import yaml
from mcap.writer import CompressionType, Writer

from feed_axis_sim import __version__
from feed_axis_sim.bag.errors import BagError
from feed_axis_sim.bag.reader import ReadState, iter_mcap_raw
from feed_axis_sim.bag.record_fields import FieldKind, record_items
from feed_axis_sim.bag.typestore import typestore
from feed_axis_sim.basics.timebase import split_ns

__all__ = ["BagWriter", "run_info", "record_to_message", "repair", "check_record_dir", "CHUNK_SIZE",
           "ROSBAG2_VERSION"]

#: uncompressed bytes per MCAP chunk (rosbag2's and mcap's default); a chunk is also closed
#: every ``flush_interval``, whichever comes first
CHUNK_SIZE = 2**20
#: the rosbag2 metadata.yaml format written
ROSBAG2_VERSION = 9
#: the wall clock of the flush interval [s]
_clock = time.monotonic


def run_info(machine: str, clock_mode: str, sections: Mapping[str, Any], rates: Mapping[str, Any],
             command_line: list[str] | None = None, source: str = "") -> dict[str, str]:
    """custom_data entries (rosbag2 keeps string -> string)."""
    return {
        "feed_axis_sim.version": __version__,
        "feed_axis_sim.machine": machine,
        "feed_axis_sim.clock_mode": clock_mode,
        "feed_axis_sim.rates": yaml.safe_dump(dict(rates), sort_keys=False),
        "feed_axis_sim.parameters": yaml.safe_dump(_plain(sections), sort_keys=False),
        "feed_axis_sim.command_line": " ".join(command_line if command_line is not None else sys.argv),
        "feed_axis_sim.parameter_file": source,
    }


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
    """A rosbag2 bag (metadata.yaml + one .mcap) written through ``mcap``'s public writer.

    Topics are declared up front (name -> message type); each type's schema is the
    ``ros2msg`` definition rosbags generates from the project's typestore, each channel's
    encoding ``cdr``, so ``ros2 bag``, rosbags and the mcap tools read the bag.
    ``write_record`` serialises a record of :mod:`feed_axis_sim.basics.records`; ``write_cdr``
    stores CDR bytes as received (the recorder node need not deserialise).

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
    flush_after : str, optional
        A topic: a due flush waits for its next message (up to a second ``flush_interval``).
        Closing a chunk costs about 0.9 us per message it holds (mcap's message index, in
        Python: bench/bag_flush.py); the recorder names the last message of a control period
        (the command), so the flush falls into the period's slack instead of delaying the
        next tick.
    definitions : mapping, optional
        Message type -> its ``.msg`` text to store as the schema instead of the project's
        (``repair`` keeps the definitions of the bag it rewrites).
    """

    def __init__(self, path: str | Path, topics: Mapping[str, str], info: Mapping[str, str],
                 overwrite: bool = False, compression: str = "none", flush_interval: float = 0.5,
                 definitions: Mapping[str, str] | None = None, flush_after: str | None = None) -> None:
        self.path = Path(path)
        if compression not in ("none", "zstd"):
            raise BagError(f"bag '{self.path}': compression '{compression}' is not one of none, zstd")
        if self.path.exists():
            if not overwrite:
                raise BagError(f"bag '{self.path}' exists already (choose another run name)")
            shutil.rmtree(self.path)
        self._ts = typestore()
        self._info = {str(k): str(v) for k, v in info.items()}
        self.compression = compression
        self.mcap_path = self.path / f"{self.path.name}.mcap"
        try:
            self.path.mkdir(parents=True)
            # the run's description beside the MCAP from the start (metadata.yaml comes on
            # close), so a killed recording still says what it was
            (self.path / "custom_data.yaml").write_text(yaml.safe_dump(self._info, sort_keys=False))
            self._stream: IO[bytes] | None = open(self.mcap_path, "xb")
        except OSError as err:
            raise BagError(f"cannot create bag '{self.path}': {err.strerror or err}") from err
        self._writer: Writer | None = Writer(
            self._stream, chunk_size=CHUNK_SIZE,
            compression=CompressionType.ZSTD if compression == "zstd" else CompressionType.NONE)
        self._writer.start(profile="ros2", library=f"feed_axis_sim {__version__}")
        self._types = dict(topics)
        self._channels: dict[str, int] = {}
        schemas: dict[str, int] = {}
        for name, msgtype in topics.items():
            if msgtype not in schemas:
                msgdef = (definitions or {}).get(msgtype) or self._ts.generate_msgdef(msgtype, ros_version=2)[0]
                schemas[msgtype] = self._writer.register_schema(msgtype, "ros2msg", msgdef.encode())
            self._channels[name] = self._writer.register_channel(
                name, "cdr", schemas[msgtype], {"offered_qos_profiles": "[]"})
        self.counts = {name: 0 for name in topics}
        self._t_min, self._t_max = 2**63 - 1, 0
        self.flush_interval = flush_interval
        self.flush_after = flush_after
        self._last_flush = _clock()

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
            self._writer.add_message(self._channels[topic], log_time=t, data=bytes(data), publish_time=t)
        except OSError as err:
            raise BagError(f"cannot write to bag '{self.path}': {err.strerror or err}") from err
        self.counts[topic] += 1
        self._t_min, self._t_max = min(self._t_min, t), max(self._t_max, t)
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
        self._last_flush = _clock()

    def _metadata(self) -> dict[str, Any]:
        count = sum(self.counts.values())
        start = self._t_min if count else 0
        duration = max(0, self._t_max - self._t_min) if count else 0
        return {
            "version": ROSBAG2_VERSION,
            "storage_identifier": "mcap",
            "relative_file_paths": [self.mcap_path.name],
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": name, "type": msgtype, "serialization_format": "cdr",
                                    "offered_qos_profiles": [],
                                    "type_description_hash": self._hash(msgtype)},
                 "message_count": self.counts[name]}
                for name, msgtype in self._types.items()],
            "compression_format": "",           # chunk compression is the storage's own
            "compression_mode": "",
            "files": [{"path": self.mcap_path.name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": count}],
            "custom_data": self._info or None,
            "ros_distro": "",
        }

    def _hash(self, msgtype: str) -> str:
        """RIHS01 of a type the project knows; "" for a foreign one (a repaired bag's)."""
        try:
            return str(self._ts.hash_rihs01(msgtype))
        except KeyError:
            return ""

    def close(self) -> None:
        """Finish the MCAP (summary, footer) and write metadata.yaml; idempotent."""
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        meta = {"rosbag2_bagfile_information": self._metadata()}
        try:
            # as rosbag2's MCAP storage does: the bag's metadata also inside the file
            writer.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
                meta["rosbag2_bagfile_information"], sort_keys=False)})
            writer.finish()  # type: ignore[no-untyped-call]  # mcap's public API, untyped
            assert self._stream is not None
            self._stream.close()
            self._stream = None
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
        The new bag holds every message of the old one's complete chunks in time order,
        their schemas, and the run description from ``custom_data.yaml``.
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
    with BagWriter(dst, topics, {str(k): str(v) for k, v in (info or {}).items()},
                   definitions={t: d for t, d in state.schemas.items() if d}) as bag:
        for topic, _, t, data in sorted(msgs, key=lambda m: m[2]):
            bag.write_cdr(topic, t, data)
        counts = dict(bag.counts)
    return dst, counts, state.error or ("complete" if state.complete else "")
