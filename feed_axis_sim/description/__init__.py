"""The machines' robot descriptions (urdf/*.urdf.xacro rendered with a parameter file), their
forward kinematics and the TF frames of a run (no rclpy).

    python -m feed_axis_sim.description config/gantry.yaml [--ros2-control] > gantry.urdf
"""
from feed_axis_sim.description.kinematics import UrdfJoint, UrdfTree, quaternion, rpy_matrix
from feed_axis_sim.description.model import (MACHINE_AXES, TCP_ACTUAL, TCP_NOMINAL, TOOL_FRAME, JointSpec,
                                             joint_specs, peak_torques, render, screw_ratios, slide_forces,
                                             urdf_dir, xacro_arguments, xacro_file)

__all__ = ["UrdfJoint", "UrdfTree", "quaternion", "rpy_matrix", "MACHINE_AXES", "TCP_ACTUAL", "TCP_NOMINAL",
           "TOOL_FRAME", "JointSpec", "joint_specs", "peak_torques", "render", "screw_ratios", "slide_forces",
           "urdf_dir", "xacro_arguments", "xacro_file"]
