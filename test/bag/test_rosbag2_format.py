"""The bag as rosbag2 and Foxglove read it, without DDS: each channel's offered QoS profiles
in rosbag2's YAML (rosbag2_storage/src/rosbag2_storage/qos.cpp, metadata version 9) and its
type hash (rosbag2_storage_mcap create_topic), metadata.yaml listing both with ros_distro,
schemas as rosbag2_cpp's LocalMessageDefinitionSource builds them (the installed .msg text,
comments included, dependencies after the ``====`` MSG: lines)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosHistory, QosReliability
from rosbags.typesys import get_types_from_msg

from feed_axis_sim.bag.msgdefs import DELIMITER, UnknownType, full_text, installed_hash, msg_file
from feed_axis_sim.bag.qos import (INFINITE, derived_profile, parse_profiles, playback_profile, profile, profiles_yaml,
                                   status_profile, stream_profile)
from feed_axis_sim.bag.typestore import MSG_PACKAGE, typestore
from feed_axis_sim.bag.writer import BagWriter, ros_distro

ROOT = Path(__file__).resolve().parents[2]


def test_qos_profiles_are_written_in_rosbag2s_version_9_yaml():
    text = profiles_yaml([status_profile()])
    item = yaml.safe_load(text)[0]
    # the keys in rosbag2's order, policies as rmw_qos_*_policy_to_str names them
    assert list(item) == ["history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
                          "liveliness_lease_duration", "avoid_ros_namespace_conventions"]
    assert (item["history"], item["reliability"], item["durability"], item["liveliness"]) == \
        ("keep_all", "reliable", "transient_local", "automatic")
    assert item["deadline"] == {"sec": 9223372036, "nsec": 854775807}       # RMW_DURATION_INFINITE
    assert parse_profiles(text) == [status_profile()]
    assert profiles_yaml([]) == "[]" and parse_profiles("[]") == []


def test_version_8_integer_policies_parse_to_the_same_profile():
    v8 = ("- history: 1\n  depth: 7\n  reliability: 2\n  durability: 1\n  deadline: {sec: 0, nsec: 0}\n"
          "  lifespan: {sec: 0, nsec: 0}\n  liveliness: 1\n  liveliness_lease_duration: {sec: 0, nsec: 0}\n"
          "  avoid_ros_namespace_conventions: false\n")
    (p,) = parse_profiles(v8)
    assert (p.history, p.depth, p.reliability, p.durability) == \
        (QosHistory.KEEP_LAST, 7, QosReliability.BEST_EFFORT, QosDurability.TRANSIENT_LOCAL)


def test_playback_keeps_the_recorded_policies_and_a_loss_free_history_where_discovery_gave_none():
    unknown = profile("unknown", 0, "reliable", "transient_local")
    p = playback_profile([unknown, unknown])
    assert p is not None and (p.reliability, p.durability, p.history) == \
        (QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, QosHistory.KEEP_ALL)
    be = playback_profile([profile("unknown", 0, "best_effort", "volatile")])
    assert be is not None and (be.history, be.depth) == (QosHistory.KEEP_LAST, 10)
    assert playback_profile([stream_profile("realtime", 5)]) == stream_profile("realtime", 5)
    # offers that disagree on a policy that matters: no adapted profile (rosbag2 falls back too)
    assert playback_profile([stream_profile("lockstep"), stream_profile("realtime")]) is None
    assert playback_profile([]) is None


def test_a_schema_is_the_installed_msg_text_with_its_dependencies_as_rosbag2_writes_it():
    text = full_text("geometry_msgs/msg/PoseStamped")
    own = msg_file("geometry_msgs/msg/PoseStamped").read_text()
    assert text.startswith(own)                 # as written, comments included
    parts = text.split("\n" + DELIMITER)
    names = [p.split("\n", 1)[0] for p in parts[1:]]
    # depth first, each dependency once, sorted per file (std::set)
    assert names == ["MSG: geometry_msgs/Pose", "MSG: geometry_msgs/Point", "MSG: geometry_msgs/Quaternion",
                     "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    assert parts[4].split("\n", 1)[1] == msg_file("std_msgs/msg/Header").read_text()
    # both decoders of the ROS world parse it
    types = get_types_from_msg(text, "geometry_msgs/msg/PoseStamped")
    assert "geometry_msgs/msg/Quaternion" in types
    with pytest.raises(UnknownType):
        full_text("no_such_pkg/msg/Nothing")


def test_the_installed_hash_is_rosidls():
    f = msg_file("geometry_msgs/msg/PoseStamped", ".json")
    want = next(h["hash_string"] for h in json.loads(f.read_text())["type_hashes"]
                if h["type_name"] == "geometry_msgs/msg/PoseStamped")
    assert installed_hash("geometry_msgs/msg/PoseStamped") == want and want.startswith("RIHS01_")
    # rosbags computes the same hash from the definition
    assert typestore().hash_rihs01("geometry_msgs/msg/PoseStamped") == want


def test_the_ros_distro_is_the_installed_ones(monkeypatch):
    ros_distro.cache_clear()
    monkeypatch.delenv("ROS_DISTRO", raising=False)
    assert ros_distro() == "kilted"             # from the ros-kilted-rclpy wheel
    ros_distro.cache_clear()
    monkeypatch.setenv("ROS_DISTRO", "rolling")
    assert ros_distro() == "rolling"
    ros_distro.cache_clear()


def test_a_batch_bag_carries_qos_hash_and_commented_schemas_as_rosbag2_and_foxglove_read_them(tmp_path):
    from feed_axis_sim.params import load_run_config
    from feed_axis_sim.sim.batch import simulate
    cfg = load_run_config(ROOT / "config" / "servo_axis.yaml").with_overrides(duration=0.05)
    simulate(cfg, record=tmp_path / "b")
    own = {"/run_status": status_profile()}
    meta = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["ros_distro"] == "kilted"
    listed = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in meta["topics_with_message_count"]}
    # MCAP as Foxglove and rosbag2_storage_mcap read it: channel metadata and schema per channel
    with open(tmp_path / "b" / "b.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    assert {"/state", "/setpoint", "/command", "/tcp_deviation"} <= {c.topic for c in summary.channels.values()}
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        # the streams as the suite's lockstep publishers offer them, the derived scene topics
        # as their live publishers do (robot_description and tf_static latched)
        want = own.get(ch.topic, derived_profile(ch.topic))
        assert parse_profiles(ch.metadata["offered_qos_profiles"]) == [want], ch.topic
        assert parse_profiles(listed[ch.topic]["offered_qos_profiles"]) == [want], ch.topic
        assert ch.metadata["topic_type_hash"] == listed[ch.topic]["type_description_hash"] != ""
        text = schema.data.decode()
        try:
            installed = full_text(schema.name)
        except UnknownType:     # tf2_msgs where it is not installed: rosbags' definition and hash
            assert text == typestore().generate_msgdef(schema.name, ros_version=2)[0], schema.name
            assert ch.metadata["topic_type_hash"] == typestore().hash_rihs01(schema.name)
            continue
        assert ch.metadata["topic_type_hash"] == installed_hash(schema.name), ch.topic
        assert text == installed and text.startswith("#"), schema.name   # the .msg's comments
    assert "# [m] nominal TCP from the setpoints" in full_text(f"{MSG_PACKAGE}/msg/TcpDeviation")
    # rosbags (as rosbag2 does) takes the profiles from metadata.yaml
    with AnyReader([tmp_path / "b"], default_typestore=typestore()) as r:
        for c in r.connections:
            assert list(c.ext.offered_qos_profiles) == [own.get(c.topic, derived_profile(c.topic))]


def test_topics_declared_while_writing_get_their_channel_in_every_file(tmp_path):
    ts = typestore()
    pose = ts.types["geometry_msgs/msg/PoseStamped"]
    with BagWriter(tmp_path / "b", {}, {}, max_bag_duration=0.01) as w:
        for k in range(30):
            if k == 5:
                w.add_topic("/pose", "geometry_msgs/msg/PoseStamped", [profile("keep_last", 7, "reliable",
                                                                               "transient_local")])
            if k >= 5:
                msg = pose(header=ts.types["std_msgs/msg/Header"](
                    stamp=ts.types["builtin_interfaces/msg/Time"](sec=0, nanosec=k * 1_000_000), frame_id="m"),
                    pose=ts.types["geometry_msgs/msg/Pose"](
                        position=ts.types["geometry_msgs/msg/Point"](x=float(k), y=0.0, z=0.0),
                        orientation=ts.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
                w.write_cdr("/pose", k * 1_000_000, ts.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"))
    files = sorted((tmp_path / "b").glob("*.mcap"))
    assert len(files) == 3
    from mcap_ros2.decoder import DecoderFactory
    xs = []
    for f in files:                             # each file alone, by mcap's ROS 2 decoder
        with open(f, "rb") as fh:
            xs += [m.pose.position.x for _, _, _, m in
                   make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    assert xs == [float(k) for k in range(5, 30)]
    for f in files:
        with open(f, "rb") as fh:
            s = make_reader(fh).get_summary()
        assert s is not None
        (ch,) = s.channels.values()
        assert parse_profiles(ch.metadata["offered_qos_profiles"])[0].depth == 7
    assert INFINITE.sec == 9223372036


def test_the_derived_scene_topics_are_recorded_as_their_live_publishers_offer_them():
    from feed_axis_sim.bag.qos import profile
    latched = profile("keep_last", 1, "reliable", "transient_local")
    assert derived_profile("/m1/robot_description") == derived_profile("/tf_static") == latched
    assert derived_profile("/tf") == profile("keep_last", 100, "reliable", "volatile")
    assert derived_profile("/state") == stream_profile("lockstep")


def test_the_run_info_reads_back_a_joint_named_y_as_a_string():
    """custom_data's parameters through the ROS YAML reader: `y` is a boolean in ROS's YAML
    unless quoted, so the writer quotes it (the gantry's joints are x, y, z)."""
    from feed_axis_sim.bag.writer import run_info
    from feed_axis_sim.basics.rosyaml import load_ros_yaml
    info = run_info("gantry", "batch", {"ros": {"joint_names": ["x", "y", "z"], "flag": True}}, {"control_hz": 1000})
    assert load_ros_yaml(info["feed_axis_sim.parameters"]) == {"ros": {"joint_names": ["x", "y", "z"], "flag": True}}


def test_an_older_bags_interface_names_map_to_the_installed_package():
    """Bags written while the interfaces were the package feed_axis_msgs name their types so;
    the readers and the player take them as feed_axis_sim's (the same .msg definitions)."""
    from feed_axis_sim.bag.typestore import current_type, typestore
    assert current_type("feed_axis_msgs/msg/PlantState") == "feed_axis_sim/msg/PlantState"
    assert current_type("feed_axis_msgs/action/MoveAxes") == "feed_axis_sim/action/MoveAxes"
    assert current_type("sensor_msgs/msg/JointState") == "sensor_msgs/msg/JointState"
    assert current_type("feed_axis_sim/msg/PlantState") in typestore().types
    pytest.importorskip("rclpy")
    from feed_axis_sim.msg import PlantState
    from feed_axis_sim.nodes.interfaces import message_class
    assert message_class("feed_axis_msgs/msg/PlantState") is PlantState
