<!-- Minimal model for the MJX float32 wrap flip (docs/upstream_wrap.md): one spatial tendon
     from a fixed site over a sphere (with a sidesite) to a site on a hinged link. Near the
     hinge angle where the straight segment grazes the sphere, MJX (float32) takes the far
     side of the sphere at some angles; C MuJoCo does not. -->
<mujoco model="wrap_flip">
  <option timestep="0.002" integrator="Euler"/>
  <worldbody>
    <geom name="ball" type="sphere" size="0.045" contype="0" conaffinity="0"/>
    <site name="origin" pos="0.05 0.02 0.05"/>
    <site name="side" pos="0.07 0 0"/>
    <body name="link">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 -0.05 0 0 -0.26" size="0.01" mass="1" contype="0" conaffinity="0"/>
      <site name="insertion" pos="0.035 0 -0.12"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="muscle">
      <site site="origin"/><geom geom="ball" sidesite="side"/><site site="insertion"/>
    </spatial>
  </tendon>
</mujoco>
