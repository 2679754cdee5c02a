<!-- Two slide fingers pinch a box with soft-finger contacts, no gravity (a test scene): a load
     along the contacts' common tangent translates the box without turning it or moving the
     fingers, so the contact forces follow it exactly linearly and the first slip is in closed
     form (tests/test_steering.py). The joint springs (50 N/m, 2 cm from their rest) squeeze with
     the preload's 1 N. -->
<mujoco model="slide_pinch">
  <option gravity="0 0 0"/>
  <worldbody>
    <body name="box">
      <freejoint name="box_free"/>
      <geom name="box_geom" type="box" size="0.03 0.03 0.03" mass="0.2" friction="0.5 0.01 0.001"/>
    </body>
    <body name="left" pos="-0.04 0 0">
      <joint name="left_slide" type="slide" axis="1 0 0" stiffness="50" springref="0.02"/>
      <geom name="left_pad" type="sphere" size="0.01" mass="0.05" friction="0.5 0.01 0.001"/>
    </body>
    <body name="right" pos="0.04 0 0">
      <joint name="right_slide" type="slide" axis="1 0 0" stiffness="50" springref="-0.02"/>
      <geom name="right_pad" type="sphere" size="0.01" mass="0.05" friction="0.5 0.01 0.001"/>
    </body>
  </worldbody>
  <keyframe>
    <key name="pinch" qpos="0 0 0 1 0 0 0 0 0"/>
  </keyframe>
</mujoco>
