<!--
  A small tendon-driven arm written as a third-party model would be: the worked example of
  docs/model.md "Bring your own MJCF" and the asset of tests/test_byo_mjcf.py.

  Two hinges in the sagittal (x-z) plane, both turning about -y (+ flexes: the arm or the
  forearm swings forward and up from hanging straight down along -z):
    shoulder_flex  range -30..120 deg     elbow_flex  range 0..140 deg
  Upper arm 0.26 m, 1.4 kg; forearm + hand 0.30 m, 1.1 kg (2.5 kg in all).
  Six spatial-tendon muscles, antagonist pairs, wrapping over a cylinder coaxial with each
  joint (shoulder_wrap r = 32 mm, elbow_wrap r = 18 mm); their moment arms (4-64 mm) keep
  their sign over the whole range, and every posture of it can be held against gravity
  with tensions of 20-184 N:
    front_delt / rear_delt          shoulder flexor / extensor
    brachialis / triceps_lat        elbow flexor / extensor
    biceps / triceps_long           biarticular: flex / extend both joints
  Sites for the user: `wrist` (end of the forearm) and `fingertip` (end of the hand);
  there is no site called `hand`.

  The <default> block holds actuator defaults of the kind that broke mjx_musc's loader
  before its muscle actuators set every field explicitly: a main-class <muscle> with
  ctrllimited/ctrlrange 0..1 (activation dynamics, force from a length-velocity curve),
  a `servo` class with a <position> kp (a bias -kp·length) and a `speed` class with an
  <intvelocity> (an integrator state and an activation range). The original actuators
  below use them; mjx_musc deletes all of them (they are on its muscle tendons) and adds
  its own `muscle:<tendon>` force actuators.
-->
<mujoco model="planar_tendon_arm">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.002" integrator="Euler" gravity="0 0 -9.81"/>

  <default>
    <muscle ctrllimited="true" ctrlrange="0 1" force="-1" scale="200" lmin="0.5" lmax="1.6"/>
    <joint type="hinge" axis="0 -1 0" limited="true" armature="0.004" damping="0.3"/>
    <geom contype="0" conaffinity="0" rgba="0.85 0.75 0.65 1"/>
    <site size="0.006" rgba="0.8 0.1 0.1 1"/>
    <tendon width="0.004" rgba="0.7 0.1 0.1 1"/>
    <default class="servo">
      <position kp="300" ctrlrange="0.1 0.6" forcerange="-300 0"/>
    </default>
    <default class="speed">
      <intvelocity kp="150" actrange="0.1 0.6"/>
    </default>
    <default class="wrap">
      <geom type="cylinder" rgba="0.5 0.5 0.9 0.3" mass="0"/>
    </default>
    <default class="side">
      <site size="0.003" rgba="0.2 0.2 0.9 0.5"/>
    </default>
  </default>

  <worldbody>
    <light pos="0.5 -1.0 2.2" dir="-0.3 0.7 -1"/>
    <camera name="side" pos="0.25 -1.4 1.1" xyaxes="1 0 0 0 0 1"/>
    <body name="torso" pos="0 0 1.3">
      <geom name="torso" type="box" size="0.08 0.12 0.22" pos="0 0.16 -0.12" rgba="0.6 0.6 0.6 1"/>
      <geom name="shoulder_wrap" class="wrap" fromto="0 -0.03 0 0 0.03 0" size="0.032"/>
      <site name="shoulder_front" class="side" pos="0.06 0 0"/>
      <site name="shoulder_back" class="side" pos="-0.06 0 0"/>
      <site name="shoulder_under" class="side" pos="-0.04 0 -0.045"/>
      <site name="o_front_delt" pos="0.03 0 0.05"/>
      <site name="o_rear_delt" pos="-0.035 0 0.075"/>
      <site name="o_biceps" pos="0.02 0 0.06"/>
      <site name="o_triceps_long" pos="-0.04 0 -0.03"/>

      <body name="upper_arm">
        <inertial pos="0 0 -0.12" mass="1.4" diaginertia="0.0085 0.0085 0.0012"/>
        <joint name="shoulder_flex" range="-30 120" damping="0.5"/>
        <geom name="upper_arm" type="capsule" fromto="0 0 -0.04 0 0 -0.235" size="0.027"/>
        <geom name="elbow_wrap" class="wrap" fromto="0 -0.025 -0.26 0 0.025 -0.26" size="0.018"/>
        <site name="elbow_front" class="side" pos="0.04 0 -0.26"/>
        <site name="elbow_back" class="side" pos="-0.04 0 -0.26"/>
        <site name="i_front_delt" pos="0.03 0 -0.13"/>
        <site name="i_rear_delt" pos="-0.03 0 -0.13"/>
        <site name="v_biceps" pos="0.036 0 -0.15"/>
        <site name="v_triceps_long" pos="-0.036 0 -0.15"/>
        <site name="o_brachialis" pos="0.028 0 -0.15"/>
        <site name="o_triceps_lat" pos="-0.028 0 -0.13"/>

        <body name="forearm" pos="0 0 -0.26">
          <inertial pos="0 0 -0.14" mass="1.1" diaginertia="0.0075 0.0075 0.0008"/>
          <joint name="elbow_flex" range="0 140"/>
          <geom name="forearm" type="capsule" fromto="0 0 -0.02 0 0 -0.23" size="0.02"/>
          <geom name="hand" type="box" pos="0 0 -0.27" size="0.012 0.04 0.045" rgba="0.9 0.7 0.6 1"/>
          <site name="i_biceps" pos="0.022 0 -0.06"/>
          <site name="i_brachialis" pos="0.02 0 -0.055"/>
          <site name="i_triceps" pos="-0.024 0 0.014"/>
          <site name="wrist" pos="0 0 -0.23"/>
          <site name="fingertip" pos="0 0 -0.315"/>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <spatial name="front_delt">
      <site site="o_front_delt"/><geom geom="shoulder_wrap" sidesite="shoulder_front"/>
      <site site="i_front_delt"/>
    </spatial>
    <spatial name="rear_delt">
      <site site="o_rear_delt"/><geom geom="shoulder_wrap" sidesite="shoulder_back"/>
      <site site="i_rear_delt"/>
    </spatial>
    <spatial name="brachialis">
      <site site="o_brachialis"/><geom geom="elbow_wrap" sidesite="elbow_front"/>
      <site site="i_brachialis"/>
    </spatial>
    <spatial name="triceps_lat">
      <site site="o_triceps_lat"/><geom geom="elbow_wrap" sidesite="elbow_back"/>
      <site site="i_triceps"/>
    </spatial>
    <spatial name="biceps">
      <site site="o_biceps"/><geom geom="shoulder_wrap" sidesite="shoulder_front"/>
      <site site="v_biceps"/><geom geom="elbow_wrap" sidesite="elbow_front"/>
      <site site="i_biceps"/>
    </spatial>
    <spatial name="triceps_long">
      <site site="o_triceps_long"/><geom geom="shoulder_wrap" sidesite="shoulder_under"/>
      <site site="v_triceps_long"/><geom geom="elbow_wrap" sidesite="elbow_back"/>
      <site site="i_triceps"/>
    </spatial>
  </tendon>

  <!-- The model's own actuators (a muscle model, position servos, integrated-velocity
       servos); mjx_musc replaces every one of them. -->
  <actuator>
    <muscle name="front_delt" tendon="front_delt"/>
    <muscle name="rear_delt" tendon="rear_delt"/>
    <position name="brachialis" class="servo" tendon="brachialis"/>
    <position name="triceps_lat" class="servo" tendon="triceps_lat"/>
    <intvelocity name="biceps" class="speed" tendon="biceps"/>
    <intvelocity name="triceps_long" class="speed" tendon="triceps_long"/>
  </actuator>
</mujoco>
