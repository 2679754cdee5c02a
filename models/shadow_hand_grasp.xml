<!--
  The Shadow Dexterous Hand of the gymnasium-robotics package (MIT licensed; pip install
  graspkit[hands]), mounted as in its manipulation tasks, grasping a sphere that rests on the palm.
  pkg:// paths point into the installed package; graspkit expands them.
  The spec (shadow_hand_grasp.toml) closes the hand with its position actuators and settles.
-->
<mujoco model="shadow_hand_grasp">
  <compiler angle="radian" meshdir="pkg://gymnasium_robotics/envs/assets/stls/hand"
            texturedir="pkg://gymnasium_robotics/envs/assets/textures"/>
  <option timestep="0.002" cone="elliptic" noslip_iterations="10" impratio="5"/>
  <include file="pkg://gymnasium_robotics/envs/assets/hand/shared.xml"/>
  <asset>
    <include file="pkg://gymnasium_robotics/envs/assets/hand/shared_asset.xml"/>
  </asset>
  <worldbody>
    <light directional="true" pos="0 1 4" dir="0 0 -1"/>
    <include file="pkg://gymnasium_robotics/envs/assets/hand/robot.xml"/>
    <body name="ball" pos="0.99 0.885 0.188">
      <freejoint name="ball_free"/>
      <geom name="ball" type="sphere" size="0.035" mass="0.05" condim="4" friction="1 0.01 0.001"
            solref="-500 -5" rgba="0.3 0.5 0.85 1"/>
    </body>
  </worldbody>
</mujoco>
