<?xml version="1.0"?>
<!-- Test arm for the URDF loader: 3 revolute joints about x, y, z and a skew axis,
     origins with rpy (one within 1e-12 of pi/2, one general), inertials with their own
     origin and rpy, fixed joints to merge, a massless link, a point mass, and a link off
     the chain (locked at 0). -->
<robot name="wrist3">
  <link name="world"/>
  <link name="base_link">
    <inertial><mass value="3.0"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="base_link"/>
    <origin xyz="0 0 0.1" rpy="0 0 1.5707963267949"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.01 0.02 0.15" rpy="0.1 0.2 0.3"/>
      <mass value="2.0"/>
      <inertia ixx="0.02" iyy="0.025" izz="0.01" ixy="0.001" ixz="-0.002" iyz="0.0005"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="80" velocity="2.0"/>
    <dynamics damping="0.3" friction="1.2"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.004" iyy="0.03" izz="0.03" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0.03 0.3" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0" upper="2.0" effort="60" velocity="2.0"/>
  </joint>
  <link name="camera">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.3"/>
      <inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="camera_pan" type="revolute">
    <parent link="link2"/><child link="camera"/>
    <origin xyz="0.1 0.05 0" rpy="0 0 0.4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="flange"/>
  <joint name="elbow_flange" type="fixed">
    <parent link="link2"/><child link="flange"/>
    <origin xyz="0.4 0 0" rpy="0 0 -1.5707963267948966"/>
  </joint>
  <link name="link3"/>
  <joint name="j3" type="continuous">
    <parent link="flange"/><child link="link3"/>
    <origin xyz="0 0.01 0" rpy="0.3 -0.2 0.1"/>
    <axis xyz="0.6 0 0.8"/>
    <limit effort="20" velocity="3.0"/>
  </joint>
  <link name="tool">
    <inertial><origin xyz="0.05 0.02 0.1"/><mass value="0.5"/>
      <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link3"/><child link="tool"/>
    <origin xyz="0 0 0.08" rpy="0 0.5 0"/>
  </joint>
</robot>
