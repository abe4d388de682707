"""tcp_deviation_monitor's TCP frames (nodes/scene.py) where tf2_msgs is installed, against a
stand-in tf2_msgs (no wheel of it here) and a stand-in node: which samples, which frames."""
from __future__ import annotations

import sys
import types
from pathlib import Path

import pytest

from feed_axis_sim.params import load_run_config
from feed_axis_sim.basics.records import DeviationSample

ROOT = Path(__file__).resolve().parents[2]


class _TFMessage:
    def __init__(self, transforms: list) -> None:
        self.transforms = transforms


class _Node:
    def __init__(self) -> None:
        self.cfg = load_run_config(ROOT / "config" / "gantry.yaml")
        self.rates = self.cfg.rates
        self.published: list = []
        self.topics: list = []
        self.lines: list = []

    def create_publisher(self, msg_type, topic, qos):
        self.topics.append((msg_type, topic))
        return types.SimpleNamespace(publish=self.published.append)

    def get_logger(self):
        return types.SimpleNamespace(info=self.lines.append, warning=self.lines.append)


def _sample(seq: int) -> DeviationSample:
    z = (0.0, 0.0, 0.0)
    return DeviationSample(seq * 1_000_000, seq, (0.4, -0.455, -0.556), z, (2e-6, -1e-6, 3e-6), z, z, z, z, 2e-5, False)


def test_the_tcp_frames_go_on_tf_at_the_joint_states_rate_where_tf2_msgs_is_installed(monkeypatch):
    pytest.importorskip("geometry_msgs.msg")
    mod = types.ModuleType("tf2_msgs.msg")
    mod.TFMessage = _TFMessage
    monkeypatch.setitem(sys.modules, "tf2_msgs", types.ModuleType("tf2_msgs"))
    monkeypatch.setitem(sys.modules, "tf2_msgs.msg", mod)
    from feed_axis_sim.nodes.scene import TcpFramePublisher
    node = _Node()
    pub = TcpFramePublisher(node)
    assert node.topics == [(_TFMessage, "tf")]
    for seq in range(25):
        pub.publish(_sample(seq))
    # monitor 1 kHz, joint_states 100 Hz: ticks 0, 10, 20
    assert len(node.published) == 3
    t = {x.child_frame_id: x for x in node.published[1].transforms}
    assert set(t) == {"tcp_nominal", "tcp_actual"} and all(x.header.frame_id == "machine" for x in t.values())
    assert (t["tcp_nominal"].header.stamp.sec, t["tcp_nominal"].header.stamp.nanosec) == (0, 10_000_000)
    nom, act = t["tcp_nominal"].transform.translation, t["tcp_actual"].transform.translation
    assert (nom.x, nom.y, nom.z) == (0.4, -0.455, -0.556)
    assert (act.x - nom.x, act.y - nom.y, act.z - nom.z) == pytest.approx((2e-3, -1e-3, 3e-3))   # x1000
    assert t["tcp_actual"].transform.rotation.w == 1.0


def test_without_tf2_msgs_the_monitor_says_so_once_and_publishes_no_frames(monkeypatch):
    monkeypatch.setitem(sys.modules, "tf2_msgs", None)        # import fails as where it is not installed
    from feed_axis_sim.nodes.scene import TcpFramePublisher
    node = _Node()
    pub = TcpFramePublisher(node)
    pub.publish(_sample(0))
    assert node.topics == [] and node.published == []
    assert node.lines == ["tf2_msgs is not installed: tcp_nominal and tcp_actual are not published on tf "
                          "(a recorded bag carries them)"]
