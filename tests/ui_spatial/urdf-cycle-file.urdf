<?xml version="1.0"?>
<robot name="bad">
  <link name="base"/>
  <link name="a">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <link name="b">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <joint name="ja" type="revolute">
    <parent link="base"/>
    <child link="a"/>
  </joint>
  <joint name="jb" type="revolute">
    <parent link="b"/>
    <child link="base"/>
  </joint>
  <joint name="jc" type="revolute">
    <parent link="a"/>
    <child link="b"/>
  </joint>
</robot>
