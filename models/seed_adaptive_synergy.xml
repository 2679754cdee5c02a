<!--
  The paper's Sec. 7 power grasp (seed_power_grasp.xml), driven as an adaptive synergy: one
  flexor tendon over all eight joints, pulled by one motor through a series spring (a position
  actuator on the tendon: kp = 40 N/m), against the joints' return springs (their stiffness,
  10 N m/rad). The tendon's coefficients [m/rad] follow the synergy of eq. (31).
  graspkit reads R, K_t and K_e from here (graspkit.couplings).
-->
<mujoco model="seed_adaptive_synergy">
  <include file="seed_power_grasp.xml"/>
  <tendon>
    <fixed name="flexor">
      <joint joint="f1j1" coef="-0.65"/>
      <joint joint="f1j3" coef="-0.32"/>
      <joint joint="f1j4" coef="-0.40"/>
      <joint joint="f2j1" coef="0.65"/>
      <joint joint="f2j3" coef="0.32"/>
      <joint joint="f2j4" coef="0.40"/>
    </fixed>
  </tendon>
  <actuator>
    <position name="motor" tendon="flexor" kp="40"/>
  </actuator>
</mujoco>
