<?xml version="1.0"?>
<robot name="mimics">
  <link name="base"/>
  <link name="a">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <link name="b">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <link name="c">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <joint name="j1" type="prismatic">
    <parent link="base"/>
    <child link="a"/>
  </joint>
  <joint name="j2" type="prismatic">
    <parent link="base"/>
    <child link="b"/>
    <mimic joint="j1"/>
  </joint>
  <joint name="j3" type="prismatic">
    <parent link="base"/>
    <child link="c"/>
    <mimic joint="j2" multiplier="-1"/>
  </joint>
</robot>
