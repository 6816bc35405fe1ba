<?xml version='1.0' encoding='utf-8'?>
<robot name="subject01">
  <link name="ground" />
  <link name="pelvis">
    <inertial>
      <origin xyz="-0.0724376 0.0 0.0" rpy="0 0 0" />
      <mass value="11.3751712907406" />
      <inertia ixx="0.0992925" iyy="0.0841282" izz="0.0559245" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="pelvis_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/sacrum.stl" scale="1.02458 1.02458 1.02458" />
      </geometry>
    </visual>
    <visual name="pelvis_visual_1">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/pelvis.stl" scale="1.02458 1.02458 1.02458" />
      </geometry>
    </visual>
    <visual name="pelvis_visual_2">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/l_pelvis.stl" scale="1.02458 1.02458 1.02458" />
      </geometry>
    </visual>
  </link>
  <link name="femur_r">
    <inertial>
      <origin xyz="0.0 -0.195031 0.0" rpy="0 0 0" />
      <mass value="8.98403823076288" />
      <inertia ixx="0.129331" iyy="0.0339024" izz="0.136382" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="femur_r_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/femur_r.stl" scale="1.14724 1.14724 1.14724" />
      </geometry>
    </visual>
    <visual name="femur_r_visual_1">
      <origin xyz="-0.00516241539117801 -0.45410133579340545 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/knee_femur_subchondral_r.stl" scale="1.2135248917034425 1.2135248917034425 1.2135248917034425" />
      </geometry>
    </visual>
    <collision name="femur_r_collision_0">
      <origin xyz="-0.00516241539117801 -0.45410133579340545 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/knee_femur_subchondral_r.stl" scale="1.2135248917034425 1.2135248917034425 1.2135248917034425" />
      </geometry>
    </collision>
  </link>
  <link name="tibia_r">
    <inertial>
      <origin xyz="0.0 -0.184557 0.0" rpy="0 0 0" />
      <mass value="3.58100089669871" />
      <inertia ixx="0.0486804" iyy="0.00492599" izz="0.0493565" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="tibia_r_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/tibia_r.stl" scale="0.988523 0.988523 0.988523" />
      </geometry>
    </visual>
    <visual name="tibia_r_visual_1">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/fibula.stl" scale="0.988523 0.988523 0.988523" />
      </geometry>
    </visual>
    <visual name="tibia_r_visual_2">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/knee_tibia_subchondral_r.stl" scale="1.2135248917034425 1.2135248917034425 1.2135248917034425" />
      </geometry>
    </visual>
    <visual name="tibia_r_visual_3">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/knee_tibia_cartilage_r.stl" scale="1.2135248917034425 1.2135248917034425 1.2135248917034425" />
      </geometry>
    </visual>
    <visual name="tibia_r_visual_4">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/knee_fibula_bone_r.stl" scale="1.2135248917034425 1.2135248917034425 1.2135248917034425" />
      </geometry>
    </visual>
    <collision name="tibia_r_collision_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/knee_tibia_subchondral_r.stl" scale="1.2135248917034425 1.2135248917034425 1.2135248917034425" />
      </geometry>
    </collision>
  </link>
  <link name="talus_r">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <mass value="0.0965880214888392" />
      <inertia ixx="0.00096588" iyy="0.00096588" izz="0.00096588" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="talus_r_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/talus.stl" scale="1.11398 1.11398 1.11398" />
      </geometry>
    </visual>
  </link>
  <link name="calcn_r">
    <inertial>
      <origin xyz="0.102708 0.0308125 0.0" rpy="0 0 0" />
      <mass value="1.20735026861049" />
      <inertia ixx="0.00135223" iyy="0.00376693" izz="0.00396011" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="calcn_r_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/foot.stl" scale="1.02708 1.02708 1.02708" />
      </geometry>
    </visual>
  </link>
  <link name="toes_r">
    <inertial>
      <origin xyz="0.0355371 0.00616251 -0.017974" rpy="0 0 0" />
      <mass value="0.209209654544826" />
      <inertia ixx="9.6588e-05" iyy="0.000193176" izz="9.6588e-05" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="toes_r_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/bofoot.stl" scale="1.02708 1.02708 1.02708" />
      </geometry>
    </visual>
  </link>
  <link name="femur_l">
    <inertial>
      <origin xyz="0.0 -0.195031 0.0" rpy="0 0 0" />
      <mass value="8.98403823076288" />
      <inertia ixx="0.129331" iyy="0.0339024" izz="0.136382" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="femur_l_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/femur_l.stl" scale="1.14724 1.14724 1.14724" />
      </geometry>
    </visual>
    <visual name="femur_l_visual_1">
      <origin xyz="-0.00516241539117801 -0.45410133579340545 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/knee_femur_subchondral_l.stl" scale="1.2135248917034425 1.2135248917034425 1.2135248917034425" />
      </geometry>
    </visual>
    <collision name="femur_l_collision_0">
      <origin xyz="-0.00516241539117801 -0.45410133579340545 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/knee_femur_subchondral_l.stl" scale="1.2135248917034425 1.2135248917034425 1.2135248917034425" />
      </geometry>
    </collision>
  </link>
  <link name="tibia_l">
    <inertial>
      <origin xyz="0.0 -0.184557 0.0" rpy="0 0 0" />
      <mass value="3.58100089669871" />
      <inertia ixx="0.0486804" iyy="0.00492599" izz="0.0493565" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="tibia_l_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/tibia_l.stl" scale="0.988523 0.988523 0.988523" />
      </geometry>
    </visual>
    <visual name="tibia_l_visual_1">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/l_fibula.stl" scale="0.988523 0.988523 0.988523" />
      </geometry>
    </visual>
    <visual name="tibia_l_visual_2">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/knee_tibia_subchondral_l.stl" scale="1.2135248917034425 1.2135248917034425 1.2135248917034425" />
      </geometry>
    </visual>
    <visual name="tibia_l_visual_3">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/knee_tibia_cartilage_l.stl" scale="1.2135248917034425 1.2135248917034425 1.2135248917034425" />
      </geometry>
    </visual>
    <visual name="tibia_l_visual_4">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/knee_fibula_bone_l.stl" scale="1.2135248917034425 1.2135248917034425 1.2135248917034425" />
      </geometry>
    </visual>
    <collision name="tibia_l_collision_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/knee_tibia_subchondral_l.stl" scale="1.2135248917034425 1.2135248917034425 1.2135248917034425" />
      </geometry>
    </collision>
  </link>
  <link name="talus_l">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <mass value="0.0965880214888392" />
      <inertia ixx="0.00096588" iyy="0.00096588" izz="0.00096588" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="talus_l_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/l_talus.stl" scale="1.11398 1.11398 1.11398" />
      </geometry>
    </visual>
  </link>
  <link name="calcn_l">
    <inertial>
      <origin xyz="0.102708 0.0308125 0.0" rpy="0 0 0" />
      <mass value="1.20735026861049" />
      <inertia ixx="0.00135223" iyy="0.00376693" izz="0.00396011" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="calcn_l_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/l_foot.stl" scale="1.02708 1.02708 1.02708" />
      </geometry>
    </visual>
  </link>
  <link name="toes_l">
    <inertial>
      <origin xyz="0.0355371 0.00616251 0.017974" rpy="0 0 0" />
      <mass value="0.209209654544826" />
      <inertia ixx="9.6588e-05" iyy="0.000193176" izz="9.6588e-05" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="toes_l_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/l_bofoot.stl" scale="1.02708 1.02708 1.02708" />
      </geometry>
    </visual>
  </link>
  <link name="torso">
    <inertial>
      <origin xyz="-0.0323916 0.34551 0.0" rpy="0 0 0" />
      <mass value="33.0684545650479" />
      <inertia ixx="1.42419" iyy="0.729723" izz="1.38256" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="torso_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/hat_spine.stl" scale="1.07972 1.07972 1.07972" />
      </geometry>
    </visual>
    <visual name="torso_visual_1">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/hat_jaw.stl" scale="1.07972 1.07972 1.07972" />
      </geometry>
    </visual>
    <visual name="torso_visual_2">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/hat_skull.stl" scale="1.07972 1.07972 1.07972" />
      </geometry>
    </visual>
    <visual name="torso_visual_3">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://subject01/meshes/hat_ribs.stl" scale="1.07972 1.07972 1.07972" />
      </geometry>
    </visual>
  </link>
  <link name="pelvis_tx_link" />
  <link name="pelvis_ty_link" />
  <link name="pelvis_tz_link" />
  <link name="pelvis_tilt_link" />
  <link name="pelvis_list_link" />
  <link name="pelvis_rotation_link" />
  <link name="hip_flexion_r_link" />
  <link name="hip_adduction_r_link" />
  <link name="hip_rotation_r_link" />
  <link name="knee_r_translation_x_link" />
  <link name="knee_r_translation_y_link" />
  <link name="knee_angle_r_link" />
  <link name="knee_adduction_r_link" />
  <link name="ankle_angle_r_link" />
  <link name="subtalar_angle_r_link" />
  <link name="mtp_angle_r_link" />
  <link name="hip_flexion_l_link" />
  <link name="hip_adduction_l_link" />
  <link name="hip_rotation_l_link" />
  <link name="knee_l_translation_x_link" />
  <link name="knee_l_translation_y_link" />
  <link name="knee_angle_l_link" />
  <link name="knee_adduction_l_link" />
  <link name="ankle_angle_l_link" />
  <link name="subtalar_angle_l_link" />
  <link name="mtp_angle_l_link" />
  <link name="lumbar_extension_link" />
  <link name="lumbar_bending_link" />
  <link name="lumbar_rotation_link" />
  <joint name="pelvis_tx" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="ground" />
    <child link="pelvis_tx_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-5.0" upper="5.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pelvis_ty" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis_tx_link" />
    <child link="pelvis_ty_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.0" upper="2.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pelvis_tz" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis_ty_link" />
    <child link="pelvis_tz_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-3.0" upper="3.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pelvis_tilt" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis_tz_link" />
    <child link="pelvis_tilt_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-1.57079633" upper="1.57079633" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pelvis_list" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis_tilt_link" />
    <child link="pelvis_list_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-1.57079633" upper="1.57079633" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pelvis_rotation" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis_list_link" />
    <child link="pelvis_rotation_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.57079633" upper="1.57079633" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="ground_pelvis_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis_rotation_link" />
    <child link="pelvis" />
  </joint>
  <joint name="hip_flexion_r" type="revolute">
    <origin xyz="-0.0724376 -0.0677245 0.0855522" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis" />
    <child link="hip_flexion_r_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-2.0943951" upper="2.0943951" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="hip_adduction_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="hip_flexion_r_link" />
    <child link="hip_adduction_r_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-2.0943951" upper="2.0943951" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="hip_rotation_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="hip_adduction_r_link" />
    <child link="hip_rotation_r_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-2.0943951" upper="2.0943951" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="hip_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="hip_rotation_r_link" />
    <child link="femur_r" />
  </joint>
  <joint name="knee_r_translation_x" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="femur_r" />
    <child link="knee_r_translation_x_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_r_translation_y" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_r_translation_x_link" />
    <child link="knee_r_translation_y_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_angle_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_r_translation_y_link" />
    <child link="knee_angle_r_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-2.0943951" upper="0.17453293" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_adduction_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_angle_r_link" />
    <child link="knee_adduction_r_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-0.5" upper="0.5" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_adduction_r_link" />
    <child link="tibia_r" />
  </joint>
  <joint name="ankle_angle_r" type="revolute">
    <origin xyz="0.0 -0.425065 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="tibia_r" />
    <child link="ankle_angle_r_link" />
    <axis xyz="-0.10501354951145875 -0.17402244919041737 0.9791263154449344" />
    <limit lower="-1.57079633" upper="1.57079633" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="ankle_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="ankle_angle_r_link" />
    <child link="talus_r" />
  </joint>
  <joint name="subtalar_angle_r" type="revolute">
    <origin xyz="-0.0543287 -0.0467314 0.00882271" rpy="0.0 -0.0 0.0" />
    <parent link="talus_r" />
    <child link="subtalar_angle_r_link" />
    <axis xyz="0.7871796068877029 0.6047474576089907 -0.12094948952179817" />
    <limit lower="-1.57079633" upper="1.57079633" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="subtalar_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="subtalar_angle_r_link" />
    <child link="calcn_r" />
  </joint>
  <joint name="mtp_angle_r" type="revolute">
    <origin xyz="0.183643 -0.00205417 0.00110925" rpy="0.0 -0.0 0.0" />
    <parent link="calcn_r" />
    <child link="mtp_angle_r_link" />
    <axis xyz="-0.5809543982451424 0.0 0.8139361075413872" />
    <limit lower="-1.57079633" upper="1.57079633" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="mtp_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="mtp_angle_r_link" />
    <child link="toes_r" />
  </joint>
  <joint name="hip_flexion_l" type="revolute">
    <origin xyz="-0.0724376 -0.0677245 -0.0855522" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis" />
    <child link="hip_flexion_l_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-2.0943951" upper="2.0943951" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="hip_adduction_l" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="hip_flexion_l_link" />
    <child link="hip_adduction_l_link" />
    <axis xyz="-1.0 0.0 0.0" />
    <limit lower="-2.0943951" upper="2.0943951" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="hip_rotation_l" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="hip_adduction_l_link" />
    <child link="hip_rotation_l_link" />
    <axis xyz="0.0 -1.0 0.0" />
    <limit lower="-2.0943951" upper="2.0943951" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="hip_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="hip_rotation_l_link" />
    <child link="femur_l" />
  </joint>
  <joint name="knee_l_translation_x" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="femur_l" />
    <child link="knee_l_translation_x_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_l_translation_y" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_l_translation_x_link" />
    <child link="knee_l_translation_y_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_angle_l" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_l_translation_y_link" />
    <child link="knee_angle_l_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-2.0943951" upper="0.17453293" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_adduction_l" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_angle_l_link" />
    <child link="knee_adduction_l_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-0.5" upper="0.5" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_adduction_l_link" />
    <child link="tibia_l" />
  </joint>
  <joint name="ankle_angle_l" type="revolute">
    <origin xyz="0.0 -0.425065 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="tibia_l" />
    <child link="ankle_angle_l_link" />
    <axis xyz="0.10501354951145875 0.17402244919041737 0.9791263154449344" />
    <limit lower="-1.04719755" upper="1.04719755" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="ankle_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="ankle_angle_l_link" />
    <child link="talus_l" />
  </joint>
  <joint name="subtalar_angle_l" type="revolute">
    <origin xyz="-0.0543287 -0.0467314 -0.00882271" rpy="0.0 -0.0 0.0" />
    <parent link="talus_l" />
    <child link="subtalar_angle_l_link" />
    <axis xyz="-0.7871796068877029 -0.6047474576089907 -0.12094948952179817" />
    <limit lower="-1.57079633" upper="1.57079633" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="subtalar_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="subtalar_angle_l_link" />
    <child link="calcn_l" />
  </joint>
  <joint name="mtp_angle_l" type="revolute">
    <origin xyz="0.183643 -0.00205417 -0.00110925" rpy="0.0 -0.0 0.0" />
    <parent link="calcn_l" />
    <child link="mtp_angle_l_link" />
    <axis xyz="0.5809543982451424 0.0 0.8139361075413872" />
    <limit lower="-1.04719755" upper="1.04719755" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="mtp_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="mtp_angle_l_link" />
    <child link="toes_l" />
  </joint>
  <joint name="lumbar_extension" type="revolute">
    <origin xyz="-0.103175 0.083503 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis" />
    <child link="lumbar_extension_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-1.57079633" upper="1.57079633" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="lumbar_bending" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="lumbar_extension_link" />
    <child link="lumbar_bending_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-1.57079633" upper="1.57079633" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="lumbar_rotation" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="lumbar_bending_link" />
    <child link="lumbar_rotation_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.57079633" upper="1.57079633" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="back_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="lumbar_rotation_link" />
    <child link="torso" />
  </joint>
</robot>