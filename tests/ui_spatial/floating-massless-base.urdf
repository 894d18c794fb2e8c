<?xml version="1.0"?>
<robot name="hub">
  <link name="hub"/>
  <link name="arm">
    <inertial>
      <origin xyz="0.2 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <joint name="spin" type="revolute">
    <parent link="hub"/>
    <child link="arm"/>
    <axis xyz="0 0 1"/>
  </joint>
</robot>
