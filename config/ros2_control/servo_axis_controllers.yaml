# ros2_control controllers of the servo axis (launch/servo_axis_bringup.launch.py): the controller manager
# at the rate of the suite's joint_states in its realtime profile (config/realtime/servo_axis.yaml:
# rates.joint_states_hz), the machine's joints as ros.joint_names names them (config/servo_axis.yaml).
# Node names with wildcards: valid in any namespace (namespace:=NS).
/**/controller_manager:
  ros__parameters:
    update_rate: 50          # [Hz] = rates.joint_states_hz of the realtime profile

/**/joint_state_broadcaster:
  ros__parameters:
    type: joint_state_broadcaster/JointStateBroadcaster

/**/joint_trajectory_controller:
  ros__parameters:
    type: joint_trajectory_controller/JointTrajectoryController
    joints: ['x']   # quoted: ROS reads a bare y as a boolean
    command_interfaces: [position]    # TopicBasedSystem -> joint_commands: the suite's own cascade follows
    state_interfaces: [position, velocity]
    allow_partial_joints_goal: true
    action_monitor_rate: 20.0       # [Hz]
    constraints:
      stopped_velocity_tolerance: 0.001   # [m/s]
      goal_time: 0.0                # [s] no time limit beyond the trajectory's own
