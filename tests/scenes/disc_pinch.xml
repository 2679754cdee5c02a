<mujoco model="disc_pinch">
  <option gravity="0 0 0"/>
  <worldbody>
    <body name="disc">
      <joint name="ox" type="slide" axis="1 0 0"/>
      <joint name="oy" type="slide" axis="0 1 0"/>
      <joint name="orz" type="hinge" axis="0 0 1"/>
      <geom name="disc" type="cylinder" size="0.05 0.01" mass="0.1"/>
    </body>
    <body name="left" pos="-0.0600004 0 0">
      <joint name="lx" type="slide" axis="1 0 0"/>
      <geom name="lg" type="capsule" fromto="0 -0.02 0.008 0 0.02 -0.008" size="0.01" mass="0.05"/>
    </body>
    <body name="right" pos="0.0600004 0 0">
      <joint name="rx" type="slide" axis="1 0 0"/>
      <geom name="rg" type="capsule" fromto="0 -0.02 -0.008 0 0.02 0.008" size="0.01" mass="0.05"/>
    </body>
  </worldbody>
</mujoco>
