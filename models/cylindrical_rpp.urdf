<?xml version="1.0"?>
<!-- Cylindrical arm: revolute base about z (theta1), prismatic lift along z (d2, shoulder at
     h = 0.3 m + d2) and prismatic reach along the link's x (d3, from the z axis).
     Tip position: p = (d3 cos theta1, d3 sin theta1, 0.3 + d2).  Closed-form Jacobian:
       theta1: [-d3 s1, d3 c1, 0; 0, 0, 1]   d2: [0, 0, 1; 0, 0, 0]   d3: [c1, s1, 0; 0, 0, 0]. -->
<robot name="cylindrical_rpp">
  <link name="base"/>
  <link name="column">
    <inertial><origin xyz="0 0 0.2"/><mass value="3.0"/>
      <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.005"/></inertial>
  </link>
  <link name="carriage">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial>
  </link>
  <link name="arm">
    <inertial><origin xyz="-0.2 0 0"/><mass value="0.8"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.011" iyz="0" izz="0.011"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="swing" type="revolute">
    <parent link="base"/><child link="column"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="80" velocity="2"/>
  </joint>
  <joint name="lift" type="prismatic">
    <parent link="column"/><child link="carriage"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.5" effort="200" velocity="0.5"/>
  </joint>
  <joint name="reach" type="prismatic">
    <parent link="carriage"/><child link="arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0.1" upper="0.6" effort="150" velocity="0.5"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="arm"/><child link="tip"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
