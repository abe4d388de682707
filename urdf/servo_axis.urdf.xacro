<?xml version="1.0"?>
<!-- Ball-screw servo axis of a horizontal machining centre (seed paper 000): the bed with its
     50 x 10 ball screw, the slide on it. The joint position is the drive's feedback (the motor
     encoder, h theta_1); the tool frame on the slide is the TCP of the suite's tcp_deviation
     (x, 0, 0) in the base frame, x = 0 at the start of the stroke (limits.travel_min).
     Rendered with the machine's parameter file: `python -m feed_axis_sim.description config/servo_axis.yaml`. -->
<robot name="servo_axis" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:include filename="feed_axis_common.xacro"/>

  <!-- from the parameter file (ros.*, limits.*, plant.screw, plant.motor) -->
  <xacro:arg name="base_frame" default="machine"/>
  <xacro:arg name="joint_x" default="x"/>
  <xacro:arg name="x_lower" default=""/> <xacro:arg name="x_upper" default=""/>
  <xacro:arg name="x_velocity" default=""/> <xacro:arg name="x_effort" default=""/>
  <xacro:arg name="m_S" default=""/>
  <xacro:arg name="screw_diameter" default=""/> <xacro:arg name="screw_length" default=""/>
  <xacro:arg name="L_a" default=""/>
  <xacro:arg name="ros2_control" default="false"/>
  <xacro:arg name="joint_commands_topic" default="joint_commands"/>
  <xacro:arg name="joint_states_topic" default="joint_states"/>

  <xacro:property name="m_S" value="$(arg m_S)"/>
  <xacro:property name="d" value="$(arg screw_diameter)"/>
  <xacro:property name="l" value="$(arg screw_length)"/>
  <xacro:property name="L_a" value="$(arg L_a)"/>
  <!-- the slide: a steel plate 0.4 x 0.4 m, its height from the slide's mass (7850 kg/m^3) -->
  <xacro:property name="slide_h" value="${m_S / (7850.0 * 0.16)}"/>
  <xacro:property name="screw_z" value="-0.06"/>

  <link name="$(arg base_frame)">
    <!-- bed under the screw, from its fixed bearing (L_a before x = 0) to its far end -->
    <visual>
      <origin xyz="${-L_a + l / 2} 0 ${screw_z - d / 2 - 0.075}" rpy="0 0 0"/>
      <geometry><box size="${l + 0.2} 0.5 0.15"/></geometry>
      <material name="cast_iron"/>
    </visual>
    <visual>
      <origin xyz="${-L_a + l / 2} 0 ${screw_z}" rpy="0 ${pi / 2} 0"/>
      <geometry><cylinder radius="${d / 2}" length="${l}"/></geometry>
      <material name="steel"/>
    </visual>
  </link>
  <link name="slide">
    <xacro:box_body xyz="0 0 ${-slide_h / 2}" size="0.4 0.4 ${slide_h}" mass="${m_S}"
                    ixx="${m_S * (0.16 + slide_h**2) / 12}" iyy="${m_S * (0.16 + slide_h**2) / 12}"
                    izz="${m_S * 0.32 / 12}" material="ram_blue"/>
  </link>
  <link name="tool"/>

  <xacro:feed_axis name="$(arg joint_x)" parent="$(arg base_frame)" child="slide" xyz="0 0 0" axis="1 0 0"
                   lower="$(arg x_lower)" upper="$(arg x_upper)" velocity="$(arg x_velocity)" effort="$(arg x_effort)"/>
  <joint name="tool_mount" type="fixed">
    <parent link="slide"/>
    <child link="tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <xacro:if value="$(arg ros2_control)">
    <xacro:topic_based_ros2_control name="servo_axis" joints="${['$(arg joint_x)']}"
                                    commands_topic="$(arg joint_commands_topic)"
                                    states_topic="$(arg joint_states_topic)"/>
  </xacro:if>
</robot>
