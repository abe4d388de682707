"""Servo-axis suite on a regular ROS 2 install (same graph as `feed-axis-sim launch`).

    ros2 launch feed_axis_sim servo_axis.launch.py [params_file:=FILE] [clock_mode:=lockstep|realtime]
        [duration:=S] [namespace:=NS] [use_sim_time:=true|false] [record:=true|false]
        [record_dir:=bags] [run_name:=NAME] [container:=true|false]
        [robot_state_publisher:=auto|true|false]

Arguments, supervision: feed_axis_sim/launch_description.py (`--show-args` lists them).
"""
from feed_axis_sim.launch_description import suite_launch_description


def generate_launch_description():
    return suite_launch_description("servo_axis.yaml")
