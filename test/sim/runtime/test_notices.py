"""A node's notices: warnings logged once per key, the last KEPT for /diagnostics; rejections
counted per topic and kind; faults cleared when acknowledged."""
from __future__ import annotations

from feed_axis_sim.sim.runtime.notices import KEPT, Notices


def test_a_warning_is_logged_once_per_key_and_kept():
    n = Notices()
    assert n.warn("tunnel", "outside the tunnel")
    assert not n.warn("tunnel", "outside the tunnel")
    assert n.warn(None, "x") and n.warn(None, "x")            # no key: every time
    assert n.warnings == ["outside the tunnel"] * 2 + ["x"] * 2
    for i in range(3 * KEPT):
        n.warn(None, str(i))
    assert n.warnings == [str(i) for i in range(2 * KEPT, 3 * KEPT)]


def test_rejections_are_counted_per_topic_and_kind():
    n = Notices()
    key, text = n.reject("state", "out of sequence: seq 4, expected 3")
    n.reject("state", "out of sequence: seq 9, expected 5")
    n.reject("state", "non-finite: x")
    assert key == "rejected state (out of sequence)" and text.endswith("seq 4, expected 3")
    assert n.rejections == {"rejected state (out of sequence)": 2, "rejected state (non-finite)": 1}


def test_an_acknowledged_fault_is_cleared():
    n = Notices()
    n.fault("alarm")
    assert n.clear_fault("alarm") and not n.clear_fault("alarm") and n.faults == []
