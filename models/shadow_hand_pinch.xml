<!--
  The Shadow Dexterous Hand of the gymnasium-robotics package (MIT licensed; pip install
  graspkit[hands]) holding a 2 cm ball between its fingertips: a precision grasp with one contact
  per finger link chain (the thumb's and the index finger's distal pads, the middle finger's middle
  phalanx), which MuJoCo holds under gravity with every contact inside its friction cone.
  How it was made: the hand was closed without the ball to the controls of
  shadow_hand_pinch_rolling.toml; the ball was placed touching the thumb's, index's and middle
  finger's distal capsules there, and made 1.5 mm larger so that the fingers squeeze it. The
  keyframe "pinch" is that pose; the spec settles from it.
  pkg:// paths point into the installed package; graspkit expands them.
-->
<mujoco model="shadow_hand_pinch">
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
    <body name="ball" pos="0.96407 0.83913 0.20069">
      <freejoint name="ball_free"/>
      <geom name="ball" type="sphere" size="0.0215" mass="0.05" condim="4" friction="1 0.01 0.001"
            solref="-500 -5" rgba="0.3 0.5 0.85 1"/>
    </body>
  </worldbody>
  <keyframe>
    <!-- the 24 hand joints in model order, then the ball's position and orientation -->
    <key name="pinch" qpos="-3e-05 -0.07959 0.25305 0.72309 0.38188 0.29407 -0.00218 1.2571 0.60282 0.54653 2e-05 0.0094 0.00957 0.00988 0.00917 1e-05 0.00939 0.00957 0.00988 0.65165 0.80056 -0.07718 0.47709 -0.73775
                            0.96407 0.83913 0.20069 1 0 0 0"/>
  </keyframe>
</mujoco>
