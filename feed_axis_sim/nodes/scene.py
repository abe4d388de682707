"""The live scene of a running machine: ``robot_description`` (plant_integrator) and the TCP
frames ``tcp_nominal`` / ``tcp_actual`` on ``tf`` (tcp_deviation_monitor).

``robot_description`` is std_msgs/String, reliable, transient local, depth 1 (as
robot_state_publisher offers it), relative to the machine's namespace. ``tf`` needs the
tf2_msgs Python package: where it is not importable (the PyPI wheels of this project's
toolchain have none) the monitor says so once and publishes no frames; recorded bags carry
them anyway (:mod:`feed_axis_sim.bag.scene`). The URDF's joint frames are
robot_state_publisher's (the launch files start it where it is installed).
"""
from __future__ import annotations

from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from feed_axis_sim.description.scene import tcp_frames
from feed_axis_sim.params import ParameterError
from feed_axis_sim.basics.timebase import split_ns

__all__ = ["DESCRIPTION_QOS", "publish_description", "TcpFramePublisher"]

#: robot_description as robot_state_publisher offers it: a late subscriber gets the last one
DESCRIPTION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)


def publish_description(node: Any) -> Any:
    """Render the machine's URDF and publish it once on ``robot_description`` (latched); the
    publisher, or None where the description cannot be rendered (xacro missing: said once)."""
    from feed_axis_sim.description.model import render
    try:
        urdf = render(node.cfg)
    except ImportError as err:
        node.get_logger().warning(f"no robot_description: {err.name or 'xacro'} is not installed")
        return None
    except (ParameterError, ValueError) as err:
        node.get_logger().warning(f"no robot_description: {err}")
        return None
    pub = node.create_publisher(String, "robot_description", DESCRIPTION_QOS)
    pub.publish(String(data=urdf))
    return pub


class TcpFramePublisher:
    """``tcp_nominal`` and ``tcp_actual`` (the deviation magnified ``ros.tcp_magnification``
    times) on ``tf`` at the joint_states rate, where tf2_msgs is importable."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.base = node.cfg.ros.frame_id
        self.magnification = node.cfg.ros.tcp_magnification
        r = node.rates
        self.every = max(1, r.monitor_hz // r.joint_states_hz)
        try:
            from tf2_msgs.msg import TFMessage  # type: ignore[import-not-found]  # not on PyPI
        except ImportError:
            node.get_logger().info("tf2_msgs is not installed: tcp_nominal and tcp_actual are not published "
                                   "on tf (a recorded bag carries them)")
            self.pub = None
            return
        self._msg = TFMessage
        self.pub = node.create_publisher(TFMessage, "tf", 100)

    def publish(self, dev: Any) -> None:
        """The frames of a deviation sample (every ``every``-th monitor tick)."""
        if self.pub is None or dev.seq % self.every:
            return
        from geometry_msgs.msg import TransformStamped
        out = []
        # realtime: on ROS time, the stamp of the deviation sample (t0 + seq x period)
        sec, nsec = split_ns((getattr(self.node, "stamp_origin_ns", 0) or 0) + dev.stamp_ns)
        for f in tcp_frames(self.base, self.magnification, dev.nominal, dev.deviation):
            t = TransformStamped()
            t.header.stamp.sec, t.header.stamp.nanosec = sec, nsec
            t.header.frame_id, t.child_frame_id = f.parent, f.child
            t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = f.translation
            (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
             t.transform.rotation.w) = f.rotation
            out.append(t)
        self.pub.publish(self._msg(transforms=out))
