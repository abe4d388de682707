"""Every reader of the project reads a bag through the one stream reader: messages logged out
of time order come back in log-time order (ties in recording order) however the chunks fall,
and a bag whose writer was killed is read by the time-ordered readers (read_run, iter_raw,
the bag's topics) exactly as far as analyze reads it."""
from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest

from feed_axis_sim.analysis.analyzer import analyze_run
from feed_axis_sim.bag.reader import ReadState, iter_mcap_raw, iter_raw, read_run, survey, topic_types
from feed_axis_sim.bag.typestore import MSG_PACKAGE
from feed_axis_sim.bag.writer import BagWriter
from feed_axis_sim.basics.records import StateSample

STATE = f"{MSG_PACKAGE}/msg/PlantState"
SETPOINT = f"{MSG_PACKAGE}/msg/AxisSetpoint"
INFO = {"feed_axis_sim.machine": "servo_axis", "feed_axis_sim.clock_mode": "realtime"}


def _state(seq: int, stamp_ns: int) -> StateSample:
    a = np.full(1, 1e-3 * seq)
    return StateSample(stamp_ns, seq, "servo_axis", np.arange(5.0) + seq, a, a, a, a, a, a, a, a)


def _late_arrivals(n: int, seed: int, topics: tuple[str, ...] = ("/a", "/b")) -> list[tuple[str, int, int]]:
    """(topic, seq, log time [ns]) in the order a recorder receives them: streams at 1 kHz,
    each sample delayed by up to 40 ticks, some at the same log time as another."""
    rng = random.Random(seed)
    out = [(topic, k, k * 1_000_000) for k in range(n) for topic in topics]
    arrival = [(t + rng.randrange(0, 40) * 1_000_000, i) for i, (_, _, t) in enumerate(out)]
    return [out[i] for _, i in sorted(arrival)]


def _write(path: Path, msgs: list[tuple[str, int, int]], chunk: int, split: float = 0.0) -> BagWriter:
    w = BagWriter(path, {t: STATE for t in dict.fromkeys(m[0] for m in msgs)}, INFO, flush_interval=3600.0,
                  max_bag_duration=split)
    for i, (topic, seq, t) in enumerate(msgs):
        w.write_record(topic, _state(seq, t))
        if (i + 1) % chunk == 0:
            w.flush()
    return w


@pytest.mark.parametrize("chunk", [1, 7, 64, 10_000])
def test_messages_come_back_in_log_time_order_ties_in_recording_order(tmp_path, chunk):
    msgs = _late_arrivals(400, seed=chunk)
    _write(tmp_path / "b", msgs, chunk).close()
    want = sorted(range(len(msgs)), key=lambda i: msgs[i][2])        # stable: ties keep their order
    got = [(topic, t) for topic, _, t, _ in iter_raw(tmp_path / "b")]
    assert got == [(msgs[i][0], msgs[i][2]) for i in want]
    file_order = [(topic, t) for topic, _, t, _ in iter_mcap_raw(tmp_path / "b")]
    assert file_order == [(topic, t) for topic, _, t in msgs] != got        # the file is out of order
    run = read_run(tmp_path / "b")
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in run.messages["a"]] == \
        [t for topic, _, t in sorted((m for m in msgs if m[0] == "/a"), key=lambda m: m[2])]


def test_a_split_bag_comes_back_in_log_time_order_across_its_files(tmp_path):
    msgs = _late_arrivals(600, seed=3)
    _write(tmp_path / "s", msgs, 50, split=0.1).close()
    assert survey(tmp_path / "s").files >= 5
    got = [t for _, _, t, _ in iter_raw(tmp_path / "s", ["/b"])]
    assert got == sorted(t for topic, _, t in msgs if topic == "/b")


def test_a_killed_recording_reads_through_every_reader_as_far_as_analyze_reads_it(tmp_path):
    msgs = _late_arrivals(600, seed=5, topics=("/state",))
    w = _write(tmp_path / "k", msgs[:500], 100)
    closed = w.mcap_path.stat().st_size                      # five chunks on disk
    for topic, seq, t in msgs[500:]:
        w.write_record(topic, _state(seq, t))
    w.flush()
    data = w.mcap_path.read_bytes()
    # the writer dies while its sixth chunk is written: no summary, no footer, no metadata.yaml
    killed = tmp_path / "killed"
    killed.mkdir()
    (killed / "killed.mcap").write_bytes(data[:(closed + len(data)) // 2])
    (killed / "custom_data.yaml").write_text((tmp_path / "k" / "custom_data.yaml").read_text())
    state = ReadState()
    stream = list(iter_mcap_raw(killed, state))
    assert not state.complete and state.error and len(stream) < len(msgs)
    assert len(stream) == 500                                # the five complete chunks
    res = analyze_run(killed).result
    assert res["truncated"] and res["messages"]["/state"]["received"] == 500
    assert topic_types(killed) == {"/state": STATE}
    assert set(survey(killed).qos()) == {"/state"}
    timed = list(iter_raw(killed))
    assert sorted(timed, key=lambda m: (m[0], m[2])) == sorted(stream, key=lambda m: (m[0], m[2]))
    assert [m[2] for m in timed] == sorted(m[2] for m in stream)
    run = read_run(killed)
    assert run.info == INFO and sum(len(v) for v in run.messages.values()) == 500
    w.close()


def test_the_survey_gives_each_topic_its_type_and_recorded_profiles(tmp_path):
    from feed_axis_sim.bag.qos import status_profile, stream_profile
    from feed_axis_sim.basics.records import SetpointSample
    qos = {"/state": [stream_profile("realtime", 5)], "/setpoint": [status_profile(), status_profile()]}
    with BagWriter(tmp_path / "b", {"/state": STATE, "/setpoint": SETPOINT}, INFO, qos=qos) as w:
        for k in range(5):
            w.write_record("/setpoint", SetpointSample(k * 1000, k, ("x",), (0.1 * k,), (0.0,), (0.0,)))
            w.write_record("/state", _state(k, k * 1000))
    s = survey(tmp_path / "b")
    assert s.complete and not s.error and s.topics == {"/state": STATE, "/setpoint": SETPOINT}
    assert s.qos() == qos
