"""The recorder as ``ros2 bag record``: any topic by name or regular expression, recorded as
raw CDR with the offered QoS of its publishers and its type hash; split by recorded time;
the bag read back by rosbags and by mcap's ROS 2 decoder; the suite's own bag player
replays run_status transient local, so a reader that joins late still receives it; a type
that is not installed is named once and skipped."""
from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
#: guards against a hang only, not timing requirements
HANG_S = 240.0


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A lockstep servo run recorded with /pose (a type foreign to the suite, from a test
    publisher, by name), /joint_states and /diagnostics (by regex), split every 0.2 s."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile

    from feed_axis_sim.nodes.interfaces import message_class
    from feed_axis_sim.nodes.qos import from_rclpy
    # found as the recorder finds a type (the package's Python module); geometry_msgs is
    # installed with the ROS wheels (scripts/requirements.txt)
    PoseStamped = message_class("geometry_msgs/msg/PoseStamped")
    out = tmp_path_factory.mktemp("any")
    rclpy.init()
    try:
        node = rclpy.create_node("pose_probe")
        pub = node.create_publisher(PoseStamped, "/pose", QoSProfile(depth=7, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        proc = subprocess.Popen(
            [sys.executable, "-m", "feed_axis_sim.cli", "launch", str(ROOT / "config/servo_axis.yaml"),
             "--duration", "0.6", "--record", str(out), "--name", "r",
             "--set", "recording.topics=[setpoint,command,state,tcp_deviation,run_status,/pose]",
             "--set", "recording.regex=^/(joint_states|diagnostics)$",
             "--set", "recording.max_bag_duration=0.2"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        k = 0
        deadline = time.monotonic() + HANG_S
        while proc.poll() is None and time.monotonic() < deadline:
            msg: Any = PoseStamped()
            msg.header.frame_id = "probe"
            msg.pose.position.x = float(k)
            msg.pose.orientation.w = 1.0
            pub.publish(msg)
            k += 1
            rclpy.spin_once(node, timeout_sec=0.02)
        offered = [from_rclpy(i.qos_profile) for i in node.get_publishers_info_by_topic("/pose")]
        if proc.poll() is None:
            proc.kill()
        _, err = proc.communicate()
        assert proc.returncode == 0, err
    finally:
        rclpy.shutdown()
    return out / "r", offered, k


def _channels(bag: Path) -> dict[str, tuple[dict, str, str]]:
    """topic -> (channel metadata, schema name, schema text) of every file (equal in all)."""
    from mcap.reader import make_reader
    seen: dict[str, tuple[dict, str, str]] = {}
    for f in sorted(bag.glob("*.mcap")):
        with open(f, "rb") as fh:
            s = make_reader(fh).get_summary()
        assert s is not None
        for ch in s.channels.values():
            sc = s.schemas[ch.schema_id]
            entry = (dict(ch.metadata), sc.name, sc.data.decode())
            assert seen.setdefault(ch.topic, entry) == entry, (f, ch.topic)
    return seen


def test_each_channel_records_its_publishers_qos_type_hash_and_commented_definition(recorded):
    from feed_axis_sim.bag.msgdefs import full_text, installed_hash
    from feed_axis_sim.bag.qos import parse_profiles, status_profile, stream_profile
    bag, pose_offered, _ = recorded
    chans = _channels(bag)
    assert {"/pose", "/joint_states", "/diagnostics", "/state", "/run_status"} <= set(chans)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    listed = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in meta["topics_with_message_count"]}
    assert meta["ros_distro"] == "kilted"
    for topic, (md, msgtype, text) in chans.items():
        profiles = parse_profiles(md["offered_qos_profiles"])
        assert profiles and profiles == parse_profiles(listed[topic]["offered_qos_profiles"]), topic
        assert md["topic_type_hash"] == listed[topic]["type_description_hash"] != "", topic
        if msgtype.startswith("tf2_msgs/"):
            continue            # the scene's tf, derived where tf2_msgs is not installed (test/bag)
        assert md["topic_type_hash"] == installed_hash(msgtype), topic
        assert text == full_text(msgtype) and "#" in text, topic        # the .msg as written
    # the test publisher's offer as the graph reports it (discovery carries no history)
    key = [(p.reliability, p.durability, p.history, p.depth) for p in pose_offered]
    assert [(p.reliability, p.durability, p.history, p.depth)
            for p in parse_profiles(chans["/pose"][0]["offered_qos_profiles"])] == key
    assert key[0][1].name == "TRANSIENT_LOCAL"
    # the suite's own streams and status, with the history the suite declares
    assert set(parse_profiles(chans["/run_status"][0]["offered_qos_profiles"])) == {status_profile()}
    assert parse_profiles(chans["/state"][0]["offered_qos_profiles"]) == [stream_profile("lockstep")]


def test_foreign_topics_read_back_with_rosbags_and_mcaps_ros2_decoder(recorded):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    from feed_axis_sim.bag.typestore import typestore
    bag, _, published = recorded
    by_rosbags: dict[str, list] = {}
    with AnyReader([bag], default_typestore=typestore()) as r:
        for c, _, raw in r.messages():
            by_rosbags.setdefault(c.topic, []).append(r.deserialize(raw, c.msgtype))
    by_mcap: dict[str, list] = {}
    for f in sorted(bag.glob("*.mcap")):
        with open(f, "rb") as fh:
            for _, ch, _, m in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                by_mcap.setdefault(ch.topic, []).append(m)
    for msgs in (by_rosbags, by_mcap):
        xs = sorted(m.pose.position.x for m in msgs["/pose"])
        # a contiguous run of what the probe published: none lost while recorded
        assert xs and xs == [float(x) for x in range(int(xs[0]), int(xs[0]) + len(xs))] and xs[-1] < published
        assert {m.header.frame_id for m in msgs["/pose"]} == {"probe"}
        assert msgs["/joint_states"] and all(list(m.name) == ["x"] and len(m.position) == 1
                                             for m in msgs["/joint_states"])
        assert any(s.name for m in msgs["/diagnostics"] for s in m.status)
        assert {t: len(v) for t, v in msgs.items()} == {t: len(v) for t, v in by_rosbags.items()}


def test_a_split_recording_loses_no_message(recorded):
    from feed_axis_sim.bag.reader import mcap_files, read_run
    bag, _, _ = recorded
    files = mcap_files(bag)
    assert [f.name for f in files] == [f"r_{i}.mcap" for i in range(len(files))] and len(files) >= 3
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert [f["path"] for f in meta["files"]] == [f.name for f in files]
    run = read_run(bag)
    assert sum(len(m) for m in run.messages.values()) == meta["message_count"] == \
        sum(f["message_count"] for f in meta["files"])
    for t in ("setpoint", "command", "state", "tcp_deviation"):
        assert [m.seq for m in run.messages[t]] == list(range(600)), t
    # analyze reads the split bag with its foreign topics
    from feed_axis_sim.analysis.analyzer import analyze_run
    res = analyze_run(bag).result
    assert res["complete"] and not res["truncated"]
    assert all(res["messages"][f"/{t}"]["received"] == 600 and res["messages"][f"/{t}"]["missing"] == 0
               for t in ("setpoint", "command", "state", "tcp_deviation"))


def test_the_bag_player_replays_run_status_transient_local_to_a_late_reader(recorded):
    import rclpy
    from feed_axis_sim.msg import RunStatus

    from feed_axis_sim.bag.reader import read_run
    from feed_axis_sim.nodes.qos import status_qos
    bag, _, _ = recorded
    want = [(m.node, m.state, m.seq) for m in read_run(bag, ["/run_status"]).messages["run_status"]]
    player = subprocess.Popen([sys.executable, "-m", "feed_axis_sim.cli", "replay", str(bag), "--topics",
                               "/run_status", "--wait", "0", "--linger", "60"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    played = threading.Event()

    def watch() -> None:
        assert player.stdout is not None
        for line in player.stdout:
            if "played" in line:
                played.set()
    threading.Thread(target=watch, daemon=True).start()
    rclpy.init()
    try:
        assert played.wait(HANG_S), "the player never finished playing"
        # joins after the last message was published, while the player is still up
        node = rclpy.create_node("late_status_reader")
        got: list = []
        node.create_subscription(RunStatus, "/run_status", got.append, status_qos())
        deadline = time.monotonic() + HANG_S
        while len(got) < len(want) and time.monotonic() < deadline and player.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert sorted((m.node, m.state, m.seq) for m in got) == sorted(want)
    finally:
        rclpy.shutdown()
        player.send_signal(signal.SIGINT)
        try:
            player.wait(timeout=HANG_S)
        finally:
            if player.poll() is None:
                player.kill()


def test_a_topic_of_a_type_not_installed_is_named_once_and_skipped(tmp_path):
    import rclpy
    from rclpy.qos import QoSProfile
    from rclpy.topic_endpoint_info import TopicEndpointInfo, TopicEndpointTypeEnum

    from feed_axis_sim.nodes.recorder import Recorder
    rclpy.init(args=["--ros-args", "--params-file", str(ROOT / "config/servo_axis.yaml"),
                     "-p", f"record_dir:={tmp_path}", "-p", "run_name:=u", "-p", "recording.regex:=.*"])
    try:
        node = Recorder()
        foreign = [("/cell/odd", ["no_such_pkg/msg/Thing"])]
        node.get_topic_names_and_types = lambda: foreign          # type: ignore[method-assign]
        info = TopicEndpointInfo(node_name="cell", node_namespace="/", topic_type="no_such_pkg/msg/Thing",
                                 endpoint_type=TopicEndpointTypeEnum.PUBLISHER, qos_profile=QoSProfile(depth=1))
        node.get_publishers_info_by_topic = lambda topic: [info]  # type: ignore[method-assign]
        for _ in range(3):                      # polled again and again: named once
            node.discover()
        assert list(node.skipped) == ["/cell/odd"] and "/cell/odd" not in node.recorded
        named = [w for w in node.warnings if "/cell/odd" in w]
        assert len(named) == 1 and "no_such_pkg/msg/Thing" in named[0]
        assert node.node_report()["skipped"]["/cell/odd"]
        node.destroy_node()
    finally:
        rclpy.shutdown()
    # no run came and nothing but the handshake was recorded: the bag is removed, its name free
    assert not (tmp_path / "u").exists()
