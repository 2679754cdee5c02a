<!--
  A three-fingered, nine-joint underactuated hand grasping a sphere (own-written, for graspkit).
  Fingers at 120 degrees hang from a palm above the sphere and curl onto it; every joint is a
  hinge with a position servo (kp = 2 N m/rad, graspkit's default K_q); the fingertip pads are
  soft-finger contacts (condim 4) with solref = (-stiffness, -damping), graspkit's default K_c.
  The pads are the distal links' only colliders (their capsules have contype = conaffinity = 0):
  one contact per fingertip. A distal capsule that also touched the ball would weld its link to
  it in MuJoCo's sticking friction, and the grasp's friction forces would be indeterminate.
  The reference is reached by closing the servos and letting the grasp settle under gravity.
-->
<mujoco model="tripod_hand">
  <compiler angle="radian"/>
  <option timestep="0.001" cone="elliptic" noslip_iterations="10" impratio="5"/>
  <default>
    <joint type="hinge" damping="0.05" armature="1e-4"/>
    <geom type="capsule" size="0.006" mass="0.01" contype="1" conaffinity="2" rgba="0.8 0.65 0.5 1"/>
    <default class="pad">
      <geom type="sphere" size="0.008" condim="4" friction="1.5 0.02 0.001" solref="-400 -4" rgba="0.9 0.4 0.3 1"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 1" dir="0 0 -1"/>
    <geom name="palm" type="cylinder" pos="0 0 0.075" size="0.06 0.005" contype="0" conaffinity="0" rgba="0.5 0.5 0.55 1"/>
    <body name="ball" pos="0 0 0">
      <freejoint name="ball_free"/>
      <geom name="ball" type="sphere" size="0.03" mass="0.05" contype="2" conaffinity="1" condim="4" solref="-400 -4" friction="1.5 0.02 0.001" rgba="0.3 0.5 0.85 1"/>
    </body>
    <body name="f0l1" pos="0.000000 0.047000 0.070000">
      <joint name="f0j1" axis="-1.000000 0.000000 0.000000" range="-0.3 1.5"/>
      <geom name="f0g1" fromto="0 0 0 0 0 -0.03"/>
      <body name="f0l2" pos="0 0 -0.03">
        <joint name="f0j2" axis="-1.000000 0.000000 0.000000" range="-0.3 1.5"/>
        <geom name="f0g2" fromto="0 0 0 0 0 -0.03"/>
        <body name="f0l3" pos="0 0 -0.03">
          <joint name="f0j3" axis="-1.000000 0.000000 0.000000" range="-0.3 1.5"/>
          <geom name="f0g3" fromto="0 0 0 0 0 -0.022" contype="0" conaffinity="0"/>
          <geom name="f0tip" class="pad" pos="0 0 -0.026"/>
        </body>
      </body>
    </body>
    <body name="f1l1" pos="-0.040703 -0.023500 0.070000">
      <joint name="f1j1" axis="0.500000 -0.866025 0.000000" range="-0.3 1.5"/>
      <geom name="f1g1" fromto="0 0 0 0 0 -0.03"/>
      <body name="f1l2" pos="0 0 -0.03">
        <joint name="f1j2" axis="0.500000 -0.866025 0.000000" range="-0.3 1.5"/>
        <geom name="f1g2" fromto="0 0 0 0 0 -0.03"/>
        <body name="f1l3" pos="0 0 -0.03">
          <joint name="f1j3" axis="0.500000 -0.866025 0.000000" range="-0.3 1.5"/>
          <geom name="f1g3" fromto="0 0 0 0 0 -0.022" contype="0" conaffinity="0"/>
          <geom name="f1tip" class="pad" pos="0 0 -0.026"/>
        </body>
      </body>
    </body>
    <body name="f2l1" pos="0.040703 -0.023500 0.070000">
      <joint name="f2j1" axis="0.500000 0.866025 0.000000" range="-0.3 1.5"/>
      <geom name="f2g1" fromto="0 0 0 0 0 -0.03"/>
      <body name="f2l2" pos="0 0 -0.03">
        <joint name="f2j2" axis="0.500000 0.866025 0.000000" range="-0.3 1.5"/>
        <geom name="f2g2" fromto="0 0 0 0 0 -0.03"/>
        <body name="f2l3" pos="0 0 -0.03">
          <joint name="f2j3" axis="0.500000 0.866025 0.000000" range="-0.3 1.5"/>
          <geom name="f2g3" fromto="0 0 0 0 0 -0.022" contype="0" conaffinity="0"/>
          <geom name="f2tip" class="pad" pos="0 0 -0.026"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="f0a1" joint="f0j1" kp="2"/>
    <position name="f0a2" joint="f0j2" kp="2"/>
    <position name="f0a3" joint="f0j3" kp="2"/>
    <position name="f1a1" joint="f1j1" kp="2"/>
    <position name="f1a2" joint="f1j2" kp="2"/>
    <position name="f1a3" joint="f1j3" kp="2"/>
    <position name="f2a1" joint="f2j1" kp="2"/>
    <position name="f2a2" joint="f2j2" kp="2"/>
    <position name="f2a3" joint="f2j3" kp="2"/>
  </actuator>
  <keyframe>
    <key name="open" qpos="0 0 0 1 0 0 0  0.07 0.07 0.07  0.07 0.07 0.07  0.07 0.07 0.07" ctrl="0.07 0.07 0.07 0.07 0.07 0.07 0.07 0.07 0.07"/>
  </keyframe>
</mujoco>
