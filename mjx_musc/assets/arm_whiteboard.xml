<!-- Drawing scene: the default arm and a vertical whiteboard in reach; only the pen
     touches it (board conaffinity 4 = the pen's contype). -->
<mujoco model="musc_arm_whiteboard">
  <include file="arm.xml"/>
  <worldbody>
    <body name="whiteboard" pos="0.51 -0.1 1.02" mocap="true">
      <geom name="whiteboard" type="box" size="0.01 0.4 0.3" conaffinity="4" condim="3"
            friction="0.3 0.005 0.0001" rgba="0.95 0.95 0.95 1"/>
    </body>
  </worldbody>
</mujoco>
