<?xml version="1.0"?>
<!--
  cCub-like lower body with the waist for compliantctl (13 DOF: 5 joints per leg + 3 waist joints:
  pitch (y), roll (x), yaw (z), 0.06 m above the hip axis, driven by the waist differential).
  Table 3.1 lumps pelvis and upper body (5.54 kg); here 1.2 kg stay in the pelvis (hip housing)
  and 4.34 kg with the table's principal inertias ride above the waist.
  Masses and principal inertias [kg, kg m^2]: AMARSi D2.2 Table 3.1 (about each segment's COM,
  axes along the link frame: x forward, y left, z up in the upright standard configuration).
  Link lengths are not published; chosen for a ~1 m tall robot (iCub/cCub class, 1.04 m):
    hip axes 0.068 m either side of the pelvis origin (iCub pelvis width ~0.136 m),
    thigh 0.22 m (hip to knee), calf 0.22 m (knee to ankle), ankle axis 0.05 m above the sole,
    so the hip is 0.49 m above the ground when upright; with the upper body (COM 0.16 m above
    the hip, chest frame 0.26 m above it) the whole robot is about 1 m tall.
  The short links between crossed axes (hip pitch/roll, ankle pitch/roll) carry no mass: Table 3.1
  lumps it into the thigh and the foot.
  Joint order per leg (seed, Fig. 2.2): hip pitch (y), hip roll (x), knee (y), ankle pitch (y),
  ankle roll (x). Right-hand rule, all zero upright (Robotran standard configuration). Positive knee
  = flexion. Limits in rad; effort 55 N m = CSD-17 peak torque (Table 2.3); velocity 10 rad/s.
  Generated once by a script and kept as data; nothing here is executed.
-->
<robot name="ccub_legs_waist">
  <!-- pelvis (hip housing) 1.2 kg of Table 3.1's 5.54 kg: box 0.10 x 0.16 x 0.06 m -->
  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00292" ixy="0" ixz="0" iyy="0.00136" iyz="0" izz="0.00356"/>
    </inertial>
  </link>
  <!-- between the crossed waist axes -->
  <link name="waist_1">
  </link>
  <joint name="waist_pitch" type="revolute">
    <parent link="pelvis"/>
    <child link="waist_1"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="55" velocity="10"/>
  </joint>
  <!-- between the crossed waist axes -->
  <link name="waist_2">
  </link>
  <joint name="waist_roll" type="revolute">
    <parent link="waist_1"/>
    <child link="waist_2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" effort="55" velocity="10"/>
  </joint>
  <!-- upper body: the other 4.34 kg of Table 3.1's 5.54 kg, with its principal inertias; COM 0.10 m above the waist axes -->
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.10" rpy="0 0 0"/>
      <mass value="4.34"/>
      <inertia ixx="0.0253" ixy="0" ixz="0" iyy="0.0085" iyz="0" izz="0.0216"/>
    </inertial>
  </link>
  <joint name="waist_yaw" type="revolute">
    <parent link="waist_2"/>
    <child link="torso"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.8" effort="55" velocity="10"/>
  </joint>
  <link name="chest">
  </link>
  <joint name="chest_fixed" type="fixed">
    <parent link="torso"/>
    <child link="chest"/>
    <origin xyz="0 0 0.20" rpy="0 0 0"/>
  </joint>
  <link name="imu_mount">
  </link>
  <joint name="imu_mount_fixed" type="fixed">
    <parent link="pelvis"/>
    <child link="imu_mount"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/>
  </joint>

  <!-- right leg -->
  <!-- between the crossed hip axes; its mass is in the thigh -->
  <link name="r_hip_1">
  </link>
  <joint name="r_hip_pitch" type="revolute">
    <parent link="pelvis"/>
    <child link="r_hip_1"/>
    <origin xyz="0 -0.068 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="0.6" effort="55" velocity="10"/>
  </joint>
  <!-- thigh (Table 3.1: 2.77 kg); COM 0.09 m below the hip, length 0.22 m -->
  <link name="r_thigh">
    <inertial>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <mass value="2.77"/>
      <inertia ixx="0.0144" ixy="0" ixz="0" iyy="0.0144" iyz="0" izz="0.0007"/>
    </inertial>
  </link>
  <joint name="r_hip_roll" type="revolute">
    <parent link="r_hip_1"/>
    <child link="r_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="55" velocity="10"/>
  </joint>
  <!-- calf (Table 3.1: 2.47 kg); COM 0.09 m below the knee, length 0.22 m -->
  <link name="r_calf">
    <inertial>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <mass value="2.47"/>
      <inertia ixx="0.0154" ixy="0" ixz="0" iyy="0.0148" iyz="0" izz="0.0012"/>
    </inertial>
  </link>
  <joint name="r_knee" type="revolute">
    <parent link="r_thigh"/>
    <child link="r_calf"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.05" upper="2.2" effort="55" velocity="10"/>
  </joint>
  <!-- between the crossed ankle axes; its mass is in the foot -->
  <link name="r_ankle_1">
  </link>
  <joint name="r_ankle_pitch" type="revolute">
    <parent link="r_calf"/>
    <child link="r_ankle_1"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.7" upper="0.7" effort="55" velocity="10"/>
  </joint>
  <!-- foot (Table 3.1: 0.63 kg); COM 0.02 m ahead of and 0.03 m below the ankle -->
  <link name="r_foot">
    <inertial>
      <origin xyz="0.02 0 -0.03" rpy="0 0 0"/>
      <mass value="0.63"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0012" iyz="0" izz="0.0009"/>
    </inertial>
  </link>
  <joint name="r_ankle_roll" type="revolute">
    <parent link="r_ankle_1"/>
    <child link="r_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" effort="55" velocity="10"/>
  </joint>
  <!-- sole frame: 0.05 m below the ankle axes, under the ankle; foot 0.14 x 0.07 m -->
  <link name="r_sole">
  </link>
  <joint name="r_sole_fixed" type="fixed">
    <parent link="r_foot"/>
    <child link="r_sole"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
  </joint>

  <!-- left leg -->
  <!-- between the crossed hip axes; its mass is in the thigh -->
  <link name="l_hip_1">
  </link>
  <joint name="l_hip_pitch" type="revolute">
    <parent link="pelvis"/>
    <child link="l_hip_1"/>
    <origin xyz="0 0.068 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="0.6" effort="55" velocity="10"/>
  </joint>
  <!-- thigh (Table 3.1: 2.77 kg); COM 0.09 m below the hip, length 0.22 m -->
  <link name="l_thigh">
    <inertial>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <mass value="2.77"/>
      <inertia ixx="0.0144" ixy="0" ixz="0" iyy="0.0144" iyz="0" izz="0.0007"/>
    </inertial>
  </link>
  <joint name="l_hip_roll" type="revolute">
    <parent link="l_hip_1"/>
    <child link="l_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="55" velocity="10"/>
  </joint>
  <!-- calf (Table 3.1: 2.47 kg); COM 0.09 m below the knee, length 0.22 m -->
  <link name="l_calf">
    <inertial>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <mass value="2.47"/>
      <inertia ixx="0.0154" ixy="0" ixz="0" iyy="0.0148" iyz="0" izz="0.0012"/>
    </inertial>
  </link>
  <joint name="l_knee" type="revolute">
    <parent link="l_thigh"/>
    <child link="l_calf"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.05" upper="2.2" effort="55" velocity="10"/>
  </joint>
  <!-- between the crossed ankle axes; its mass is in the foot -->
  <link name="l_ankle_1">
  </link>
  <joint name="l_ankle_pitch" type="revolute">
    <parent link="l_calf"/>
    <child link="l_ankle_1"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.7" upper="0.7" effort="55" velocity="10"/>
  </joint>
  <!-- foot (Table 3.1: 0.63 kg); COM 0.02 m ahead of and 0.03 m below the ankle -->
  <link name="l_foot">
    <inertial>
      <origin xyz="0.02 0 -0.03" rpy="0 0 0"/>
      <mass value="0.63"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0012" iyz="0" izz="0.0009"/>
    </inertial>
  </link>
  <joint name="l_ankle_roll" type="revolute">
    <parent link="l_ankle_1"/>
    <child link="l_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" effort="55" velocity="10"/>
  </joint>
  <!-- sole frame: 0.05 m below the ankle axes, under the ankle; foot 0.14 x 0.07 m -->
  <link name="l_sole">
  </link>
  <joint name="l_sole_fixed" type="fixed">
    <parent link="l_foot"/>
    <child link="l_sole"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
  </joint>
</robot>
