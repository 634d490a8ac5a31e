<!-- Box-wiping scene: the default arm and a box in reach; only the hand touches it
     (box conaffinity 2 = the hand's contype). -->
<mujoco model="musc_arm_box">
  <include file="arm.xml"/>
  <worldbody>
    <body name="box" pos="0.42 0.02 0.85" mocap="true">
      <geom name="box" type="box" size="0.12 0.2 0.15" conaffinity="2" condim="3"
            friction="0.6 0.005 0.0001" rgba="0.55 0.4 0.25 1"/>
    </body>
  </worldbody>
</mujoco>
