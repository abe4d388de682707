<?xml version="1.0"?>
<!-- Stepper-driven precision micro-stage (seed paper 001): the base with its 1 mm-lead screw, the
     table (nut + load, 0.2 kg). The joint position is the table position x_T; the tool frame on
     the table is the TCP of the suite's tcp_deviation (x, 0, 0) in the base frame.
     Rendered with the machine's parameter file: `python -m feed_axis_sim.description config/stepper_stage.yaml`. -->
<robot name="stepper_stage" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:include filename="feed_axis_common.xacro"/>

  <xacro:arg name="base_frame" default="stage"/>
  <xacro:arg name="joint_x" default="x"/>
  <xacro:arg name="x_lower" default=""/> <xacro:arg name="x_upper" default=""/>
  <xacro:arg name="x_velocity" default=""/> <xacro:arg name="x_effort" default=""/>
  <xacro:arg name="m_T" default=""/>
  <xacro:arg name="ros2_control" default="false"/>
  <xacro:arg name="joint_commands_topic" default="joint_commands"/>
  <xacro:arg name="joint_states_topic" default="joint_states"/>

  <xacro:property name="m_T" value="$(arg m_T)"/>
  <xacro:property name="lo" value="$(arg x_lower)"/>
  <xacro:property name="hi" value="$(arg x_upper)"/>
  <!-- the table: an aluminium plate 60 x 60 mm, its height from the mass (2700 kg/m^3) -->
  <xacro:property name="table_h" value="${m_T / (2700.0 * 0.0036)}"/>

  <link name="$(arg base_frame)">
    <visual>
      <origin xyz="${(lo + hi) / 2} 0 -0.0125" rpy="0 0 0"/>
      <geometry><box size="${hi - lo + 0.08} 0.08 0.025"/></geometry>
      <material name="cast_iron"/>
    </visual>
    <visual>
      <origin xyz="${(lo + hi) / 2} 0 0.004" rpy="0 ${pi / 2} 0"/>
      <geometry><cylinder radius="0.003" length="${hi - lo + 0.06}"/></geometry>
      <material name="steel"/>
    </visual>
  </link>
  <link name="table">
    <xacro:box_body xyz="0 0 ${0.008 + table_h / 2}" size="0.06 0.06 ${table_h}" mass="${m_T}"
                    ixx="${m_T * (0.0036 + table_h**2) / 12}" iyy="${m_T * (0.0036 + table_h**2) / 12}"
                    izz="${m_T * 0.0072 / 12}" material="ram_blue"/>
  </link>
  <link name="tool"/>

  <xacro:feed_axis name="$(arg joint_x)" parent="$(arg base_frame)" child="table" xyz="0 0 0" axis="1 0 0"
                   lower="$(arg x_lower)" upper="$(arg x_upper)" velocity="$(arg x_velocity)" effort="$(arg x_effort)"/>
  <joint name="tool_mount" type="fixed">
    <parent link="table"/>
    <child link="tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <xacro:if value="$(arg ros2_control)">
    <!-- state interfaces only: the stage takes pulse trains, not position commands -->
    <xacro:topic_based_ros2_control name="stepper_stage" joints="${['$(arg joint_x)']}" commands="false"
                                    commands_topic="$(arg joint_commands_topic)"
                                    states_topic="$(arg joint_states_topic)"/>
  </xacro:if>
</robot>
