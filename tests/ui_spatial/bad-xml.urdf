<?xml version="1.0"?>
<robot name="bad">
  <link name="base"/>
  <link name="a">
    <inertial><mass value="1"/></inertia>
  </link>
</robot>
