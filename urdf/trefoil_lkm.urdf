<?xml version="1.0"?>
<robot xmlns:lkm="urn:lkm-pin:loop:1" name="trefoil">
  <material name="stick">
    <color rgba="0.25 0.45 0.75 1.0" />
  </material>
  <material name="active_joint">
    <color rgba="0.85 0.1 0.1 1.0" />
  </material>
  <material name="passive_joint">
    <color rgba="0.75 0.75 0.78 1.0" />
  </material>
  <link name="link_0">
    <inertial>
      <origin xyz="50.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.005301437602932777" />
      <inertia ixx="0.016566992509164928" ixy="0.0" ixz="0.0" iyy="4.4261481653652295" iyz="0.0" izz="4.4261481653652295" />
    </inertial>
    <visual name="stick_LA">
      <origin xyz="50.0 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="2.5" length="100.0" />
      </geometry>
      <material name="stick" />
    </visual>
    <collision name="stick_LA">
      <origin xyz="50.0 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="2.5" length="100.0" />
      </geometry>
    </collision>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="0.0 25.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0026507188014663883" />
      <inertia ixx="0.5563748317661221" ixy="0.0" ixz="0.0" iyy="0.008283496254582464" iyz="0.0" izz="0.5563748317661221" />
    </inertial>
    <visual name="stick_AB">
      <origin xyz="0.0 25.0 0.0" rpy="-1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="50.0" />
      </geometry>
      <material name="stick" />
    </visual>
    <collision name="stick_AB">
      <origin xyz="0.0 25.0 0.0" rpy="-1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="50.0" />
      </geometry>
    </collision>
    <visual name="joint_A">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
      <material name="active_joint" />
    </visual>
    <collision name="joint_A">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_A" type="continuous">
    <parent link="link_0" />
    <child link="link_1" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0.0 0.0 -50.0" rpy="0.0 0.0 0.0" />
      <mass value="0.005301437602932777" />
      <inertia ixx="4.4261481653652295" ixy="0.0" ixz="0.0" iyy="4.4261481653652295" iyz="0.0" izz="0.016566992509164928" />
    </inertial>
    <visual name="stick_BC">
      <origin xyz="0.0 0.0 -50.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="100.0" />
      </geometry>
      <material name="stick" />
    </visual>
    <collision name="stick_BC">
      <origin xyz="0.0 0.0 -50.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="100.0" />
      </geometry>
    </collision>
    <visual name="joint_B">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
      <material name="active_joint" />
    </visual>
    <collision name="joint_B">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_B" type="continuous">
    <parent link="link_1" />
    <child link="link_2" />
    <origin xyz="0.0 50.0 0.0" rpy="0.0 0.0 0.0" />
    <axis xyz="1.0 0.0 0.0" />
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="75.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.007952156404399164" />
      <inertia ixx="0.024850488763747385" ixy="0.0" ixz="0.0" iyy="14.922718502630305" iyz="0.0" izz="14.922718502630305" />
    </inertial>
    <visual name="stick_CD">
      <origin xyz="75.0 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="2.5" length="150.0" />
      </geometry>
      <material name="stick" />
    </visual>
    <collision name="stick_CD">
      <origin xyz="75.0 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="2.5" length="150.0" />
      </geometry>
    </collision>
    <visual name="joint_C">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
      <material name="active_joint" />
    </visual>
    <collision name="joint_C">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_C" type="continuous">
    <parent link="link_2" />
    <child link="link_3" />
    <origin xyz="0.0 0.0 -100.0" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 1.0 0.0" />
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="0.0 -50.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.005301437602932777" />
      <inertia ixx="4.4261481653652295" ixy="0.0" ixz="0.0" iyy="0.016566992509164928" iyz="0.0" izz="4.4261481653652295" />
    </inertial>
    <visual name="stick_DE">
      <origin xyz="0.0 -50.0 0.0" rpy="-1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="100.0" />
      </geometry>
      <material name="stick" />
    </visual>
    <collision name="stick_DE">
      <origin xyz="0.0 -50.0 0.0" rpy="-1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="100.0" />
      </geometry>
    </collision>
    <visual name="joint_D">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
      <material name="passive_joint" />
    </visual>
    <collision name="joint_D">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_D" type="continuous">
    <parent link="link_3" />
    <child link="link_4" />
    <origin xyz="150.0 0.0 0.0" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <link name="link_5">
    <inertial>
      <origin xyz="0.0 0.0 25.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0026507188014663883" />
      <inertia ixx="0.5563748317661221" ixy="0.0" ixz="0.0" iyy="0.5563748317661221" iyz="0.0" izz="0.008283496254582464" />
    </inertial>
    <visual name="stick_EF">
      <origin xyz="0.0 0.0 25.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="50.0" />
      </geometry>
      <material name="stick" />
    </visual>
    <collision name="stick_EF">
      <origin xyz="0.0 0.0 25.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="50.0" />
      </geometry>
    </collision>
    <visual name="joint_E">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
      <material name="passive_joint" />
    </visual>
    <collision name="joint_E">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_E" type="continuous">
    <parent link="link_4" />
    <child link="link_5" />
    <origin xyz="0.0 -100.0 0.0" rpy="0.0 0.0 0.0" />
    <axis xyz="1.0 0.0 0.0" />
  </joint>
  <link name="link_6_ghost">
    <inertial>
      <origin xyz="-50.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0026507188014663883" />
      <inertia ixx="0.008283496254582464" ixy="0.0" ixz="0.0" iyy="2.2130740826826147" iyz="0.0" izz="2.2130740826826147" />
    </inertial>
  </link>
  <joint name="joint_F" type="continuous">
    <parent link="link_5" />
    <child link="link_6_ghost" />
    <origin xyz="0.0 0.0 50.0" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 1.0 0.0" />
  </joint>
  <link name="link_11">
    <inertial>
      <origin xyz="0.0 0.0 -75.0" rpy="0.0 0.0 0.0" />
      <mass value="0.007952156404399164" />
      <inertia ixx="14.922718502630305" ixy="0.0" ixz="0.0" iyy="14.922718502630305" iyz="0.0" izz="0.024850488763747385" />
    </inertial>
    <visual name="stick_KL">
      <origin xyz="0.0 0.0 -75.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="150.0" />
      </geometry>
      <material name="stick" />
    </visual>
    <collision name="stick_KL">
      <origin xyz="0.0 0.0 -75.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="150.0" />
      </geometry>
    </collision>
    <visual name="joint_L">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
      <material name="active_joint" />
    </visual>
    <collision name="joint_L">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_L" type="continuous">
    <parent link="link_0" />
    <child link="link_11" />
    <origin xyz="100.0 0.0 0.0" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 -1.0 0.0" />
  </joint>
  <link name="link_10">
    <inertial>
      <origin xyz="0.0 50.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.005301437602932777" />
      <inertia ixx="4.4261481653652295" ixy="0.0" ixz="0.0" iyy="0.016566992509164928" iyz="0.0" izz="4.4261481653652295" />
    </inertial>
    <visual name="stick_JK">
      <origin xyz="0.0 50.0 0.0" rpy="-1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="100.0" />
      </geometry>
      <material name="stick" />
    </visual>
    <collision name="stick_JK">
      <origin xyz="0.0 50.0 0.0" rpy="-1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="100.0" />
      </geometry>
    </collision>
    <visual name="joint_K">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
      <material name="active_joint" />
    </visual>
    <collision name="joint_K">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_K" type="continuous">
    <parent link="link_11" />
    <child link="link_10" />
    <origin xyz="0.0 0.0 -150.0" rpy="0.0 0.0 0.0" />
    <axis xyz="-1.0 0.0 0.0" />
  </joint>
  <link name="link_9">
    <inertial>
      <origin xyz="-25.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0026507188014663883" />
      <inertia ixx="0.008283496254582464" ixy="0.0" ixz="0.0" iyy="0.5563748317661221" iyz="0.0" izz="0.5563748317661221" />
    </inertial>
    <visual name="stick_IJ">
      <origin xyz="-25.0 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="2.5" length="50.0" />
      </geometry>
      <material name="stick" />
    </visual>
    <collision name="stick_IJ">
      <origin xyz="-25.0 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="2.5" length="50.0" />
      </geometry>
    </collision>
    <visual name="joint_J">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
      <material name="active_joint" />
    </visual>
    <collision name="joint_J">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_J" type="continuous">
    <parent link="link_10" />
    <child link="link_9" />
    <origin xyz="0.0 100.0 0.0" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 0.0 -1.0" />
  </joint>
  <link name="link_8">
    <inertial>
      <origin xyz="0.0 0.0 50.0" rpy="0.0 0.0 0.0" />
      <mass value="0.005301437602932777" />
      <inertia ixx="4.4261481653652295" ixy="0.0" ixz="0.0" iyy="4.4261481653652295" iyz="0.0" izz="0.016566992509164928" />
    </inertial>
    <visual name="stick_HI">
      <origin xyz="0.0 0.0 50.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="100.0" />
      </geometry>
      <material name="stick" />
    </visual>
    <collision name="stick_HI">
      <origin xyz="0.0 0.0 50.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="100.0" />
      </geometry>
    </collision>
    <visual name="joint_I">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
      <material name="passive_joint" />
    </visual>
    <collision name="joint_I">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_I" type="continuous">
    <parent link="link_9" />
    <child link="link_8" />
    <origin xyz="-50.0 0.0 0.0" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 -1.0 0.0" />
  </joint>
  <link name="link_7">
    <inertial>
      <origin xyz="0.0 -75.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.007952156404399164" />
      <inertia ixx="14.922718502630305" ixy="0.0" ixz="0.0" iyy="0.024850488763747385" iyz="0.0" izz="14.922718502630305" />
    </inertial>
    <visual name="stick_GH">
      <origin xyz="0.0 -75.0 0.0" rpy="-1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="150.0" />
      </geometry>
      <material name="stick" />
    </visual>
    <collision name="stick_GH">
      <origin xyz="0.0 -75.0 0.0" rpy="-1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="2.5" length="150.0" />
      </geometry>
    </collision>
    <visual name="joint_H">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
      <material name="passive_joint" />
    </visual>
    <collision name="joint_H">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_H" type="continuous">
    <parent link="link_8" />
    <child link="link_7" />
    <origin xyz="0.0 0.0 100.0" rpy="0.0 0.0 0.0" />
    <axis xyz="-1.0 0.0 0.0" />
  </joint>
  <link name="link_6">
    <inertial>
      <origin xyz="50.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0026507188014663883" />
      <inertia ixx="0.008283496254582464" ixy="0.0" ixz="0.0" iyy="2.2130740826826147" iyz="0.0" izz="2.2130740826826147" />
    </inertial>
    <visual name="stick_FG">
      <origin xyz="50.0 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="2.5" length="100.0" />
      </geometry>
      <material name="stick" />
    </visual>
    <collision name="stick_FG">
      <origin xyz="50.0 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="2.5" length="100.0" />
      </geometry>
    </collision>
    <visual name="joint_G">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
      <material name="passive_joint" />
    </visual>
    <collision name="joint_G">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
    </collision>
    <visual name="joint_F">
      <origin xyz="100.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
      <material name="passive_joint" />
    </visual>
    <collision name="joint_F">
      <origin xyz="100.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <sphere radius="5.0" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_G" type="continuous">
    <parent link="link_7" />
    <child link="link_6" />
    <origin xyz="0.0 -150.0 0.0" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 0.0 -1.0" />
  </joint>
  <lkm:loop knot="trefoil" fixed_link="0" end_effector_link="6" active="A B C J K L" cut="F" link_radius="2.5" joint_radius="5.0" length_unit="0.001" density="2700.0" joint_masses="0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0" payload="0.0">
    <lkm:joint label="A" name="joint_A" reversed="false" />
    <lkm:joint label="B" name="joint_B" reversed="false" />
    <lkm:joint label="C" name="joint_C" reversed="false" />
    <lkm:joint label="D" name="joint_D" reversed="false" />
    <lkm:joint label="E" name="joint_E" reversed="false" />
    <lkm:joint label="F" name="joint_F" reversed="false" />
    <lkm:joint label="G" name="joint_G" reversed="true" />
    <lkm:joint label="H" name="joint_H" reversed="true" />
    <lkm:joint label="I" name="joint_I" reversed="true" />
    <lkm:joint label="J" name="joint_J" reversed="true" />
    <lkm:joint label="K" name="joint_K" reversed="true" />
    <lkm:joint label="L" name="joint_L" reversed="true" />
    <lkm:weld name="loop_closure" type="6D">
      <lkm:frame1 link="link_6_ghost" xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <lkm:frame2 link="link_6" xyz="100.0 0.0 0.0" rpy="0.0 0.0 0.0" />
    </lkm:weld>
  </lkm:loop>
</robot>
