<?xml version="1.0"?>
<robot name="bad">
  <xacro:include filename="arm.xacro"/>
</robot>
