"""QoS profiles in a bag: rosbag2's YAML form, and the suite's own profiles without rclpy.

rosbag2 (metadata version 9) writes a topic's ``offered_qos_profiles`` as a list of mappings
with the policies as lower-case names (``rosbag2_storage/src/rosbag2_storage/qos.cpp``):

    - history: keep_last
      depth: 10
      reliability: reliable
      durability: transient_local
      deadline: {sec: 9223372036, nsec: 854775807}
      lifespan: {sec: 9223372036, nsec: 854775807}
      liveliness: automatic
      liveliness_lease_duration: {sec: 9223372036, nsec: 854775807}
      avoid_ros_namespace_conventions: false

the same list as YAML text in each MCAP channel's metadata (``offered_qos_profiles``) and
as a YAML list in metadata.yaml's ``topics_with_message_count``. Profiles are rosbags'
:class:`~rosbags.interfaces.Qos`; version 8's integer policies are read too
(:func:`parse_profiles`, rosbags' ``parse_qos``).
"""
from __future__ import annotations

from typing import Any, Sequence

import yaml
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos

from feed_axis_sim.bag.errors import BagError

__all__ = ["Qos", "QosHistory", "INFINITE", "profile", "stream_profile", "status_profile", "derived_profile", "profiles_yaml", "profiles_list",
           "parse_profiles", "playback_profile"]

#: RMW_DURATION_INFINITE as rmw reports it (and rosbag2 records it): INT64_MAX ns
INFINITE = QosTime(9223372036, 854775807)
#: rmw_qos_profile_default's depth, rosbag2's history for playback
DEFAULT_DEPTH = 10


def profile(history: str, depth: int, reliability: str, durability: str) -> Qos:
    """A profile with the given policies (names as rosbag2 writes them) and the rest at rmw's
    defaults: deadline, lifespan and lease infinite, liveliness automatic."""
    try:
        return Qos(QosHistory[history.upper()], int(depth), QosReliability[reliability.upper()],
                   QosDurability[durability.upper()], INFINITE, INFINITE, QosLiveliness.AUTOMATIC, INFINITE, False)
    except KeyError as err:
        raise BagError(f"unknown QoS policy value {err}") from None


def stream_profile(mode: str, depth: int = DEFAULT_DEPTH) -> Qos:
    """The suite's stream publishers: lockstep (and batch) reliable, keep-all; realtime best
    effort, keep-last ``depth`` (what :func:`feed_axis_sim.nodes.qos.stream_qos` builds)."""
    if mode == "realtime":
        return profile("keep_last", depth, "best_effort", "volatile")
    return profile("keep_all", 0, "reliable", "volatile")


def status_profile() -> Qos:
    """run_status: reliable, transient local, keep-all (a late reader gets every status)."""
    return profile("keep_all", 0, "reliable", "transient_local")


def derived_profile(topic: str) -> Qos:
    """The profile a topic the bag layer derives (:mod:`feed_axis_sim.bag.scene`) is recorded
    with: what its live publishers offer, robot_state_publisher's ``robot_description`` and
    ``tf_static`` (reliable, transient local, keep-last 1) and tf2's ``tf`` broadcaster
    (reliable, volatile, keep-last 100); a stream's otherwise."""
    base = topic.rstrip("/").rsplit("/", 1)[-1]
    if base in ("robot_description", "tf_static"):
        return profile("keep_last", 1, "reliable", "transient_local")
    if base == "tf":
        return profile("keep_last", 100, "reliable", "volatile")
    return stream_profile("lockstep")


def profiles_list(profiles: Sequence[Qos]) -> list[dict[str, Any]]:
    """metadata.yaml's form (version 9): a list of mappings."""
    return [dict(d) for d in dump_qos_v9(list(profiles))]


def profiles_yaml(profiles: Sequence[Qos]) -> str:
    """The MCAP channel metadata's form: the version 9 list as YAML text ("[]" when empty, as
    yaml-cpp dumps an empty sequence)."""
    if not profiles:
        return "[]"
    return yaml.safe_dump(profiles_list(profiles), sort_keys=False, default_flow_style=False).rstrip("\n")


def parse_profiles(value: str | list[Any] | None) -> list[Qos]:
    """Profiles from either form (YAML text or list; version 8 integers or version 9 names).

    Raises
    ------
    BagError
        Text that is not YAML or a mapping without a policy.
    """
    if not value:
        return []
    try:
        return list(parse_qos(value))
    except Exception as err:  # noqa: BLE001 - rosbags' ReaderError, a missing key
        raise BagError(f"cannot parse offered_qos_profiles: {err}") from err


def playback_profile(profiles: Sequence[Qos]) -> Qos | None:
    """The profile to replay a topic with, from its recorded offers (rosbag2's
    ``adapt_offer_to_recorded_offers``): the recorded reliability, durability, deadline and
    liveliness when every offer agrees on them, else None (the player's default).

    The history is the recorded one where it is known; DDS discovery does not carry it (rmw
    reports ``unknown``, depth 0), and then a reliable offer is replayed keep-all, so the
    player never drops a message a reliable reader would have received (rosbag2 replays
    keep-last 10 there), a best-effort one keep-last 10.
    """
    if not profiles:
        return None
    ref = profiles[0]
    key = (ref.reliability, ref.durability, ref.deadline, ref.liveliness, ref.liveliness_lease_duration)
    if any((p.reliability, p.durability, p.deadline, p.liveliness, p.liveliness_lease_duration) != key
           for p in profiles[1:]):
        return None
    histories = {(p.history, p.depth) for p in profiles}
    known = [h for h in histories if h[0] in (QosHistory.KEEP_ALL, QosHistory.KEEP_LAST)]
    if len(known) == 1 and len(histories) == 1:
        history, depth = known[0]
    elif ref.reliability == QosReliability.RELIABLE:
        history, depth = QosHistory.KEEP_ALL, 0
    else:
        history, depth = QosHistory.KEEP_LAST, DEFAULT_DEPTH
    return ref._replace(history=history, depth=depth)
