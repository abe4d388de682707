# ros2_control controllers of the stepper stage (launch/stepper_stage_bringup.launch.py): the controller manager
# at the rate of the suite's joint_states in its realtime profile (config/realtime/stepper_stage.yaml:
# rates.joint_states_hz), the machine's joints as ros.joint_names names them (config/stepper_stage.yaml).
# Node names with wildcards: valid in any namespace (namespace:=NS).
/**/controller_manager:
  ros__parameters:
    update_rate: 50          # [Hz] = rates.joint_states_hz of the realtime profile

/**/joint_state_broadcaster:
  ros__parameters:
    type: joint_state_broadcaster/JointStateBroadcaster
