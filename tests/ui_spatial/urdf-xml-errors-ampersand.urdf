<?xml version="1.0"?>
<robot name="R & D">
  <link name="base"/>
</robot>
