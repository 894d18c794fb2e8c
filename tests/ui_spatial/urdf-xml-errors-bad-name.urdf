<?xml version="1.0"?>
<robot name="bad">
  <1link name="base"/>
</robot>
