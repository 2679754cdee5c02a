<!-- Two slide fingers under position servos pinch a box under gravity (a test scene). -->
<mujoco model="pinch">
  <option timestep="0.001" cone="elliptic" noslip_iterations="5"/>
  <default>
    <geom solref="-2000 -60" friction="1 0.01 0.001"/>
  </default>
  <worldbody>
    <body name="box" pos="0 0 0.5">
      <freejoint name="box_free"/>
      <geom name="box_geom" type="box" size="0.03 0.03 0.03" mass="0.2"/>
    </body>
    <body name="left" pos="-0.06 0 0.5">
      <joint name="left_slide" type="slide" axis="1 0 0" damping="5"/>
      <geom name="left_pad" type="sphere" size="0.02" mass="0.05"/>
    </body>
    <body name="right" pos="0.06 0 0.5">
      <joint name="right_slide" type="slide" axis="-1 0 0" damping="5"/>
      <geom name="right_pad" type="sphere" size="0.02" mass="0.05"/>
    </body>
  </worldbody>
  <actuator>
    <position name="left_servo" joint="left_slide" kp="500"/>
    <position name="right_servo" joint="right_slide" kp="500"/>
  </actuator>
  <keyframe>
    <key name="open" qpos="0 0 0.5 1 0 0 0 0 0"/>
  </keyframe>
</mujoco>
