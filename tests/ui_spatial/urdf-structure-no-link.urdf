<?xml version="1.0"?>
<robot name="empty">
  <material name="grey"/>
</robot>
