"""Split bags, as ``ros2 bag record --max-bag-size/--max-bag-duration`` writes them: files
``<bag>_<n>.mcap`` each readable on its own (its schemas and channels, summary, footer),
no message lost or doubled at a split, metadata.yaml listing every file; the project's
readers (read_run, the stream reader, analyze, compare, repair) read them as one bag."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from feed_axis_sim.analysis.analyzer import analyze_run
from feed_axis_sim.analysis.compare import compare
from feed_axis_sim.bag.reader import ReadState, iter_mcap_raw, mcap_files, read_run
from feed_axis_sim.bag.typestore import MSG_PACKAGE
from feed_axis_sim.bag.writer import BagWriter, repair
from feed_axis_sim.params import load_run_config
from feed_axis_sim.sim.batch import simulate
from feed_axis_sim.basics.records import StateSample

ROOT = Path(__file__).resolve().parents[2]
STATE = f"{MSG_PACKAGE}/msg/PlantState"


def _state(k: int) -> StateSample:
    a = np.full(1, 1e-3 * k)
    return StateSample(k * 1_000_000, k, "servo_axis", np.arange(5.0) + k, a, a, a, a, a, a, a, a)


def _decoded(f: Path) -> list[tuple[str, int]]:
    """(topic, seq) of every message of one file, decoded by mcap's ROS 2 decoder alone."""
    with open(f, "rb") as fh:
        return [(ch.topic, int(m.seq)) for _, ch, _, m in
                make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]


def _meta(bag: Path) -> dict:
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_a_bag_split_by_size_keeps_every_file_near_the_limit_and_every_message(tmp_path):
    limit = 200_000
    n = 3000
    with BagWriter(tmp_path / "s", {"/state": STATE}, {}, max_bag_size=limit, flush_interval=3600.0) as w:
        for k in range(n):
            w.write_record("/state", _state(k))
    files = mcap_files(tmp_path / "s")
    assert [f.name for f in files] == [f"s_{i}.mcap" for i in range(len(files))] and len(files) >= 3
    sizes = [f.stat().st_size for f in files]
    # split once a file holds the limit: every file but the last reaches it, by less than a
    # message plus the file's summary
    assert all(limit <= s < limit + 20_000 for s in sizes[:-1]), sizes
    assert sizes[-1] < limit + 20_000
    seqs = [s for f in files for _, s in _decoded(f)]
    assert seqs == list(range(n))               # each file alone; in order, none lost, none twice
    meta = _meta(tmp_path / "s")
    assert meta["relative_file_paths"] == [f.name for f in files]
    assert [f["path"] for f in meta["files"]] == [f.name for f in files]
    assert [f["message_count"] for f in meta["files"]] == [len(_decoded(f)) for f in files]
    assert meta["message_count"] == n


def test_a_bag_split_by_duration_starts_a_file_at_the_first_message_past_the_limit(tmp_path):
    with BagWriter(tmp_path / "d", {"/state": STATE}, {}, max_bag_duration=0.25) as w:
        for k in range(1000):                   # 1 s at 1 kHz
            w.write_record("/state", _state(k))
    meta = _meta(tmp_path / "d")
    starts = [f["starting_time"]["nanoseconds_since_epoch"] for f in meta["files"]]
    spans = [f["duration"]["nanoseconds"] for f in meta["files"]]
    assert starts == [0, 250_000_000, 500_000_000, 750_000_000]
    assert spans == [249_000_000] * 4
    assert [f["message_count"] for f in meta["files"]] == [250] * 4


def test_a_topic_lagging_behind_the_others_does_not_split_the_bag(tmp_path):
    # as the recorder hears a lockstep run: a niced listener's stream 150 ms of run time
    # behind the plant's; the split follows the newest log time, one file per 0.2 s of it
    with BagWriter(tmp_path / "l", {"/state": STATE, "/late": STATE}, {}, max_bag_duration=0.2) as w:
        for k in range(1000):
            w.write_record("/state", _state(k))
            if k >= 150:
                w.write_record("/late", _state(k - 150))
    meta = _meta(tmp_path / "l")
    assert len(meta["files"]) == 5, [f["starting_time"] for f in meta["files"]]
    assert sum(f["message_count"] for f in meta["files"]) == 1000 + 850

def test_the_projects_readers_read_a_split_run_as_the_whole_one(tmp_path):
    cfg = load_run_config(ROOT / "config" / "servo_axis.yaml").with_overrides(duration=0.3)
    simulate(cfg, record=tmp_path / "whole")
    split = cfg.with_overrides(recording={**cfg.sections["recording"], "max_bag_duration": 0.1})
    simulate(split, record=tmp_path / "split")
    assert len(mcap_files(tmp_path / "split")) == 3
    a, b = read_run(tmp_path / "whole"), read_run(tmp_path / "split")
    assert {t: len(m) for t, m in a.messages.items()} == {t: len(m) for t, m in b.messages.items()}
    assert [m.seq for m in b.messages["state"]] == list(range(300))
    res = compare(tmp_path / "whole", tmp_path / "split")
    assert not res["exceeds"] and not res["samples_differ"]
    ra, rb = analyze_run(tmp_path / "whole").result, analyze_run(tmp_path / "split").result
    assert rb["complete"] and not rb["truncated"]
    for key in ("following_error", "tcp_deviation", "energy", "samples"):
        assert ra[key] == rb[key], key


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_a_split_bag_killed_mid_file_keeps_its_closed_files_and_repairs(tmp_path, compression):
    bag = tmp_path / "k"
    w = BagWriter(bag, {"/state": STATE}, {"feed_axis_sim.machine": "servo_axis"}, compression=compression,
                  max_bag_duration=0.1, flush_interval=3600.0)
    for k in range(250):
        w.write_record("/state", _state(k))
    w.flush()                                    # the open file's chunk on disk, no summary, no footer
    for k in range(250, 260):
        w.write_record("/state", _state(k))      # still in the open chunk: lost with the writer
    # the writer dies here: no metadata.yaml, the third file without its end
    assert not (bag / "metadata.yaml").exists() and len(mcap_files(bag)) == 3
    state = ReadState()
    seqs = [int(t // 1_000_000) for _, _, t, _ in iter_mcap_raw(bag, state)]
    assert seqs == list(range(250)) and not state.complete and state.error.startswith("k_2.mcap")
    res = analyze_run(bag).result
    assert res["truncated"] and res["samples"]["state"] == 250
    dst, counts, why = repair(bag)
    assert counts == {"/state": 250} and why
    assert [m.seq for m in read_run(dst).messages["state"]] == list(range(250))
    assert read_run(dst).machine == "servo_axis"
