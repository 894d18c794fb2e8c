<?xml version="1.0"?>
<robot name="tools">
  <link name="base"/>
  <link name="arm">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <link name="tool-0"/>
  <link name="tool_0"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="t1" type="fixed">
    <parent link="arm"/>
    <child link="tool-0"/>
  </joint>
  <joint name="t2" type="fixed">
    <parent link="arm"/>
    <child link="tool_0"/>
  </joint>
</robot>
