<?xml version="1.0"?>
<!-- Three-axis gantry milling machine DX1200 (seed paper 002, Wang et al. 2015): the beam on the
     bed (Y), the ram on the beam (X), the headstock-spindle on the ram (Z), the tool.
     Frames and levers are those of feed_axis_sim/models/gantry_dynamics.py (Table 1's c1, c2,
     h3, h4 and the identified H1, H2): at the joint positions (x, y, z) the tool frame is the
     nominal TCP (x, y - c1 - c2, H2 + z - h3 - h4) in the base frame (O1, the centre of the four
     beam carriages at y = 0). Bodies: boxes of Table 1's mass and principal inertias
     (l_x^2 = 6 (J_y + J_z - J_x) / m, ...), each at its centre of gravity.
     Rendered with the machine's parameter file: `python -m feed_axis_sim.description config/gantry.yaml`. -->
<robot name="gantry" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:include filename="feed_axis_common.xacro"/>

  <!-- from the parameter file (ros.*, plant.bodies, plant.geometry, drives.*) -->
  <xacro:arg name="base_frame" default="machine"/>
  <xacro:arg name="joint_x" default="x"/>
  <xacro:arg name="joint_y" default="y"/>
  <xacro:arg name="joint_z" default="z"/>
  <xacro:arg name="x_lower" default=""/> <xacro:arg name="x_upper" default=""/>
  <xacro:arg name="y_lower" default=""/> <xacro:arg name="y_upper" default=""/>
  <xacro:arg name="z_lower" default=""/> <xacro:arg name="z_upper" default=""/>
  <xacro:arg name="x_velocity" default=""/> <xacro:arg name="y_velocity" default=""/>
  <xacro:arg name="z_velocity" default=""/>
  <xacro:arg name="x_effort" default=""/> <xacro:arg name="y_effort" default=""/>
  <xacro:arg name="z_effort" default=""/>
  <xacro:arg name="m1" default=""/> <xacro:arg name="m2" default=""/>
  <xacro:arg name="m3" default=""/> <xacro:arg name="m4" default=""/>
  <xacro:arg name="J1x" default=""/> <xacro:arg name="J1y" default=""/> <xacro:arg name="J1z" default=""/>
  <xacro:arg name="J2x" default=""/> <xacro:arg name="J2y" default=""/> <xacro:arg name="J2z" default=""/>
  <xacro:arg name="J3x" default=""/> <xacro:arg name="J3y" default=""/> <xacro:arg name="J3z" default=""/>
  <xacro:arg name="L" default=""/> <xacro:arg name="b2" default=""/>
  <xacro:arg name="c1" default=""/> <xacro:arg name="c2" default=""/>
  <xacro:arg name="h3" default=""/> <xacro:arg name="h4" default=""/>
  <xacro:arg name="H1" default=""/> <xacro:arg name="H2" default=""/>
  <!-- ros2_control: true adds the TopicBasedSystem block -->
  <xacro:arg name="ros2_control" default="false"/>
  <xacro:arg name="joint_commands_topic" default="joint_commands"/>
  <xacro:arg name="joint_states_topic" default="joint_states"/>

  <xacro:property name="m1" value="$(arg m1)"/> <xacro:property name="m2" value="$(arg m2)"/>
  <xacro:property name="m3" value="$(arg m3)"/> <xacro:property name="m4" value="$(arg m4)"/>
  <xacro:property name="J1x" value="$(arg J1x)"/> <xacro:property name="J1y" value="$(arg J1y)"/>
  <xacro:property name="J1z" value="$(arg J1z)"/> <xacro:property name="J2x" value="$(arg J2x)"/>
  <xacro:property name="J2y" value="$(arg J2y)"/> <xacro:property name="J2z" value="$(arg J2z)"/>
  <xacro:property name="J3x" value="$(arg J3x)"/> <xacro:property name="J3y" value="$(arg J3y)"/>
  <xacro:property name="J3z" value="$(arg J3z)"/>
  <xacro:property name="L" value="$(arg L)"/> <xacro:property name="b2" value="$(arg b2)"/>
  <xacro:property name="c1" value="$(arg c1)"/> <xacro:property name="c2" value="$(arg c2)"/>
  <xacro:property name="h3" value="$(arg h3)"/> <xacro:property name="h4" value="$(arg h4)"/>
  <xacro:property name="H1" value="$(arg H1)"/> <xacro:property name="H2" value="$(arg H2)"/>
  <xacro:property name="y_lower" value="$(arg y_lower)"/> <xacro:property name="y_upper" value="$(arg y_upper)"/>

  <!-- inertia-equivalent boxes: beam 2.72 x 0.44 x 0.75 m, ram 0.61 x 0.16 x 0.76 m,
       headstock 0.41 x 0.31 x 1.94 m with Table 1's values -->
  <xacro:property name="beam_l" value="${sqrt(6.0 * (J1y + J1z - J1x) / m1)} ${sqrt(6.0 * (J1x + J1z - J1y) / m1)} ${sqrt(6.0 * (J1x + J1y - J1z) / m1)}"/>
  <xacro:property name="ram_l" value="${sqrt(6.0 * (J2y + J2z - J2x) / m2)} ${sqrt(6.0 * (J2x + J2z - J2y) / m2)} ${sqrt(6.0 * (J2x + J2y - J2z) / m2)}"/>
  <xacro:property name="head_lz" value="${sqrt(6.0 * (J3x + J3y - J3z) / m3)}"/>
  <xacro:property name="head_l" value="${sqrt(6.0 * (J3y + J3z - J3x) / m3)} ${sqrt(6.0 * (J3x + J3z - J3y) / m3)} ${head_lz}"/>
  <!-- the tool: a 63 mm cylinder of m4 sticking 150 mm out of the spindle nose -->
  <xacro:property name="tool_length" value="0.15"/>
  <xacro:property name="tool_radius" value="0.0315"/>

  <link name="$(arg base_frame)">
    <!-- the bed's two rails under the beam carriages (x = +-L/2), over the Y travel -->
    <visual>
      <origin xyz="${-L / 2} ${(y_lower + y_upper) / 2} -0.05" rpy="0 0 0"/>
      <geometry><box size="0.2 ${y_upper - y_lower + b2 + 0.4} 0.1"/></geometry>
      <material name="cast_iron"/>
    </visual>
    <visual>
      <origin xyz="${L / 2} ${(y_lower + y_upper) / 2} -0.05" rpy="0 0 0"/>
      <geometry><box size="0.2 ${y_upper - y_lower + b2 + 0.4} 0.1"/></geometry>
      <material name="cast_iron"/>
    </visual>
  </link>

  <link name="beam">
    <xacro:box_body xyz="0 0 ${H1}" size="${beam_l}" mass="${m1}" ixx="${J1x}" iyy="${J1y}" izz="${J1z}"
                    material="cast_iron"/>
  </link>
  <link name="ram">
    <xacro:box_body xyz="0 0 0" size="${ram_l}" mass="${m2}" ixx="${J2x}" iyy="${J2y}" izz="${J2z}"
                    material="ram_blue"/>
  </link>
  <link name="headstock">
    <!-- inertial at the CG; the visual box's lower face at the spindle nose -->
    <visual>
      <origin xyz="0 0 ${-h4 + tool_length + head_lz / 2}" rpy="0 0 0"/>
      <geometry><box size="${head_l}"/></geometry>
      <material name="headstock_orange"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="${m3}"/>
      <inertia ixx="${J3x}" ixy="0" ixz="0" iyy="${J3y}" iyz="0" izz="${J3z}"/>
    </inertial>
  </link>
  <link name="tool">
    <visual>
      <origin xyz="0 0 ${tool_length / 2}" rpy="0 0 0"/>
      <geometry><cylinder radius="${tool_radius}" length="${tool_length}"/></geometry>
      <material name="tool_red"/>
    </visual>
    <inertial>
      <origin xyz="0 0 ${tool_length / 2}" rpy="0 0 0"/>
      <mass value="${m4}"/>
      <inertia ixx="${m4 * (3 * tool_radius**2 + tool_length**2) / 12}" ixy="0" ixz="0"
               iyy="${m4 * (3 * tool_radius**2 + tool_length**2) / 12}" iyz="0" izz="${m4 * tool_radius**2 / 2}"/>
    </inertial>
  </link>

  <!-- Y: the beam (gantry) on the bed; O1 moves with y -->
  <xacro:feed_axis name="$(arg joint_y)" parent="$(arg base_frame)" child="beam" xyz="0 0 0" axis="0 1 0"
                   lower="${y_lower}" upper="${y_upper}" velocity="$(arg y_velocity)" effort="$(arg y_effort)"/>
  <!-- X: the ram on the beam's front face; its CG O2 = (x, -c1, H2) -->
  <xacro:feed_axis name="$(arg joint_x)" parent="beam" child="ram" xyz="0 ${-c1} ${H2}" axis="1 0 0"
                   lower="$(arg x_lower)" upper="$(arg x_upper)" velocity="$(arg x_velocity)" effort="$(arg x_effort)"/>
  <!-- Z: the headstock on the ram; its CG at O2 + (0, -c2, z - h3) -->
  <xacro:feed_axis name="$(arg joint_z)" parent="ram" child="headstock" xyz="0 ${-c2} ${-h3}" axis="0 0 1"
                   lower="$(arg z_lower)" upper="$(arg z_upper)" velocity="$(arg z_velocity)" effort="$(arg z_effort)"/>
  <!-- the TCP, h4 below the headstock's CG -->
  <joint name="tool_mount" type="fixed">
    <parent link="headstock"/>
    <child link="tool"/>
    <origin xyz="0 0 ${-h4}" rpy="0 0 0"/>
  </joint>

  <xacro:if value="$(arg ros2_control)">
    <xacro:topic_based_ros2_control name="gantry" joints="${['$(arg joint_x)', '$(arg joint_y)', '$(arg joint_z)']}"
                                    commands_topic="$(arg joint_commands_topic)"
                                    states_topic="$(arg joint_states_topic)"/>
  </xacro:if>
</robot>
