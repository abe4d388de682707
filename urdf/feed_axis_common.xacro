<?xml version="1.0"?>
<!-- Macros shared by the machines' descriptions: a prismatic feed axis with its limits, a box
     or cylinder body with its inertial, the ros2_control block of topic_based_ros2_control.
     Every value that the parameter file holds comes in as a xacro argument
     (feed_axis_sim/description renders them: `python -m feed_axis_sim.description CONFIG`). -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">

  <!-- a prismatic joint named as joint_states names it: travel [m], velocity [m/s], effort [N] -->
  <xacro:macro name="feed_axis" params="name parent child xyz axis lower upper velocity effort">
    <joint name="${name}" type="prismatic">
      <parent link="${parent}"/>
      <child link="${child}"/>
      <origin xyz="${xyz}" rpy="0 0 0"/>
      <axis xyz="${axis}"/>
      <limit lower="${lower}" upper="${upper}" velocity="${velocity}" effort="${effort}"/>
    </joint>
  </xacro:macro>

  <xacro:macro name="box_body" params="xyz size mass ixx iyy izz material">
    <visual>
      <origin xyz="${xyz}" rpy="0 0 0"/>
      <geometry><box size="${size}"/></geometry>
      <material name="${material}"/>
    </visual>
    <collision>
      <origin xyz="${xyz}" rpy="0 0 0"/>
      <geometry><box size="${size}"/></geometry>
    </collision>
    <inertial>
      <origin xyz="${xyz}" rpy="0 0 0"/>
      <mass value="${mass}"/>
      <inertia ixx="${ixx}" ixy="0" ixz="0" iyy="${iyy}" iyz="0" izz="${izz}"/>
    </inertial>
  </xacro:macro>

  <material name="cast_iron"><color rgba="0.35 0.38 0.42 1"/></material>
  <material name="steel"><color rgba="0.72 0.74 0.76 1"/></material>
  <material name="ram_blue"><color rgba="0.20 0.40 0.70 1"/></material>
  <material name="headstock_orange"><color rgba="0.90 0.55 0.15 1"/></material>
  <material name="tool_red"><color rgba="0.85 0.15 0.15 1"/></material>

  <!-- topic_based_ros2_control's TopicBasedSystem: position commands out on joint_commands,
       feedback in from the suite's joint_states (parameters of topic_based_ros2_control
       src/topic_based_system.cpp: joint_commands_topic, joint_states_topic) -->
  <!-- commands: false for a machine that takes no position commands (the stepper: pulse trains) -->
  <xacro:macro name="topic_based_ros2_control" params="name joints commands_topic states_topic commands:=true">
    <ros2_control name="${name}" type="system">
      <hardware>
        <plugin>topic_based_ros2_control/TopicBasedSystem</plugin>
        <param name="joint_commands_topic">${commands_topic}</param>
        <param name="joint_states_topic">${states_topic}</param>
        <param name="sum_wrapped_joint_states">false</param>
        <!-- [m] a command within 1 nm of the state is not sent again (the default 1e-5 is 10 um on a slide) -->
        <param name="trigger_joint_command_threshold">1e-9</param>
      </hardware>
      <xacro:topic_based_joints joints="${joints}" commands="${commands}"/>
    </ros2_control>
  </xacro:macro>

  <xacro:macro name="topic_based_joints" params="joints commands">
    <xacro:if value="${joints}">
      <joint name="${joints[0]}">
        <xacro:if value="${commands}"><command_interface name="position"/></xacro:if>
        <state_interface name="position"/>
        <state_interface name="velocity"/>
        <state_interface name="effort"/>
      </joint>
      <xacro:topic_based_joints joints="${joints[1:]}" commands="${commands}"/>
    </xacro:if>
  </xacro:macro>
</robot>
