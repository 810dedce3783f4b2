<?xml version="1.0"?>
<robot name="grip">
  <link name="grip">
    <inertial>
      <mass value="0.15"/>
      <inertia ixx="3e-4" ixy="0" ixz="0" iyy="3e-4" iyz="0" izz="2e-5"/>
    </inertial>
    <visual>
      <geometry><mesh filename="grip.off"/></geometry>
    </visual>
    <collision>
      <geometry><mesh filename="grip.off"/></geometry>
    </collision>
  </link>
</robot>
