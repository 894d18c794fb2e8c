<?xml version="1.0"?>
<robot name="bad">
  <link name="base"/>
  <link name="arm">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <link name="other">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="base"/>
    <child link="other"/>
    <mimic multiplier="2"/>
  </joint>
</robot>
