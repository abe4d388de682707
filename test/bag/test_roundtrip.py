"""The bag layer without DDS: records of every message type through the writer and back
through the reader and the column decoder, equal; a file cut where a killed writer leaves
it reads back to its last complete chunk and repairs; big-endian payloads decode through
the fallback; an unknown encapsulation is refused naming the topic."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from feed_axis_sim.analysis.analyzer import analyze_run
from feed_axis_sim.bag.cdr import CdrError, header_stamp_ns, header_stamp_seq, little_endian
from feed_axis_sim.bag.columns import BlockDecoder, RawMessage
from feed_axis_sim.bag.reader import ReadState, iter_bag, iter_mcap_raw, iter_payloads, read_run
from feed_axis_sim.bag.record_fields import FieldKind, field_plan, message_to_record
from feed_axis_sim.bag.typestore import typestore
from feed_axis_sim.bag.writer import BagWriter, record_to_message, repair
from feed_axis_sim.basics.records import (CommandSample, DeviationSample, PulseTrainSample, SetpointSample,
                                       StateSample, StatusSample)

N = 60
TOPICS = {
    "/setpoint": "feed_axis_sim/msg/AxisSetpoint",
    "/pulse_train": "feed_axis_sim/msg/PulseTrain",
    "/command": "feed_axis_sim/msg/DriveCommand",
    "/state": "feed_axis_sim/msg/PlantState",
    "/tcp_deviation": "feed_axis_sim/msg/TcpDeviation",
    "/run_status": "feed_axis_sim/msg/RunStatus",
}
INFO = {"feed_axis_sim.machine": "servo_axis", "feed_axis_sim.clock_mode": "batch"}


def _records(n: int = N) -> dict[str, list[Any]]:
    """n records per topic, every field kind with values that are not round numbers."""
    rng = np.random.default_rng(7)
    out: dict[str, list[Any]] = {t: [] for t in TOPICS}
    for k in range(n):
        t = k * 1_000_000 + 3_000_000_123        # over a second: both stamp fields in use
        f = rng.standard_normal(12)
        out["/setpoint"].append(SetpointSample(t, k, ("x", "y"), (f[0], f[1]), (f[2], 0.0), (f[3], -f[3])))
        out["/pulse_train"].append(PulseTrainSample(t, k, 1e3 * abs(f[4]), k * 3 - 7, -1 if f[5] < 0 else 1,
                                                    16, 1e-6 * k))
        out["/command"].append(CommandSample(t, k, ("u_a", "u_b"), (f[6], f[7]), bool(k % 3 == 0), k % 3,
                                             (f[8],), (f[9], f[10])))
        out["/state"].append(StateSample(t, k, "servo_axis", rng.standard_normal(5), f[:1].copy(), f[1:2].copy(),
                                         f[2:3].copy(), f[3:4].copy(), f[4:5].copy(), f[5:6].copy(),
                                         f[6:7].copy(), np.array([1e-3 * k])))
        out["/tcp_deviation"].append(DeviationSample(t, k, tuple(f[0:3]), tuple(f[3:6]), tuple(f[6:9]),
                                                     tuple(f[9:12]), tuple(f[0:3] * 2), tuple(abs(f[3:6])),
                                                     tuple(abs(f[6:9])), 5e-5, bool(k % 7 == 0)))
        out["/run_status"].append(StatusSample(t, k, "plant_integrator", "servo_axis", "lockstep",
                                               StatusSample.RUNNING, 1e-3 * k, 2e-3 * k, k, f"tick {k}", 0.25))
    return out


def _write(path: Path, records: dict[str, list[Any]], compression: str = "none",
           chunk_every: int | None = None) -> list[tuple[int, int]]:
    """Write the records interleaved in time; with ``chunk_every``, close a chunk every that
    many messages. Returns (file size, messages written) after each closed chunk."""
    bounds = []
    written = 0
    with BagWriter(path, TOPICS, INFO, compression=compression, flush_interval=3600.0) as w:
        for k in range(len(records["/state"])):
            for topic, recs in records.items():
                w.write_record(topic, recs[k])
                written += 1
            if chunk_every and written % chunk_every == 0:
                w.flush()
                bounds.append((w.mcap_path.stat().st_size, written))
    return bounds


def _equal(msg: Any, rec: Any) -> None:
    assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == rec.stamp_ns
    for name, kind in field_plan(type(rec)):
        got, want = getattr(msg, name), getattr(rec, name)
        if kind in (FieldKind.FLOATS, FieldKind.ARRAY):
            np.testing.assert_array_equal(np.asarray(got, dtype=float), np.asarray(want, dtype=float), err_msg=name)
        elif kind is FieldKind.STRINGS:
            assert list(got) == list(want), name
        else:
            assert got == want, name


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_every_message_type_round_trips_through_writer_reader_and_columns(tmp_path, compression):
    recs = _records()
    _write(tmp_path / "b", recs, compression)
    # standard readers open the bag: rosbags (metadata.yaml + summary) and mcap (the file alone)
    run = read_run(tmp_path / "b")
    assert run.info == INFO and run.machine == "servo_axis"
    for topic, rs in recs.items():
        msgs = run.messages[topic.lstrip("/")]
        assert len(msgs) == len(rs)
        for m, r in zip(msgs, rs):
            _equal(m, r)
            back = message_to_record(m, type(r))      # and back to the record, bit-exact
            assert back.stamp_ns == r.stamp_ns
            for name, kind in field_plan(type(r)):
                got, want = getattr(back, name), getattr(r, name)
                if kind is FieldKind.ARRAY:
                    assert isinstance(got, np.ndarray) and got.tobytes() == want.tobytes(), name
                else:
                    assert got == want and (kind is FieldKind.SCALAR or type(got) is tuple), name
    from mcap.reader import make_reader
    with open(tmp_path / "b" / "b.mcap", "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == len(TOPICS) * N
        chunks = list(summary.chunk_indexes)
        assert chunks and all(c.compression == ("zstd" if compression == "zstd" else "") for c in chunks)
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    # the tolerant stream reader and the column decoder give the same values
    state = ReadState()
    raw: dict[str, list[Any]] = {t: [] for t in TOPICS}
    for topic, stamp, seq, payload, _ in iter_payloads(tmp_path / "b", state):
        raw[topic].append(payload)
        assert stamp == recs[topic][seq].stamp_ns
    assert state.complete and not state.error
    assert all(isinstance(p, RawMessage) for t, ps in raw.items() if t != "/run_status" for p in ps)
    dec = BlockDecoder()
    for topic, payloads in raw.items():
        rs = recs[topic]
        if topic == "/run_status":          # decoded while read (its node names the stream)
            for m, r in zip(payloads, rs):
                _equal(m, r)
            continue
        blk = dec.block(payloads)
        assert blk.bulk, topic                 # one layout per topic: decoded in bulk
        np.testing.assert_array_equal(blk.stamps(), [r.stamp_ns for r in rs])
        for name, kind in field_plan(type(rs[0])):
            if kind in (FieldKind.FLOATS, FieldKind.ARRAY) or (kind is FieldKind.SCALAR
                                                              and not isinstance(getattr(rs[0], name), str)):
                want = np.array([np.asarray(getattr(r, name), dtype=float) for r in rs])
                np.testing.assert_array_equal(blk.col(name).reshape(want.shape), want, err_msg=f"{topic}.{name}")


def _chunk_bag(tmp_path: Path, compression: str) -> tuple[Path, list[tuple[int, int]], dict[str, list[Any]]]:
    recs = _records(40)
    bag = tmp_path / "full"
    bounds = _write(bag, recs, compression, chunk_every=len(TOPICS) * 8)     # 5 chunks of 8 ticks
    assert len(bounds) == 5
    return bag, bounds, recs


@pytest.mark.parametrize("compression", ["none", "zstd"])
@pytest.mark.parametrize("where", ["header", "first_chunk", "boundary_2", "mid_chunk_3", "before_footer"])
def test_a_cut_file_reads_to_its_last_complete_chunk_and_repairs(tmp_path, compression, where):
    bag, bounds, recs = _chunk_bag(tmp_path, compression)
    data = (bag / "full.mcap").read_bytes()
    (size0, _), (size2, n2), (size3, _), (_, n4) = bounds[0], bounds[1], bounds[2], bounds[4]
    cut_at, expect = {
        "header": (12, 0),
        "first_chunk": (size0 // 2, 0),
        "boundary_2": (size2, n2),
        "mid_chunk_3": ((size2 + size3) // 2, n2),
        "before_footer": (len(data) - 10, n4),
    }[where]
    killed = tmp_path / "killed"
    killed.mkdir()
    (killed / "killed.mcap").write_bytes(data[:cut_at])
    (killed / "custom_data.yaml").write_text((bag / "custom_data.yaml").read_text())
    state = ReadState()
    got = list(iter_mcap_raw(killed, state))
    assert len(got) == expect and not state.complete
    assert state.error or cut_at == len(data)
    order = [(t, r) for k in range(40) for t, rs in recs.items() for r in rs[k:k + 1]]
    ts = typestore()
    for (topic, msgtype, t, cdr), (want_topic, rec) in zip(got, order):
        assert topic == want_topic and t == rec.stamp_ns
        _equal(ts.deserialize_cdr(cdr, msgtype), rec)
    res = analyze_run(killed).result                # never raises on a cut file
    assert res["truncated"] and res["samples"]["state"] == expect // len(TOPICS)
    dst, counts, why = repair(killed)
    assert sum(counts.values()) == expect and why
    with AnyReader([dst], default_typestore=ts) as r:
        assert sum(c.msgcount for c in r.connections) == expect
        seqs = [r.deserialize(raw, c.msgtype).seq for c, _, raw in r.messages(
            connections=[c for c in r.connections if c.topic == "/state"])]
    assert seqs == list(range(expect // len(TOPICS)))
    assert read_run(dst).info == INFO                 # the run description from the sidecar


def test_flush_interval_closes_a_chunk_on_time(tmp_path, monkeypatch):
    """The chunk in progress reaches the file once ``flush_interval`` has passed (the
    writer's clock is stepped by hand: no wall time in the test)."""
    import feed_axis_sim.bag.writer as writer
    now = [100.0]
    monkeypatch.setattr(writer, "_clock", lambda: now[0])
    recs = _records(10)["/state"]
    w = BagWriter(tmp_path / "b", {"/state": TOPICS["/state"]}, INFO, flush_interval=0.5)
    for r in recs[:5]:
        w.write_record("/state", r)
    assert list(iter_mcap_raw(tmp_path / "b")) == []          # all still in the open chunk
    now[0] += 0.6
    w.write_record("/state", recs[5])
    assert len(list(iter_mcap_raw(tmp_path / "b"))) == 6       # this write closed the chunk
    w.close()
    assert len(read_run(tmp_path / "b").messages["state"]) == 6


def test_a_due_flush_waits_for_the_flush_after_topic_up_to_a_second_interval(tmp_path, monkeypatch):
    """With ``flush_after`` the chunk closes at that topic's first message once the interval
    has passed (the period's last message: the flush falls into its slack), and at any
    message once twice the interval has (the topic has gone silent)."""
    import feed_axis_sim.bag.writer as writer
    now = [100.0]
    monkeypatch.setattr(writer, "_clock", lambda: now[0])
    recs = _records(10)
    topics = {t: TOPICS[t] for t in ("/state", "/command")}
    w = BagWriter(tmp_path / "b", topics, INFO, flush_interval=0.5, flush_after="/command")
    w.write_record("/state", recs["/state"][0])
    now[0] += 0.6
    w.write_record("/state", recs["/state"][1])
    assert list(iter_mcap_raw(tmp_path / "b")) == []          # due, but waits for the command
    w.write_record("/command", recs["/command"][1])
    assert len(list(iter_mcap_raw(tmp_path / "b"))) == 3       # the command closed the chunk
    now[0] += 0.6
    w.write_record("/state", recs["/state"][2])
    assert len(list(iter_mcap_raw(tmp_path / "b"))) == 3
    now[0] += 0.5                                              # 1.1 s: no command came
    w.write_record("/state", recs["/state"][3])
    assert len(list(iter_mcap_raw(tmp_path / "b"))) == 5
    w.close()


def test_big_endian_payloads_decode_through_the_fallback(tmp_path):
    recs = _records(30)
    ts = typestore()
    topics = {t: m for t, m in TOPICS.items() if t != "/pulse_train"}
    for name, big in (("le", False), ("be", True)):
        with BagWriter(tmp_path / name, topics, INFO) as w:
            for k in range(30):
                for topic in topics:
                    r = recs[topic][k]
                    msg = record_to_message(ts, topics[topic], r)
                    w.write_cdr(topic, r.stamp_ns, ts.serialize_cdr(msg, topics[topic], little_endian=not big))
    be = next(iter_mcap_raw(tmp_path / "be"))[3]
    assert not little_endian(be, "/setpoint") and header_stamp_ns(be, "/setpoint") == recs["/setpoint"][0].stamp_ns
    assert header_stamp_seq(be, "/setpoint") == (recs["/setpoint"][0].stamp_ns, 0)
    for topic, _, msg in iter_bag(tmp_path / "be"):
        _equal(msg, recs[topic][msg.seq])
    payloads = [p for topic, _, _, p, _ in iter_payloads(tmp_path / "be", ReadState()) if topic == "/state"]
    blk = BlockDecoder().block(payloads)
    assert not blk.bulk                                        # rosbags decoded them, one by one
    np.testing.assert_array_equal(blk.col("axis_position")[:, 0], [r.axis_position[0] for r in recs["/state"]])
    a, b = analyze_run(tmp_path / "le").result, analyze_run(tmp_path / "be").result
    drop = ("bag",)
    assert {k: v for k, v in a.items() if k not in drop} == {k: v for k, v in b.items() if k not in drop}


@pytest.mark.parametrize("head", [b"\x00\x07\x00\x00", b"\x00\x03\x00\x00", b"\x01\x01\x00\x00", b"\x00"])
def test_an_unknown_encapsulation_is_refused_naming_the_topic(tmp_path, head):
    recs = _records(3)["/state"]
    ts = typestore()
    good = bytes(ts.serialize_cdr(record_to_message(ts, TOPICS["/state"], recs[0]), TOPICS["/state"]))
    bad = head + good[4:] if len(head) == 4 else head
    with pytest.raises(CdrError, match="topic '/ns/state'"):
        little_endian(bad, "/ns/state")
    with pytest.raises(CdrError, match="topic '/ns/state'"):
        header_stamp_ns(bad, "/ns/state")
    with BagWriter(tmp_path / "b", {"/ns/state": TOPICS["/state"]}, INFO) as w:
        w.write_cdr("/ns/state", recs[0].stamp_ns, good)
        w.write_cdr("/ns/state", recs[1].stamp_ns, bad)
    with pytest.raises(CdrError, match="topic '/ns/state'.*(encapsulation|header)"):
        list(iter_bag(tmp_path / "b"))
    with pytest.raises(CdrError, match="topic '/ns/state'"):
        analyze_run(tmp_path / "b")


@pytest.mark.parametrize("topic", list(TOPICS))
def test_the_field_plan_matches_the_message_definitions(topic):
    """Every record field is a message field of the same name, of the kind the .msg declares."""
    ts = typestore()
    fields = dict(ts.fielddefs[TOPICS[topic]][1])
    rec_cls = type(_records(1)[topic][0])
    plan = field_plan(rec_cls)
    assert {n for n, _ in plan} == set(fields) - {"header"}
    for name, kind in plan:
        node, args = fields[name]
        if kind is FieldKind.STRINGS:
            assert node == 4 and args[0][1][0] == "string", name
        elif kind in (FieldKind.FLOATS, FieldKind.ARRAY):
            assert node in (3, 4) and args[0][1][0] == "float64", name
        else:
            assert node == 1, name


@pytest.mark.parametrize("big_endian", [False, True])
def test_shifting_a_header_stamp_moves_it_and_nothing_else(big_endian):
    """A realtime bag read from its tick 0: the stamp moves by the run's origin, across a
    second boundary, in either byte order; every other byte stays."""
    import struct
    order = ">" if big_endian else "<"
    data = bytes([0, 0 if big_endian else 1, 0, 0]) + struct.pack(f"{order}iI", 1_700_000_000, 999_999_000) + b"rest"
    from feed_axis_sim.bag.cdr import shift_header_stamp
    out = shift_header_stamp(data, 2_000, "/state")
    assert header_stamp_ns(out, "/state") == header_stamp_ns(data, "/state") + 2_000
    assert struct.unpack_from(f"{order}iI", out, 4) == (1_700_000_001, 1_000)
    assert out[:4] == data[:4] and out[12:] == data[12:]
