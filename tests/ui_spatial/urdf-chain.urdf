<?xml version="1.0"?>
<robot name="chain">
  <link name="base"/>
  <link name="a">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <link name="b">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <link name="tool"/>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="a"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="a"/>
    <child link="b"/>
    <origin xyz="0 0 0.5"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="flange" type="fixed">
    <parent link="b"/>
    <child link="tool"/>
    <origin xyz="0 0 0.5"/>
  </joint>
</robot>
