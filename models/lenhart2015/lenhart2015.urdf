<?xml version='1.0' encoding='utf-8'?>
<robot name="lenhart2015">
  <link name="ground" />
  <link name="pelvis">
    <inertial>
      <origin xyz="-0.10678971290091625 -0.02735758421478861 0.0" rpy="0 0 0" />
      <mass value="6.841477871443622" />
      <inertia ixx="0.044093335089567955" iyy="0.05004344046364593" izz="0.05493026870389883" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="pelvis_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/pelvis.stl" scale="1.1958534479385918 1.0605359053647314 1.1958534479385918" />
      </geometry>
    </visual>
    <visual name="pelvis_visual_1">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/sacrum.stl" scale="1.1958534479385918 1.0605359053647314 1.1958534479385918" />
      </geometry>
    </visual>
  </link>
  <link name="femur_r">
    <inertial>
      <origin xyz="0.0 -0.1500352601468932 0.0" rpy="0 0 0" />
      <mass value="8.274697049525814" />
      <inertia ixx="0.12023256811614236" iyy="0.024660581394428907" izz="0.12023256811614236" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="femur_r_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/generic_femur_r.stl" scale="0.9450112247703967 0.9450112247703967 0.9450112247703967" />
      </geometry>
    </visual>
  </link>
  <link name="femur_distal_r">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <mass value="0.00816649104320337" />
      <inertia ixx="0.000816649104320337" iyy="0.000816649104320337" izz="0.000816649104320337" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="femur_distal_r_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/lenhart2015_femur_subchondral.stl" scale="1.0 1.0 1.0" />
      </geometry>
    </visual>
    <collision name="femur_distal_r_collision_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/lenhart2015_femur_subchondral.stl" scale="1.0 1.0 1.0" />
      </geometry>
    </collision>
  </link>
  <link name="patella_r">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <mass value="0.3981164383561643" />
      <inertia ixx="1.3066385669125391e-05" iyy="6.043203371970493e-05" izz="6.043203371970493e-05" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="patella_r_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/lenhart2015_patella_bone.stl" scale="1.0 1.0 1.0" />
      </geometry>
    </visual>
    <visual name="patella_r_visual_1">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/lenhart2015_patella_cartilage.stl" scale="1.0 1.0 1.0" />
      </geometry>
    </visual>
  </link>
  <link name="tibia_proximal_r">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0 0 0" />
      <mass value="0.00816649104320337" />
      <inertia ixx="0.000816649104320337" iyy="0.000816649104320337" izz="0.000816649104320337" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="tibia_proximal_r_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/lenhart2015_tibia_subchondral.stl" scale="1.0 1.0 1.0" />
      </geometry>
    </visual>
    <visual name="tibia_proximal_r_visual_1">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/lenhart2015_tibia_cartilage.stl" scale="1.0 1.0 1.0" />
      </geometry>
    </visual>
    <visual name="tibia_proximal_r_visual_2">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/lenhart2015_fibula_bone.stl" scale="1.0 1.0 1.0" />
      </geometry>
    </visual>
    <visual name="tibia_proximal_r_visual_3">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/lenhart2015_tibia_bone.stl" scale="1.0 1.0 1.0" />
      </geometry>
    </visual>
    <collision name="tibia_proximal_r_collision_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/lenhart2015_tibia_subchondral.stl" scale="1.0 1.0 1.0" />
      </geometry>
    </collision>
  </link>
  <link name="tibia_r">
    <inertial>
      <origin xyz="0.0 -0.17313251949432718 0.0" rpy="0 0 0" />
      <mass value="2.6520679662802946" />
      <inertia ixx="0.02490538241449558" iyy="0.004281377949650111" izz="0.02592819754615525" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
  </link>
  <link name="talus_r">
    <inertial>
      <origin xyz="0.0055454674789841155 0.002319013673029721 0.0" rpy="0 0 0" />
      <mass value="0.03674920969441516" />
      <inertia ixx="2.4906212621582962e-06" iyy="8.302070873860989e-07" izz="2.4906212621582962e-06" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="talus_r_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/talus_rv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
  </link>
  <link name="calcn_r">
    <inertial>
      <origin xyz="0.10270709904485761 0.015728962304027674 0.0" rpy="0 0 0" />
      <mass value="1.0085616438356162" />
      <inertia ixx="0.0010535327938929594" iyy="0.0026807386851697133" izz="0.003108295335173554" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="calcn_r_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/calcaneous_rv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_r_visual_1">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/navicular_rv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_r_visual_2">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/cuboid_rv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_r_visual_3">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/first_cuneiform_rv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_r_visual_4">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/second_cuneiform_rv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_r_visual_5">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/third_cuneiform_rv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_r_visual_6">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/metatarsal1_rv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_r_visual_7">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/metatarsal2_rv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_r_visual_8">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/metatarsal3_rv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_r_visual_9">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/metatarsal4_rv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_r_visual_10">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/metatarsal5_rv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
  </link>
  <link name="toes_r">
    <inertial>
      <origin xyz="0.030953791200874974 -0.0026214937173379455 0.010586801550787858" rpy="0 0 0" />
      <mass value="0.16128819810326656" />
      <inertia ixx="0.00016770183165199198" iyy="0.0004292170641786131" izz="0.0004939732169947289" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
  </link>
  <link name="femur_l">
    <inertial>
      <origin xyz="0.0 -0.1500352601468932 0.0" rpy="0 0 0" />
      <mass value="8.274697049525814" />
      <inertia ixx="0.12023256811614236" iyy="0.024660581394428907" izz="0.12023256811614236" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="femur_l_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/femur_l.stl" scale="0.9252183627908708 0.9252183627908708 0.9252183627908708" />
      </geometry>
    </visual>
    <visual name="femur_l_visual_1">
      <origin xyz="-4.44104814145696e-07 -0.3741814363716979 0.0011706232813375184" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/knee_femur_subchondral_l.stl" scale="0.9998899657681216 0.9998899657681216 0.9998899657681216" />
      </geometry>
    </visual>
    <collision name="femur_l_collision_0">
      <origin xyz="-4.44104814145696e-07 -0.3741814363716979 0.0011706232813375184" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/knee_femur_subchondral_l.stl" scale="0.9998899657681216 0.9998899657681216 0.9998899657681216" />
      </geometry>
    </collision>
  </link>
  <link name="patella_l">
    <inertial>
      <origin xyz="0.0016653930530235673 0.02442576477767899 0.0" rpy="0 0 0" />
      <mass value="0.3981164383561643" />
      <inertia ixx="1.1185205304197256e-05" iyy="5.173157453191232e-05" izz="5.173157453191232e-05" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="patella_l_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/patella_l.stl" scale="0.9252183627908708 0.9252183627908708 0.9252183627908708" />
      </geometry>
    </visual>
  </link>
  <link name="tibia_l">
    <inertial>
      <origin xyz="0.0 -0.17313251949432718 0.0" rpy="0 0 0" />
      <mass value="2.6520679662802946" />
      <inertia ixx="0.02490538241449558" iyy="0.004281377949650111" izz="0.02592819754615525" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="tibia_l_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/tibia_l.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="tibia_l_visual_1">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/fibula_l.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="tibia_l_visual_2">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/knee_tibia_subchondral_l.stl" scale="0.9998899657681216 0.9998899657681216 0.9998899657681216" />
      </geometry>
    </visual>
    <visual name="tibia_l_visual_3">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/knee_tibia_cartilage_l.stl" scale="0.9998899657681216 0.9998899657681216 0.9998899657681216" />
      </geometry>
    </visual>
    <visual name="tibia_l_visual_4">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/knee_fibula_bone_l.stl" scale="0.9998899657681216 0.9998899657681216 0.9998899657681216" />
      </geometry>
    </visual>
    <collision name="tibia_l_collision_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/knee_tibia_subchondral_l.stl" scale="0.9998899657681216 0.9998899657681216 0.9998899657681216" />
      </geometry>
    </collision>
  </link>
  <link name="talus_l">
    <inertial>
      <origin xyz="0.0055454674789841155 0.002319013673029721 0.0" rpy="0 0 0" />
      <mass value="0.03674920969441516" />
      <inertia ixx="2.4906212621582962e-06" iyy="8.302070873860989e-07" izz="2.4906212621582962e-06" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="talus_l_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/talus_lv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
  </link>
  <link name="calcn_l">
    <inertial>
      <origin xyz="0.10270709904485761 0.015728962304027674 0.0" rpy="0 0 0" />
      <mass value="1.0085616438356162" />
      <inertia ixx="0.0010535327938929594" iyy="0.0026807386851697133" izz="0.003108295335173554" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
    <visual name="calcn_l_visual_0">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/calcaneous_lv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_l_visual_1">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/navicular_lv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_l_visual_2">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/cuboid_lv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_l_visual_3">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/first_cuneiform_lv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_l_visual_4">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/second_cuneiform_lv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_l_visual_5">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/third_cuneiform_lv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_l_visual_6">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/metatarsal1_lv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_l_visual_7">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/metatarsal2_lv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_l_visual_8">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/metatarsal3_lv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_l_visual_9">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/metatarsal4_lv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
    <visual name="calcn_l_visual_10">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <geometry>
        <mesh filename="package://lenhart2015/meshes/metatarsal5_lv.stl" scale="1.0082668143607483 1.0082668143607483 1.0082668143607483" />
      </geometry>
    </visual>
  </link>
  <link name="toes_l">
    <inertial>
      <origin xyz="0.030953791200874974 -0.0026214937173379455 -0.010586801550787858" rpy="0 0 0" />
      <mass value="0.16128819810326656" />
      <inertia ixx="0.00016770183165199198" iyy="0.0004292170641786131" izz="0.0004939732169947289" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
  </link>
  <link name="torso">
    <inertial>
      <origin xyz="0.0 0.2052604576262213 0.0" rpy="0 0 0" />
      <mass value="19.77719968387776" />
      <inertia ixx="0.3599960748155953" iyy="0.22610727081138035" izz="0.4871401738672286" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
  </link>
  <link name="neckhead">
    <inertial>
      <origin xyz="0.02305236033518891 0.12927011272546335 0.0" rpy="0 0 0" />
      <mass value="4.250658587987354" />
      <inertia ixx="0.015942925648046388" iyy="0.010945686211713775" izz="0.014752085216982307" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
  </link>
  <link name="humerus_r">
    <inertial>
      <origin xyz="0.0 -0.1512730676086548 0.0" rpy="0 0 0" />
      <mass value="1.659839304531085" />
      <inertia ixx="0.008249713442288142" iyy="0.0028458956216029993" izz="0.009260037464225825" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
  </link>
  <link name="ulna_r">
    <inertial>
      <origin xyz="0.0 -0.10122852984247747 0.0" rpy="0 0 0" />
      <mass value="0.49611433087460477" />
      <inertia ixx="0.0017063657408743257" iyy="0.0003560209412087553" izz="0.0018509632428862963" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
  </link>
  <link name="radius_r">
    <inertial>
      <origin xyz="0.0 -0.10122852984247747 0.0" rpy="0 0 0" />
      <mass value="0.49611433087460477" />
      <inertia ixx="0.0017063657408743257" iyy="0.0003560209412087553" izz="0.0018509632428862963" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
  </link>
  <link name="hand_r">
    <inertial>
      <origin xyz="0.0 -0.05719275452913092 0.0" rpy="0 0 0" />
      <mass value="0.3736169652265542" />
      <inertia ixx="0.0005138684135246113" iyy="0.0003151188589663255" izz="0.0007719547916176895" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
  </link>
  <link name="humerus_l">
    <inertial>
      <origin xyz="0.0 -0.1512730676086548 0.0" rpy="0 0 0" />
      <mass value="1.659839304531085" />
      <inertia ixx="0.008249713442288142" iyy="0.0028458956216029993" izz="0.009260037464225825" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
  </link>
  <link name="ulna_l">
    <inertial>
      <origin xyz="0.0 -0.10122852984247747 0.0" rpy="0 0 0" />
      <mass value="0.49611433087460477" />
      <inertia ixx="0.0017063657408743257" iyy="0.0003560209412087553" izz="0.0018509632428862963" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
  </link>
  <link name="radius_l">
    <inertial>
      <origin xyz="0.0 -0.10122852984247747 0.0" rpy="0 0 0" />
      <mass value="0.49611433087460477" />
      <inertia ixx="0.0017063657408743257" iyy="0.0003560209412087553" izz="0.0018509632428862963" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
  </link>
  <link name="hand_l">
    <inertial>
      <origin xyz="0.0 -0.05719275452913092 0.0" rpy="0 0 0" />
      <mass value="0.3736169652265542" />
      <inertia ixx="0.0005138684135246113" iyy="0.0003151188589663255" izz="0.0007719547916176895" ixy="0.0" ixz="0.0" iyz="0.0" />
    </inertial>
  </link>
  <link name="pelvis_tx_link" />
  <link name="pelvis_ty_link" />
  <link name="pelvis_tz_link" />
  <link name="pelvis_tilt_link" />
  <link name="pelvis_list_link" />
  <link name="pelvis_rot_link" />
  <link name="hip_flex_r_link" />
  <link name="hip_add_r_link" />
  <link name="hip_rot_r_link" />
  <link name="pf_tx_r_link" />
  <link name="pf_ty_r_link" />
  <link name="pf_tz_r_link" />
  <link name="pf_flex_r_link" />
  <link name="pf_rot_r_link" />
  <link name="pf_tilt_r_link" />
  <link name="knee_tx_r_link" />
  <link name="knee_ty_r_link" />
  <link name="knee_tz_r_link" />
  <link name="knee_flex_r_link" />
  <link name="knee_add_r_link" />
  <link name="knee_rot_r_link" />
  <link name="ankle_flex_r_link" />
  <link name="subt_angle_r_link" />
  <link name="mtp_angle_r_link" />
  <link name="hip_flex_l_link" />
  <link name="hip_add_l_link" />
  <link name="hip_rot_l_link" />
  <link name="pf_l_tx_link" />
  <link name="pf_l_ty_link" />
  <link name="pf_l_r3_link" />
  <link name="knee_l_translation_x_link" />
  <link name="knee_l_translation_y_link" />
  <link name="knee_l_translation_z_link" />
  <link name="knee_l_rotation_1_link" />
  <link name="knee_l_rotation_2_link" />
  <link name="knee_l_rotation_3_link" />
  <link name="knee_adduction_l_link" />
  <link name="ankle_l_rotation_1_link" />
  <link name="subtalar_l_rotation_1_link" />
  <link name="mtp_l_rotation_1_link" />
  <link name="lumbar_ext_link" />
  <link name="lumbar_latbend_link" />
  <link name="lumbar_rot_link" />
  <link name="neck_ext_link" />
  <link name="neck_latbend_link" />
  <link name="neck_rot_link" />
  <link name="arm_add_r_link" />
  <link name="arm_flex_r_link" />
  <link name="arm_rot_r_link" />
  <link name="elbow_flex_r_link" />
  <link name="pro_sup_r_link" />
  <link name="wrist_flex_r_link" />
  <link name="arm_add_l_link" />
  <link name="arm_flex_l_link" />
  <link name="arm_rot_l_link" />
  <link name="elbow_flex_l_link" />
  <link name="pro_sup_l_link" />
  <link name="wrist_flex_l_link" />
  <link name="knee_flex_l_carrier" />
  <link name="ankle_flex_l_carrier" />
  <link name="subt_angle_l_carrier" />
  <link name="mtp_angle_l_carrier" />
  <joint name="pelvis_tx" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="ground" />
    <child link="pelvis_tx_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-10.0" upper="10.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pelvis_ty" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis_tx_link" />
    <child link="pelvis_ty_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-10.0" upper="10.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pelvis_tz" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis_ty_link" />
    <child link="pelvis_tz_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-10.0" upper="10.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pelvis_tilt" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis_tz_link" />
    <child link="pelvis_tilt_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-4.712388980385" upper="4.712388980385" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pelvis_list" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis_tilt_link" />
    <child link="pelvis_list_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-4.712388980385" upper="4.712388980385" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pelvis_rot" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis_list_link" />
    <child link="pelvis_rot_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-4.712388980385" upper="4.712388980385" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="gnd_pelvis_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis_rot_link" />
    <child link="pelvis" />
  </joint>
  <joint name="hip_flex_r" type="revolute">
    <origin xyz="-0.06729784863619219 -0.08324146321207777 0.09239163738773559" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis" />
    <child link="hip_flex_r_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-1.047197551197" upper="2.617993877991" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="hip_add_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="hip_flex_r_link" />
    <child link="hip_add_r_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-1.047197551197" upper="1.047197551197" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="hip_rot_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="hip_add_r_link" />
    <child link="hip_rot_r_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.047197551197" upper="1.047197551197" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="hip_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="hip_rot_r_link" />
    <child link="femur_r" />
  </joint>
  <joint name="femur_femur_distal_r" type="fixed">
    <origin xyz="-0.005551356437663364 -0.3741814363716979 -0.0011706232813375212" rpy="0.0 -0.0 0.0" />
    <parent link="femur_r" />
    <child link="femur_distal_r" />
  </joint>
  <joint name="pf_tx_r" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="femur_distal_r" />
    <child link="pf_tx_r_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-0.2" upper="0.2" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pf_ty_r" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pf_tx_r_link" />
    <child link="pf_ty_r_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-0.2" upper="0.2" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pf_tz_r" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pf_ty_r_link" />
    <child link="pf_tz_r_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-0.2" upper="0.2" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pf_flex_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pf_tz_r_link" />
    <child link="pf_flex_r_link" />
    <axis xyz="-0.0 -0.0 -1.0" />
    <limit lower="-1.570796326795" upper="1.570796326795" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pf_rot_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pf_flex_r_link" />
    <child link="pf_rot_r_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-1.570796326795" upper="1.570796326795" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pf_tilt_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pf_rot_r_link" />
    <child link="pf_tilt_r_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-0.872664625997" upper="0.872664625997" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pf_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pf_tilt_r_link" />
    <child link="patella_r" />
  </joint>
  <joint name="knee_tx_r" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="femur_distal_r" />
    <child link="knee_tx_r_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-0.2" upper="0.2" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_ty_r" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_tx_r_link" />
    <child link="knee_ty_r_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-0.2" upper="0.2" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_tz_r" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_ty_r_link" />
    <child link="knee_tz_r_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-0.2" upper="0.2" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_flex_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_tz_r_link" />
    <child link="knee_flex_r_link" />
    <axis xyz="-0.0 -0.0 -1.0" />
    <limit lower="-0.174532925199433" upper="2.79252680319093" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_add_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_flex_r_link" />
    <child link="knee_add_r_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-0.872664625997" upper="0.872664625997" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_rot_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_add_r_link" />
    <child link="knee_rot_r_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-0.872664625997" upper="0.872664625997" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_rot_r_link" />
    <child link="tibia_proximal_r" />
  </joint>
  <joint name="tibia_tibia_proximal_r" type="fixed">
    <origin xyz="0.006 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="tibia_proximal_r" />
    <child link="tibia_r" />
  </joint>
  <joint name="ankle_flex_r" type="revolute">
    <origin xyz="-0.010082668143607483 -0.4033067257442993 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="tibia_r" />
    <child link="ankle_flex_r_link" />
    <axis xyz="-0.10501403567597854 -0.17402205911896446 0.9791263326308" />
    <limit lower="-1.570796326795" upper="1.570796326795" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="ankle_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="ankle_flex_r_link" />
    <child link="talus_r" />
  </joint>
  <joint name="subt_angle_r" type="revolute">
    <origin xyz="-0.0491731725363737 -0.04229679286243339 0.007985473169737127" rpy="0.0 -0.0 0.0" />
    <parent link="talus_r" />
    <child link="subt_angle_r_link" />
    <axis xyz="0.7871800208560558 0.6047470160230428 -0.12094900320500857" />
    <limit lower="-1.047197551197" upper="1.047197551197" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="subtalar_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="subt_angle_r_link" />
    <child link="calcn_r" />
  </joint>
  <joint name="mtp_angle_r" type="revolute">
    <origin xyz="0.18027810640770178 -0.0020165336287214968 0.001088928159509608" rpy="0.0 -0.0 0.0" />
    <parent link="calcn_r" />
    <child link="mtp_angle_r_link" />
    <axis xyz="0.5809541852631477 0.0 -0.8139362595592068" />
    <limit lower="-1.047197551197" upper="1.047197551197" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="mtp_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="mtp_angle_r_link" />
    <child link="toes_r" />
  </joint>
  <joint name="hip_flex_l" type="revolute">
    <origin xyz="-0.06729784863619219 -0.08324146321207777 -0.09239163738773559" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis" />
    <child link="hip_flex_l_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-1.047197551197" upper="2.617993877991" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="hip_add_l" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="hip_flex_l_link" />
    <child link="hip_add_l_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-1.047197551197" upper="0.349065850399" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="hip_rot_l" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="hip_add_l_link" />
    <child link="hip_rot_l_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.047197551197" upper="1.047197551197" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="hip_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="hip_rot_l_link" />
    <child link="femur_l" />
  </joint>
  <joint name="pf_l_tx" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="femur_l" />
    <child link="pf_l_tx_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-99999.9" upper="99999.9" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pf_l_ty" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pf_l_tx_link" />
    <child link="pf_l_ty_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-99999.9" upper="99999.9" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pf_l_r3" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pf_l_ty_link" />
    <child link="pf_l_r3_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-99999.9" upper="99999.9" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pf_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pf_l_r3_link" />
    <child link="patella_l" />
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
  <joint name="knee_l_translation_z" type="prismatic">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_l_translation_y_link" />
    <child link="knee_l_translation_z_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_l_rotation_1" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_l_translation_z_link" />
    <child link="knee_l_rotation_1_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_l_rotation_2" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_l_rotation_1_link" />
    <child link="knee_l_rotation_2_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_l_rotation_3" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_l_rotation_2_link" />
    <child link="knee_l_rotation_3_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_adduction_l" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_l_rotation_3_link" />
    <child link="knee_adduction_l_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-0.5" upper="0.5" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="knee_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="knee_adduction_l_link" />
    <child link="tibia_l" />
  </joint>
  <joint name="ankle_l_rotation_1" type="revolute">
    <origin xyz="-0.010082668143607483 -0.4033067257442993 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="tibia_l" />
    <child link="ankle_l_rotation_1_link" />
    <axis xyz="-0.10501403567597854 -0.17402205911896446 -0.9791263326308" />
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="ankle_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="ankle_l_rotation_1_link" />
    <child link="talus_l" />
  </joint>
  <joint name="subtalar_l_rotation_1" type="revolute">
    <origin xyz="-0.0491731725363737 -0.04229679286243339 -0.007985473169737127" rpy="0.0 -0.0 0.0" />
    <parent link="talus_l" />
    <child link="subtalar_l_rotation_1_link" />
    <axis xyz="0.7871800208560558 0.6047470160230428 0.12094900320500857" />
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="subtalar_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="subtalar_l_rotation_1_link" />
    <child link="calcn_l" />
  </joint>
  <joint name="mtp_l_rotation_1" type="revolute">
    <origin xyz="0.18027810640770178 -0.0020165336287214968 -0.001088928159509608" rpy="0.0 -0.0 0.0" />
    <parent link="calcn_l" />
    <child link="mtp_l_rotation_1_link" />
    <axis xyz="0.5809541852631477 0.0 0.8139362595592068" />
    <limit lower="-1000.0" upper="1000.0" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="mtp_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="mtp_l_rotation_1_link" />
    <child link="toes_l" />
  </joint>
  <joint name="lumbar_ext" type="revolute">
    <origin xyz="-0.11958534479385918 0.058329474795060225 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pelvis" />
    <child link="lumbar_ext_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-1.047197551197" upper="1.047197551197" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="lumbar_latbend" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="lumbar_ext_link" />
    <child link="lumbar_latbend_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-1.047197551197" upper="1.047197551197" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="lumbar_rot" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="lumbar_latbend_link" />
    <child link="lumbar_rot_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.047197551197" upper="1.047197551197" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="pelvis_torso_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="lumbar_rot_link" />
    <child link="torso" />
  </joint>
  <joint name="neck_ext" type="revolute">
    <origin xyz="-0.02299154161529143 0.3593526796001063 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="torso" />
    <child link="neck_ext_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-0.872664625997" upper="1.256637061436" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="neck_latbend" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="neck_ext_link" />
    <child link="neck_latbend_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-0.698131700798" upper="0.698131700798" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="neck_rot" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="neck_latbend_link" />
    <child link="neck_rot_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.151917306316" upper="1.151917306316" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="torso_neckhead_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="neck_rot_link" />
    <child link="neckhead" />
  </joint>
  <joint name="arm_add_r" type="revolute">
    <origin xyz="-0.02553606005492843 0.3333387313051882 0.18438494512320214" rpy="0.0 -0.0 0.0" />
    <parent link="torso" />
    <child link="arm_add_r_link" />
    <axis xyz="1.0 0.0 0.0" />
    <limit lower="-2.094395102393" upper="1.570796326795" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="arm_flex_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="arm_add_r_link" />
    <child link="arm_flex_r_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-1.570796326795" upper="1.570796326795" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="arm_rot_r" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="arm_flex_r_link" />
    <child link="arm_rot_r_link" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-1.570796326795" upper="1.570796326795" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="acromial_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="arm_rot_r_link" />
    <child link="humerus_r" />
  </joint>
  <joint name="elbow_flex_r" type="revolute">
    <origin xyz="0.012086984964609297 -0.26325147951716354 -0.008823388674332487" rpy="0.0 -0.0 0.0" />
    <parent link="humerus_r" />
    <child link="elbow_flex_r_link" />
    <axis xyz="0.22604696048505524 0.02226899610700544 0.9738618297622379" />
    <limit lower="0.0" upper="2.792526803191" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="elbow_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="elbow_flex_r_link" />
    <child link="ulna_r" />
  </joint>
  <joint name="pro_sup_r" type="revolute">
    <origin xyz="-0.005649983988801875 -0.010924534226601158 0.021907021314095332" rpy="0.0 -0.0 0.0" />
    <parent link="ulna_r" />
    <child link="pro_sup_r_link" />
    <axis xyz="0.05639802578702688 0.9984064564994758 0.0019520008930009305" />
    <limit lower="0.0" upper="1.570796326795" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="radioulnar_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pro_sup_r_link" />
    <child link="radius_r" />
  </joint>
  <joint name="wrist_flex_r" type="revolute">
    <origin xyz="-0.007388569815592402 -0.19808203863579946 0.011430991837014052" rpy="0.0 -0.0 0.0" />
    <parent link="radius_r" />
    <child link="wrist_flex_r_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-1.221730476396" upper="1.221730476396" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="radius_hand_r_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="wrist_flex_r_link" />
    <child link="hand_r" />
  </joint>
  <joint name="arm_add_l" type="revolute">
    <origin xyz="-0.02553606005492843 0.3333387313051882 -0.18438494512320214" rpy="0.0 -0.0 0.0" />
    <parent link="torso" />
    <child link="arm_add_l_link" />
    <axis xyz="-1.0 0.0 0.0" />
    <limit lower="-2.094395102393" upper="1.570796326795" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="arm_flex_l" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="arm_add_l_link" />
    <child link="arm_flex_l_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-1.570796326795" upper="1.570796326795" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="arm_rot_l" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="arm_flex_l_link" />
    <child link="arm_rot_l_link" />
    <axis xyz="0.0 -1.0 0.0" />
    <limit lower="-1.570796326795" upper="1.570796326795" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="acromial_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="arm_rot_l_link" />
    <child link="humerus_l" />
  </joint>
  <joint name="elbow_flex_l" type="revolute">
    <origin xyz="0.012086984964609297 -0.26325147951716354 0.008823388674332487" rpy="0.0 -0.0 0.0" />
    <parent link="humerus_l" />
    <child link="elbow_flex_l_link" />
    <axis xyz="-0.22604696048505524 -0.02226899610700544 0.9738618297622379" />
    <limit lower="0.0" upper="2.792526803191" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="elbow_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="elbow_flex_l_link" />
    <child link="ulna_l" />
  </joint>
  <joint name="pro_sup_l" type="revolute">
    <origin xyz="-0.005649983988801875 -0.010924534226601158 -0.021907021314095332" rpy="0.0 -0.0 0.0" />
    <parent link="ulna_l" />
    <child link="pro_sup_l_link" />
    <axis xyz="-0.05639802578702688 -0.9984064564994758 0.0019520008930009305" />
    <limit lower="0.0" upper="1.570796326795" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="radioulnar_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="pro_sup_l_link" />
    <child link="radius_l" />
  </joint>
  <joint name="wrist_flex_l" type="revolute">
    <origin xyz="-0.007388569815592402 -0.19808203863579946 -0.011430991837014052" rpy="0.0 -0.0 0.0" />
    <parent link="radius_l" />
    <child link="wrist_flex_l_link" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-1.221730476396" upper="1.221730476396" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="radius_hand_l_child" type="fixed">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="wrist_flex_l_link" />
    <child link="hand_l" />
  </joint>
  <joint name="knee_flex_l" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="femur_l" />
    <child link="knee_flex_l_carrier" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-0.174532925199" upper="2.792526803191" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="ankle_flex_l" type="revolute">
    <origin xyz="-0.010082668143607483 -0.4033067257442993 0.0" rpy="0.0 -0.0 0.0" />
    <parent link="tibia_l" />
    <child link="ankle_flex_l_carrier" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-1.570796326795" upper="1.570796326795" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="subt_angle_l" type="revolute">
    <origin xyz="-0.0491731725363737 -0.04229679286243339 -0.007985473169737127" rpy="0.0 -0.0 0.0" />
    <parent link="talus_l" />
    <child link="subt_angle_l_carrier" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-0.698131700798" upper="0.698131700798" effort="1e6" velocity="1e3" />
  </joint>
  <joint name="mtp_angle_l" type="revolute">
    <origin xyz="0.18027810640770178 -0.0020165336287214968 -0.001088928159509608" rpy="0.0 -0.0 0.0" />
    <parent link="calcn_l" />
    <child link="mtp_angle_l_carrier" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-1.047197551197" upper="1.047197551197" effort="1e6" velocity="1e3" />
  </joint>
</robot>