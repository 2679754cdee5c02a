<!--
  The power grasp of the paper's Sec. 7.1: a two-fingered, eight-joint spider-like hand
  grasping a square of side 2 (planar, in the XY plane; lengths in m).

  Geometry from shared/reference/seed_power_grasp.json: joints f1j1..f1j4 at (1.5,-2.5),
  (1.5,-1.5), (0.5,-1.5), (2,0), finger 2 mirrored about x = 0; every joint a hinge about +z.
  Link 3 runs along the 45-degree line through joint 3, link 4 along the line from joint 4
  through the upper corner. Each capsule's axis is offset from that line by its radius, away
  from the square, so that its side passes exactly through the corner (1,-1) or (1,1).

  The object sits on its virtual chain (MODEL_CONVENTIONS.md): slide x, slide y, hinge z.
  Joint stiffness 10 N m/rad is the paper's K_q; graspkit reads it from here. Each spring's
  springref is where it pushes with the paper's preload at the grasp (tau = J^T fc = 10 springref),
  so that MuJoCo's own forces on the hand hold the preload the specs give.
-->
<mujoco model="seed_power_grasp">
  <compiler angle="radian"/>
  <option gravity="0 0 0" timestep="0.002"/>
  <default>
    <joint type="hinge" axis="0 0 1" stiffness="10" damping="1"/>
    <geom type="capsule" size="0.1" contype="1" conaffinity="2" rgba="0.75 0.6 0.45 1"/>
    <default class="object">
      <geom type="box" contype="2" conaffinity="1" rgba="0.3 0.5 0.8 1"/>
      <joint stiffness="0" damping="0"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 10" dir="0 0 -1"/>
    <body name="object" childclass="object">
      <joint name="object_x" type="slide" axis="1 0 0"/>
      <joint name="object_y" type="slide" axis="0 1 0"/>
      <joint name="object_rz" type="hinge" axis="0 0 1"/>
      <geom name="square" size="1 1 0.2" mass="1"/>
    </body>
    <!-- finger 1 (right) -->
    <body name="f1l1" pos="1.5 -2.5 0">
      <joint name="f1j1" springref="0.5"/>
      <geom name="f1g1" fromto="0 0 0 0 1 0" mass="0.1"/>
      <body name="f1l2" pos="0 1 0">
        <joint name="f1j2" springref="0.3"/>
        <geom name="f1g2" fromto="0 0 0 -1 0 0" mass="0.1"/>
        <body name="f1l3" pos="-1 0 0">
          <joint name="f1j3" springref="0.3"/>
          <geom name="f1g3" fromto="0.0707106781186548 -0.0707106781186548 0 1.5707106781186548 1.4292893218813452 0" mass="0.1"/>
          <body name="f1l4" pos="1.5 1.5 0">
            <joint name="f1j4" springref="0.2"/>
            <geom name="f1g4" fromto="0.0707106781186548 0.0707106781186548 0 -1.4292893218813452 1.5707106781186548 0" mass="0.1"/>
          </body>
        </body>
      </body>
    </body>
    <!-- finger 2 (left): the mirror image about x = 0 -->
    <body name="f2l1" pos="-1.5 -2.5 0">
      <joint name="f2j1" springref="-0.5"/>
      <geom name="f2g1" fromto="0 0 0 0 1 0" mass="0.1"/>
      <body name="f2l2" pos="0 1 0">
        <joint name="f2j2" springref="-0.3"/>
        <geom name="f2g2" fromto="0 0 0 1 0 0" mass="0.1"/>
        <body name="f2l3" pos="1 0 0">
          <joint name="f2j3" springref="-0.3"/>
          <geom name="f2g3" fromto="-0.0707106781186548 -0.0707106781186548 0 -1.5707106781186548 1.4292893218813452 0" mass="0.1"/>
          <body name="f2l4" pos="-1.5 1.5 0">
            <joint name="f2j4" springref="-0.2"/>
            <geom name="f2g4" fromto="-0.0707106781186548 0.0707106781186548 0 1.4292893218813452 1.5707106781186548 0" mass="0.1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="grasp" qpos="0 0 0  0 0 0 0  0 0 0 0"/>
  </keyframe>
</mujoco>
