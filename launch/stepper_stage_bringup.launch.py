"""ros2_control bring-up of the stepper stage on a regular ROS 2 install: the suite in realtime as the
emulated hardware, robot_state_publisher, the controller manager and its controllers.

    ros2 launch feed_axis_sim stepper_stage_bringup.launch.py [namespace:=NS] [hardware_namespace:=hardware]
        [controllers_file:=FILE] [robot_state_publisher:=true|false] [params_file:=FILE] ...

Topics, namespaces, what it needs installed: feed_axis_sim/bringup.py, docs/ros_cell.md.
"""
from feed_axis_sim.bringup import bringup_launch_description


def generate_launch_description():
    return bringup_launch_description("stepper_stage.yaml")
