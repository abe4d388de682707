"""A recorded run as a 3D view plays it: ``robot_description``, ``tf_static`` and ``tf`` from
the recorded joint positions and TCP deviations (no rclpy, no tf2_msgs: TFMessage CDR through
rosbags' typestore).

What robot_state_publisher and the suite publish live, computed from what the bag records:

* ``robot_description`` (std_msgs/String): the machine's URDF, rendered with the run's parameters,
  once at the run's first state.
* ``tf_static``: the URDF's fixed joints (the tool frame on its slide), once.
* ``tf``: the URDF's prismatic joints at the state's ``axis_position`` (the drives' feedback,
  which is what ``joint_states`` carries), and beside them ``tcp_nominal`` (the TCP of the
  setpoints) and ``tcp_actual`` = nominal + ``ros.tcp_magnification`` x deviation, both children
  of the base frame (``ros.frame_id``), at the rate of ``joint_states`` (``rates.joint_states_hz``).

The frames come from :mod:`feed_axis_sim.description.scene` (the URDF and its kinematics); this
module writes them. The topics are relative to the machine's namespace (``/tf`` for a machine in the root
namespace, ``/NS/tf`` for a namespaced one, as multi-robot setups remap tf), so a namespaced
bag holds only its own topics.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any, Callable, Protocol, Sequence, Union

import numpy as np

from feed_axis_sim.bag.cdr import header_stamp_seq
from feed_axis_sim.bag.typestore import typestore
from feed_axis_sim.basics.timebase import split_ns
from feed_axis_sim.typing import FloatArray

__all__ = ["SceneFramesLike", "SceneWriter", "scene_topics", "tf_message", "tf_cdr", "TF_TYPE", "STRING_TYPE", "Frame"]

TF_TYPE = "tf2_msgs/msg/TFMessage"
STRING_TYPE = "std_msgs/msg/String"
#: a point or vector [m]: a tuple of a record or an array of a decoded message
Vector = Union[Sequence[float], FloatArray]


def scene_topics(namespace: str = "") -> dict[str, str]:
    """Topic name -> message type of the scene topics in a bag of a machine in ``namespace``."""
    ns = namespace.rstrip("/")
    return {f"{ns}/robot_description": STRING_TYPE, f"{ns}/tf_static": TF_TYPE, f"{ns}/tf": TF_TYPE}


@dataclass(frozen=True)
class Frame:
    """One transform: ``child`` in ``parent``, translation [m] and quaternion (x, y, z, w)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


class SceneFramesLike(Protocol):
    """The frames of one machine's run, as :class:`SceneWriter` writes them
    (:class:`feed_axis_sim.description.scene.SceneFrames`)."""

    #: the machine's URDF
    urdf: str
    #: the prismatic joints, in ``ros.joint_names`` order
    joint_names: tuple[str, ...]
    #: every how many states, and deviations, a ``tf`` goes out (the joint_states rate)
    state_every: int
    deviation_every: int

    def static_frames(self) -> list[Frame]:
        """The URDF's fixed joints."""

    def joint_frames(self, positions: Vector) -> list[Frame]:
        """The prismatic joints at the axis positions [m]."""

    def tcp_frames(self, nominal: Vector, deviation: Vector) -> list[Frame]:
        """``tcp_nominal`` and ``tcp_actual``."""


def tf_message(ts: Any, stamp_ns: int, frames: Sequence[Frame]) -> Any:
    """A rosbags tf2_msgs/msg/TFMessage of ``frames``, every header at ``stamp_ns``."""
    T = ts.types
    sec, nsec = split_ns(stamp_ns)
    out = []
    for f in frames:
        header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
                                          frame_id=f.parent)
        tr = T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](*f.translation),
                                              rotation=T["geometry_msgs/msg/Quaternion"](*f.rotation))
        out.append(T["geometry_msgs/msg/TransformStamped"](header=header, child_frame_id=f.child, transform=tr))
    return T[TF_TYPE](transforms=out)


def tf_cdr(stamp_ns: int, frames: Sequence[Frame]) -> bytes:
    """tf2_msgs/msg/TFMessage of ``frames`` as CDR_LE bytes (the encapsulation header first),
    every header at ``stamp_ns``: the bytes rosbags' ``serialize_cdr`` gives for
    :func:`tf_message` (tested), written directly (about 30 times faster)."""
    sec, nsec = split_ns(stamp_ns)
    out = bytearray(b"\x00\x01\x00\x00")

    def align(n: int) -> None:
        out.extend(b"\x00" * (-(len(out) - 4) % n))      # alignment counts from the body's start

    def string(text: str) -> None:
        raw = text.encode() + b"\x00"
        align(4)
        out.extend(struct.pack("<I", len(raw)))
        out.extend(raw)

    align(4)
    out.extend(struct.pack("<I", len(frames)))
    for f in frames:
        align(4)
        out.extend(struct.pack("<iI", sec, nsec))
        string(f.parent)
        string(f.child)
        align(8)
        out.extend(struct.pack("<7d", *f.translation, *f.rotation))
    return bytes(out)


class SceneWriter:
    """Writes a run's scene topics into a bag, called once per recorded state and deviation.

    Parameters
    ----------
    frames : SceneFramesLike
        The machine's frames (:func:`feed_axis_sim.description.scene.run_scene`).
    write : callable
        ``write(topic, stamp_ns, cdr_bytes)`` (:meth:`feed_axis_sim.bag.writer.BagWriter.write_cdr`).
    namespace : str
        The machine's namespace (the scene topics are relative to it).
    """

    def __init__(self, frames: SceneFramesLike, write: Callable[[str, int, bytes], None], namespace: str = "") -> None:
        self.frames, self.write = frames, write
        self.ts = typestore()
        self.topics = scene_topics(namespace)
        ns = namespace.rstrip("/")
        self.description_topic, self.static_topic, self.tf_topic = (f"{ns}/robot_description", f"{ns}/tf_static",
                                                                     f"{ns}/tf")
        self._static_done = False
        self._state_decoder = _FieldDecoder(self.ts, "PlantState", ("axis_position",))
        self._deviation_decoder = _FieldDecoder(self.ts, "TcpDeviation", ("nominal", "deviation"))

    def _serialize(self, msg: Any, msgtype: str) -> bytes:
        data: bytes = bytes(self.ts.serialize_cdr(msg, msgtype))
        return data

    def _static(self, stamp_ns: int) -> None:
        if self._static_done:
            return
        self._static_done = True
        self.write(self.description_topic, stamp_ns,
                   self._serialize(self.ts.types[STRING_TYPE](data=self.frames.urdf), STRING_TYPE))
        self.write(self.static_topic, stamp_ns, tf_cdr(stamp_ns, self.frames.static_frames()))

    def state(self, stamp_ns: int, seq: int, axis_position: Vector) -> None:
        """A recorded state: the joints' frames at the joint_states rate (the static ones first)."""
        self._static(stamp_ns)
        if seq % self.frames.state_every == 0:
            self.write(self.tf_topic, stamp_ns, tf_cdr(stamp_ns, self.frames.joint_frames(axis_position)))

    def deviation(self, stamp_ns: int, seq: int, nominal: Vector, deviation: Vector) -> None:
        """A recorded TCP deviation: ``tcp_nominal`` and ``tcp_actual`` at the joint_states rate."""
        if seq % self.frames.deviation_every == 0:
            self.write(self.tf_topic, stamp_ns, tf_cdr(stamp_ns, self.frames.tcp_frames(nominal, deviation)))

    def record(self, topic: str, rec: Any) -> None:
        """A record of the batch schedule on its (relative) topic."""
        if topic == "state":
            self.state(rec.stamp_ns, rec.seq, rec.axis_position)
        elif topic == "tcp_deviation":
            self.deviation(rec.stamp_ns, rec.seq, rec.nominal, rec.deviation)

    def record_cdr(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """A message as the recorder received it (CDR) on its topic; only the due ones are decoded."""
        base = topic.rstrip("/").rsplit("/", 1)[-1]
        if base not in ("state", "tcp_deviation"):
            return
        head = header_stamp_seq(data, topic)
        if head is None:
            return
        seq = head[1]
        # the recorder stores what was on the wire, a foreign writer's samples too: frames come
        # only from samples of this machine's layout with finite values
        if base == "state":
            if seq % self.frames.state_every == 0 or not self._static_done:
                (pos,) = self._state_decoder(data)
                if len(pos) == len(self.frames.joint_names) and all(math.isfinite(float(p)) for p in pos):
                    self.state(stamp_ns, seq, pos)
        elif seq % self.frames.deviation_every == 0:
            nom, dev = self._deviation_decoder(data)
            if len(nom) == len(dev) == 3 and all(math.isfinite(float(v)) for v in (*nom, *dev)):
                self.deviation(stamp_ns, seq, nom, dev)


class _FieldDecoder:
    """Float64 array fields of a suite message straight from its CDR, through the project's
    column layout (:class:`~feed_axis_sim.bag.columns.CdrLayout`, rebuilt when a message's
    layout differs); rosbags' full decode where the walker cannot lay the type out."""

    def __init__(self, ts: Any, name: str, fields: tuple[str, ...]) -> None:
        from feed_axis_sim.bag.typestore import MSG_PACKAGE
        self.ts, self.msgtype, self.fields = ts, f"{MSG_PACKAGE}/msg/{name}", fields
        self.layout: Any = None

    def __call__(self, data: bytes) -> list[FloatArray]:
        from feed_axis_sim.bag.columns import CdrLayout, UnsupportedLayout
        cols = self.layout.decode([data]) if self.layout is not None else None
        if cols is None:
            try:
                self.layout = CdrLayout(self.ts, self.msgtype, data)
                cols = self.layout.decode([data])
            except UnsupportedLayout:
                cols = None
        if cols is None:
            msg = self.ts.deserialize_cdr(data, self.msgtype)
            return [np.asarray(getattr(msg, f), dtype=float) for f in self.fields]
        return [np.asarray(cols[f][0], dtype=float) for f in self.fields]
