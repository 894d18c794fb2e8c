<?xml version="1.0"?>
<robot name="bad">
  <!-- base -- the root -->
  <link name="base"/>
</robot>
