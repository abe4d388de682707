"""The recording's topic filter as ros2 bag record's --topics, --regex and --exclude-regex
select: a regular expression matches anywhere in the name, exclusion wins over a name,
hidden topics only by name; the suite's streams a producer waits for the recorder on."""
from __future__ import annotations

from pathlib import Path

import pytest

from feed_axis_sim.bag.selection import TopicSelection, records_at_start, resolve
from feed_axis_sim.params import ParameterError, RecordingParams, load_run_config

ROOT = Path(__file__).resolve().parents[2]


def test_names_resolve_in_the_namespace_and_absolute_ones_stay():
    assert resolve("state", "/m1") == "/m1/state" and resolve("state", "") == "/state"
    assert resolve("/diagnostics", "/m1") == "/diagnostics"


def test_regex_matches_anywhere_exclusion_wins_and_hidden_topics_need_a_name():
    rec = RecordingParams(topics=("state", "/_hidden/x"), regex="joint", exclude_regex="^/m1/state$|cmd")
    sel = TopicSelection.from_params(rec, "/m1")
    assert sel.selects("/m1/joint_states") and sel.selects("/cell/joint_trajectory")
    assert not sel.selects("/m1/state")                 # named, but excluded
    assert not sel.selects("/joint_cmd")                # matched, but excluded
    assert sel.selects("/_hidden/x") and not sel.selects("/_private/joint")
    assert not sel.selects("/tf") and sel.open_ended
    assert not TopicSelection(("/a",)).open_ended


def test_a_producer_waits_for_the_recorder_only_on_a_stream_recorded_from_the_start():
    rec = RecordingParams(exclude_regex="tcp_")
    assert records_at_start(rec, "state", "") and not records_at_start(rec, "tcp_deviation", "")
    assert not records_at_start(RecordingParams(topics=("state",), regex="command"), "command", "")


def test_a_pattern_that_is_no_regular_expression_is_refused():
    with pytest.raises(ParameterError, match="recording.regex"):
        RecordingParams(regex="(")


def test_a_batch_run_records_the_streams_the_selection_takes():
    from feed_axis_sim.sim.batch import bag_topics
    from feed_axis_sim.sim.machines import build_machine
    cfg = load_run_config(ROOT / "config" / "servo_axis.yaml")
    rec = cfg.sections["recording"]
    only = cfg.with_overrides(recording={**rec, "topics": ["state"], "regex": "^/(command|run_status)$",
                                         "exclude_regex": "run_"})
    assert list(bag_topics(build_machine(only))) == ["/state", "/command"]
