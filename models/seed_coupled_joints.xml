<!--
  The paper's Sec. 7 power grasp (seed_power_grasp.xml) with coupled distal joints, as many
  underactuated fingers have: each finger's last joint follows its third through a joint
  equality, non-linearly (polycoef: dq4 = dq3 + 0.5 dq3^2), and the six other joints are
  position-controlled (kp = 10 N m/rad; the joints have no springs here). graspkit reads this as a hard synergy on rigid joints
  with a compliant synergy (six synergies, the polynomial as the synergy map psi, so that
  Sigma = d(S^T tau)/dsigma is not zero), see graspkit.couplings.
-->
<mujoco model="seed_coupled_joints">
  <include file="seed_power_grasp.xml"/>
  <default>
    <joint stiffness="0"/>
    <default class="servo">
      <position kp="10"/>
    </default>
  </default>
  <equality>
    <joint name="f1_distal" joint1="f1j4" joint2="f1j3" polycoef="0 1 0.5 0 0"/>
    <joint name="f2_distal" joint1="f2j4" joint2="f2j3" polycoef="0 1 0.5 0 0"/>
  </equality>
  <actuator>
    <position name="a_f1j1" joint="f1j1" class="servo"/>
    <position name="a_f1j2" joint="f1j2" class="servo"/>
    <position name="a_f1j3" joint="f1j3" class="servo"/>
    <position name="a_f2j1" joint="f2j1" class="servo"/>
    <position name="a_f2j2" joint="f2j2" class="servo"/>
    <position name="a_f2j3" joint="f2j3" class="servo"/>
  </actuator>
</mujoco>
