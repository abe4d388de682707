"""Forward kinematics of a URDF's tree of fixed and prismatic joints (no rclpy, no URDF library).

What robot_state_publisher publishes from a description and joint positions: per joint the
transform parent link -> child link, the joint's origin followed by its motion (a prismatic
joint translates by q along its axis in the child's frame). Fixed joints go to /tf_static,
moving ones to /tf.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from feed_axis_sim.typing import FloatArray

__all__ = ["UrdfJoint", "UrdfTree", "Visual", "link_visuals", "rpy_matrix", "quaternion"]


def rpy_matrix(rpy: FloatArray) -> FloatArray:
    """Rotation matrix (3, 3) of URDF roll-pitch-yaw [rad] (fixed axes X, then Y, then Z)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def quaternion(R: FloatArray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (3, 3), w >= 0."""
    m = np.asarray(R, dtype=float)
    w = math.sqrt(max(0.0, 1.0 + m[0, 0] + m[1, 1] + m[2, 2])) / 2.0
    x = math.copysign(math.sqrt(max(0.0, 1.0 + m[0, 0] - m[1, 1] - m[2, 2])) / 2.0, m[2, 1] - m[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - m[0, 0] + m[1, 1] - m[2, 2])) / 2.0, m[0, 2] - m[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - m[0, 0] - m[1, 1] + m[2, 2])) / 2.0, m[1, 0] - m[0, 1])
    return x, y, z, w


def _vec(text: str | None, default: str = "0 0 0") -> FloatArray:
    return np.array([float(v) for v in (text or default).split()])


@dataclass(frozen=True)
class UrdfJoint:
    """A joint of the tree: its type, links, origin (xyz [m], rotation) and axis (unit)."""

    name: str
    type: str
    parent: str
    child: str
    xyz: FloatArray
    R: FloatArray
    axis: FloatArray

    def transform(self, q: float = 0.0) -> tuple[FloatArray, FloatArray]:
        """(translation (3,), rotation (3, 3)) of the child in the parent at position q [m]."""
        t = self.xyz + self.R @ (self.axis * q) if self.type == "prismatic" else self.xyz
        return t, self.R


class UrdfTree:
    """The joints of a URDF text; refuses joint types other than fixed and prismatic."""

    def __init__(self, urdf: str) -> None:
        root = ET.fromstring(urdf)
        self.links = [link.attrib["name"] for link in root.findall("link")]
        self.joints: list[UrdfJoint] = []
        for j in root.findall("joint"):
            kind = j.attrib["type"]
            if kind not in ("fixed", "prismatic"):
                raise ValueError(f"joint '{j.attrib['name']}': type {kind} (only fixed and prismatic are described)")
            origin = j.find("origin")
            axis = j.find("axis")
            a = _vec(axis.attrib.get("xyz") if axis is not None else None, "1 0 0")
            self.joints.append(UrdfJoint(
                j.attrib["name"], kind, j.find("parent").attrib["link"], j.find("child").attrib["link"],  # type: ignore[union-attr]
                _vec(origin.attrib.get("xyz") if origin is not None else None),
                rpy_matrix(_vec(origin.attrib.get("rpy") if origin is not None else None)),
                a / np.linalg.norm(a)))
        children = {j.child for j in self.joints}
        roots = [link for link in self.links if link not in children]
        if len(roots) != 1:
            raise ValueError(f"the URDF has {len(roots)} root links {roots}, expected one")
        self.root = roots[0]

    @property
    def moving(self) -> list[UrdfJoint]:
        """The prismatic joints, in the file's order."""
        return [j for j in self.joints if j.type == "prismatic"]

    @property
    def fixed(self) -> list[UrdfJoint]:
        """The fixed joints (what robot_state_publisher puts on /tf_static)."""
        return [j for j in self.joints if j.type == "fixed"]

    def link_poses(self, positions: Mapping[str, float]) -> dict[str, tuple[FloatArray, FloatArray]]:
        """(translation, rotation) of every link in the root link's frame at joint ``positions`` [m]
        (a joint not named stands at 0)."""
        poses: dict[str, tuple[FloatArray, FloatArray]] = {self.root: (np.zeros(3), np.eye(3))}
        pending = list(self.joints)
        while pending:
            rest = []
            for j in pending:
                if j.parent not in poses:
                    rest.append(j)
                    continue
                t0, R0 = poses[j.parent]
                t, R = j.transform(float(positions.get(j.name, 0.0)))
                poses[j.child] = (t0 + R0 @ t, R0 @ R)
            if len(rest) == len(pending):
                raise ValueError(f"joints {[j.name for j in rest]} hang from links that are not in the tree")
            pending = rest
        return poses


@dataclass(frozen=True)
class Visual:
    """A link's visual as a box: its pose in the link (4, 4) and its size (3,) [m] (a cylinder
    as its bounding box)."""

    origin: FloatArray
    size: FloatArray


def link_visuals(urdf: str) -> dict[str, list[Visual]]:
    """Link name -> its visuals (boxes and cylinders) of a URDF text."""
    out: dict[str, list[Visual]] = {}
    for link in ET.fromstring(urdf).findall("link"):
        items = []
        for v in link.findall("visual"):
            origin = v.find("origin")
            T = np.eye(4)
            if origin is not None:
                T[:3, :3] = rpy_matrix(_vec(origin.attrib.get("rpy")))
                T[:3, 3] = _vec(origin.attrib.get("xyz"))
            box, cyl = v.find("geometry/box"), v.find("geometry/cylinder")
            if box is not None:
                items.append(Visual(T, _vec(box.attrib["size"])))
            elif cyl is not None:
                r, length = float(cyl.attrib["radius"]), float(cyl.attrib["length"])
                items.append(Visual(T, np.array([2 * r, 2 * r, length])))
        out[link.attrib["name"]] = items
    return out
