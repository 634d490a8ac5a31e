<!--
  Default musculoskeletal arm of mjx_musc: a right human-sized arm (upper arm 0.28 m,
  forearm + hand 0.30 m, 3.0 kg) with 3 shoulder hinges, 2 elbow hinges and 15
  spatial-tendon muscles (antagonistic, redundant, 2 biarticular), routed over a
  wrapping sphere at the shoulder and a wrapping cylinder at the elbow.

  Conventions (world frame at zero posture: x forward, y to the body's left, z up;
  the arm hangs along -z from the shoulder):
    shoulder_flex  + raises the arm forward      shoulder_abd  + raises it sideways
    shoulder_rot   + internal rotation           elbow_flex    + flexes the elbow
    forearm_rot    + pronation
  Joint ranges are limits here; by default mjx_musc unlimits them and applies the ranges
  as smooth penalty torques (body config `soft_joint_limits`), which keeps the model free
  of constraint rows (faster in MJX, and reverse-mode differentiable).
  Collision bits: nothing of the arm collides, except `hand` (contype 2) and `pen`
  (contype 4); scene objects set conaffinity 2 (touched by the hand) or 4 (by the pen).
  Muscle actuators are added by mjx_musc from the body config; none are declared here.
-->
<mujoco model="musc_arm">
  <compiler angle="degree" autolimits="false"/>
  <option timestep="0.002" integrator="Euler" gravity="0 0 -9.81"/>

  <default>
    <joint type="hinge" limited="true" armature="0.005"/>
    <geom contype="0" conaffinity="0" rgba="0.85 0.75 0.65 1"/>
    <site size="0.006" rgba="0.8 0.1 0.1 1"/>
    <tendon width="0.004" rgba="0.7 0.1 0.1 1"/>
    <default class="wrap">
      <geom rgba="0.5 0.5 0.9 0.3" mass="0"/>
    </default>
    <default class="side">
      <site size="0.003" rgba="0.2 0.2 0.9 0.5"/>
    </default>
  </default>

  <worldbody>
    <light pos="0.6 -0.8 2.2" dir="-0.4 0.6 -1"/>
    <camera name="front" pos="1.6 -0.9 1.25" xyaxes="0.5 0.866 0 -0.15 0.087 0.985"/>
    <body name="torso" pos="0 0 1.3">
      <geom name="torso" type="box" size="0.09 0.14 0.25" pos="0 0.19 -0.17" rgba="0.6 0.6 0.6 1"/>
      <geom name="shoulder_wrap" class="wrap" type="sphere" size="0.045"/>
      <site name="side_ant" class="side" pos="0.07 0 0"/>
      <site name="side_post" class="side" pos="-0.07 0 0"/>
      <site name="side_top" class="side" pos="0 -0.03 0.07"/>
      <site name="side_front_low" class="side" pos="0.05 0 -0.06"/>

      <site name="o_deltoid_ant" pos="0.05 0.02 0.05"/>
      <site name="o_deltoid_post" pos="-0.05 0.02 0.05"/>
      <site name="o_deltoid_lat" pos="0 -0.02 0.07"/>
      <site name="o_supraspinatus" pos="-0.02 0.09 0.05"/>
      <site name="o_pectoralis" pos="0.07 0.16 -0.08"/>
      <site name="o_latissimus" pos="-0.07 0.15 -0.22"/>
      <site name="o_infraspinatus" pos="-0.08 0.09 -0.03"/>
      <site name="o_subscapularis" pos="0.05 0.09 -0.04"/>
      <site name="o_biceps" pos="0.03 0.0 0.05"/>
      <site name="o_triceps_long" pos="-0.045 0.01 -0.05"/>

      <body name="upper_arm">
        <inertial pos="0 0 -0.13" mass="1.6" diaginertia="0.0115 0.0115 0.0015"/>
        <joint name="shoulder_flex" axis="0 -1 0" range="-40 130" damping="0.6"/>
        <joint name="shoulder_abd" axis="-1 0 0" range="-15 100" damping="0.6"/>
        <joint name="shoulder_rot" axis="0 0 1" range="-60 60" damping="0.3"/>
        <geom name="upper_arm" type="capsule" fromto="0 0 -0.05 0 0 -0.26" size="0.03"/>
        <geom name="elbow_wrap" class="wrap" type="cylinder" fromto="0 -0.03 -0.28 0 0.03 -0.28" size="0.02"/>
        <site name="side_elbow_back" class="side" pos="-0.04 0 -0.28"/>

        <site name="i_deltoid_ant" pos="0.035 0 -0.12"/>
        <site name="i_deltoid_post" pos="-0.035 0 -0.12"/>
        <site name="i_deltoid_lat" pos="0 -0.035 -0.13"/>
        <site name="i_supraspinatus" pos="0.0 -0.045 -0.03"/>
        <site name="i_pectoralis" pos="0.03 0.012 -0.07"/>
        <site name="i_latissimus" pos="-0.03 0.012 -0.08"/>
        <site name="i_infraspinatus" pos="-0.015 -0.04 -0.035"/>
        <site name="i_subscapularis" pos="0.015 -0.04 -0.035"/>
        <site name="v_biceps" pos="0.04 0 -0.12"/>
        <site name="v_triceps_long" pos="-0.04 0 -0.14"/>
        <site name="o_brachialis" pos="0.03 0 -0.17"/>
        <site name="o_triceps_lat" pos="-0.03 -0.01 -0.15"/>
        <site name="o_pronator" pos="0.005 0.035 -0.27"/>
        <site name="o_supinator" pos="0.005 -0.035 -0.27"/>

        <body name="ulna" pos="0 0 -0.28">
          <inertial pos="0 0 -0.11" mass="0.6" diaginertia="0.0035 0.0035 0.0004"/>
          <joint name="elbow_flex" axis="0 -1 0" range="0 140" damping="0.3"/>
          <geom name="ulna" type="capsule" fromto="0 0 -0.02 0 0 -0.22" size="0.022"/>
          <site name="i_brachialis" pos="0.022 0 -0.04"/>
          <site name="i_triceps" pos="-0.022 0 0.015"/>
          <site name="o_pronator_quadratus" pos="0.0 -0.045 -0.21"/>

          <body name="radius_hand">
            <inertial pos="0 0 -0.2" mass="0.8" diaginertia="0.004 0.004 0.0006"/>
            <joint name="forearm_rot" axis="0 0 1" range="-70 70" damping="0.1"/>
            <geom name="radius" type="capsule" fromto="0.012 0 -0.03 0.012 0 -0.24" size="0.014"/>
            <geom name="hand" type="sphere" pos="0 0 -0.3" size="0.035" contype="2" rgba="0.9 0.7 0.6 1"/>
            <geom name="pen" type="capsule" fromto="0 0 -0.33 0 0 -0.42" size="0.006" mass="0.02"
                  contype="4" rgba="0.1 0.1 0.6 1"/>
            <site name="hand" pos="0 0 -0.3"/>
            <site name="pen_tip" pos="0 0 -0.426"/>
            <site name="i_biceps" pos="0.022 -0.008 -0.05"/>
            <site name="i_pronator" pos="0.016 -0.022 -0.14"/>
            <site name="i_supinator" pos="0.016 0.022 -0.07"/>
            <geom name="wrist_wrap" class="wrap" type="cylinder" fromto="0 0 -0.19 0 0 -0.24" size="0.012"/>
            <site name="side_wrist_back" class="side" pos="-0.03 -0.01 -0.21"/>
            <site name="i_pronator_quadratus" pos="-0.02 0.004 -0.21"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <spatial name="deltoid_ant">
      <site site="o_deltoid_ant"/><geom geom="shoulder_wrap" sidesite="side_ant"/><site site="i_deltoid_ant"/>
    </spatial>
    <spatial name="deltoid_post">
      <site site="o_deltoid_post"/><geom geom="shoulder_wrap" sidesite="side_post"/><site site="i_deltoid_post"/>
    </spatial>
    <spatial name="deltoid_lat">
      <site site="o_deltoid_lat"/><geom geom="shoulder_wrap" sidesite="side_top"/><site site="i_deltoid_lat"/>
    </spatial>
    <spatial name="supraspinatus">
      <site site="o_supraspinatus"/><geom geom="shoulder_wrap" sidesite="side_top"/><site site="i_supraspinatus"/>
    </spatial>
    <spatial name="pectoralis">
      <site site="o_pectoralis"/><site site="i_pectoralis"/>
    </spatial>
    <spatial name="latissimus">
      <site site="o_latissimus"/><site site="i_latissimus"/>
    </spatial>
    <spatial name="infraspinatus">
      <site site="o_infraspinatus"/><geom geom="shoulder_wrap" sidesite="side_post"/><site site="i_infraspinatus"/>
    </spatial>
    <spatial name="subscapularis">
      <site site="o_subscapularis"/><geom geom="shoulder_wrap" sidesite="side_ant"/><site site="i_subscapularis"/>
    </spatial>
    <spatial name="biceps">
      <site site="o_biceps"/><geom geom="shoulder_wrap" sidesite="side_ant"/><site site="v_biceps"/><site site="i_biceps"/>
    </spatial>
    <spatial name="triceps_long">
      <site site="o_triceps_long"/><site site="v_triceps_long"/>
      <geom geom="elbow_wrap" sidesite="side_elbow_back"/><site site="i_triceps"/>
    </spatial>
    <spatial name="brachialis">
      <site site="o_brachialis"/><site site="i_brachialis"/>
    </spatial>
    <spatial name="triceps_lat">
      <site site="o_triceps_lat"/><geom geom="elbow_wrap" sidesite="side_elbow_back"/><site site="i_triceps"/>
    </spatial>
    <spatial name="pronator">
      <site site="o_pronator"/><site site="i_pronator"/>
    </spatial>
    <spatial name="supinator">
      <site site="o_supinator"/><site site="i_supinator"/>
    </spatial>
    <spatial name="pronator_quadratus">
      <site site="o_pronator_quadratus"/><geom geom="wrist_wrap" sidesite="side_wrist_back"/><site site="i_pronator_quadratus"/>
    </spatial>
  </tendon>
</mujoco>
