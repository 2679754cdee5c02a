"""MuJoCo's forces on the hand, read by graspkit.scene.hand_forces, against MuJoCo's own dynamics.

Each coupling kind gets a small two-finger scene. MuJoCo simulates it to rest (its own solver,
its own soft constraints), then again under a small generalized force dF on the hand dofs
(``qfrc_applied``), or with the actuators' inputs moved by dx; at rest the displacement must be
dq = K^-1 (dF + B dx) to first order (compared as displacements: a stiff contact or
constraint direction moves little, whatever its stiffness), K and B the linearization graspkit reads without stepping.
The relative error falls with the load (the linearization's own error is second order), which
a wrong stiffness term would not do.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from graspkit.scene.hand_forces import model_hand_forces

_BASE = """
<mujoco>
  <option timestep="0.001" gravity="{gravity}" integrator="implicitfast"/>
  <default><joint type="hinge" axis="0 0 1" damping="0.05" armature="0.001"/>
    <geom type="capsule" size="0.01" contype="1" conaffinity="1" condim="1" mass="0.05"/></default>
  <worldbody>
    <body name="a1" pos="0.05 0 0"><joint name="a1" {a1}/><geom fromto="0 0 0 0 0.1 0"/>
      <body name="a2" pos="0 0.1 0"><joint name="a2" {a2}/><geom name="ga2" fromto="0 0 0 0 0.08 0"/>
        <site name="sa" pos="0 0.08 0"/></body></body>
    <body name="b1" pos="-0.05 0 0"><joint name="b1"/><geom fromto="0 0 0 0 0.1 0"/>
      <body name="b2" pos="0 0.1 0"><joint name="b2" {b2}/><geom name="gb2" fromto="0 0 0 0 0.08 0"/>
        <site name="sb" pos="0 0.08 0"/></body></body>
  </worldbody>
  {extra}
  <actuator>
    <position name="pa1" joint="a1" kp="2" ctrlrange="-2 2"/>
    <general name="ga2" joint="a2" gainprm="1.5" biastype="affine" biasprm="0 -1.5 0"/>
    <position name="pb1" joint="b1" kp="2"/>
    {actuators}
  </actuator>
</mujoco>
"""

#: kind -> (xml pieces, reference controls)
SCENES = {
    "actuators and springs": (dict(a2='stiffness="0.7" springref="0.2"', extra="",
                                   actuators='<position name="pb2" joint="b2" kp="1"/>'),
                              {"pa1": -0.3, "ga2": 0.2, "pb1": 0.3, "pb2": -0.2}),
    "gravity": (dict(gravity="0 -9.81 0", extra="", actuators='<position name="pb2" joint="b2" kp="1"/>'),
                {"pa1": -0.3, "pb1": 0.3}),
    "tendon equality": (dict(extra="""<tendon><fixed name="t"><joint joint="b1" coef="1"/><joint joint="b2" coef="-1"/></fixed>
      </tendon><equality><tendon tendon1="t" polycoef="0 1 0 0 0"/></equality>""", actuators=""),
                        {"pa1": -0.3, "pb1": 0.3}),
    "joint equality (polycoef)": (dict(extra="""<equality><joint joint1="b2" joint2="b1" polycoef="0 0.5 0.3 0 0"/></equality>""",
                                       actuators=""), {"pa1": -0.3, "pb1": 0.3}),
    "tendon spring": (dict(extra="""<tendon><fixed name="t" stiffness="3" springlength="0.05"><joint joint="b2" coef="1"/>
      <joint joint="a2" coef="0.5"/></fixed></tendon>""", actuators=""), {"pa1": -0.3, "pb1": 0.3}),
    "spatial tendon spring": (dict(extra="""<tendon><spatial name="t" stiffness="40" springlength="0.05"><site site="sa"/>
      <site site="sb"/></spatial></tendon>""", actuators=""), {"pa1": -0.3, "pb1": 0.3}),
    "active tendon limit": (dict(extra="""<tendon><fixed name="t" limited="true" range="-0.1 0.1"><joint joint="b2" coef="1"/>
      </fixed></tendon>""", actuators='<position name="pb2" joint="b2" kp="1"/>'),
                            {"pa1": -0.3, "pb1": 0.3, "pb2": 0.4}),
    "active joint limit": (dict(a2='limited="true" range="-0.3 0.15"', extra="", actuators='<position name="pb2" joint="b2" kp="1"/>'),
                           {"pa1": -0.3, "ga2": 0.6, "pb1": 0.3}),
    "connect between hand bodies": (dict(extra="""<equality><connect site1="sa" site2="sb"/></equality>""",
                                         actuators='<position name="pb2" joint="b2" kp="1"/>'),
                                    {"pa1": -0.3, "ga2": 0.9, "pb1": 0.3, "pb2": -0.9}),
    "contact between hand links": (dict(extra="", actuators='<position name="pb2" joint="b2" kp="1"/>'),
                                   {"pa1": 0.5, "ga2": 0.3, "pb1": -0.5, "pb2": -0.3}),
    "motor and intvelocity actuators": (dict(b2='stiffness="0.5"', extra="", actuators="""<motor name="mb2" joint="b2" gear="0.5"/>
      <intvelocity name="ib1" joint="b1" kp="1.2" actrange="-1 1"/>"""), {"pa1": -0.3, "pb1": 0.3, "mb2": 0.1}),
}


def _scene(kind):
    pieces, ctrl = SCENES[kind]
    fields = {"gravity": "0 0 0", "a1": "", "a2": "", "b2": "", "extra": "", "actuators": ""} | pieces
    m = mujoco.MjModel.from_xml_string(_BASE.format(**fields))
    d = mujoco.MjData(m)
    for name, value in ctrl.items():
        d.ctrl[m.actuator(name).id] = value
    return m, d


def _settle(m, d, *, tol=1e-11, seconds=60.0):
    for _ in range(int(seconds / m.opt.timestep) // 100):
        for _ in range(100):
            mujoco.mj_step(m, d)
        if np.max(np.abs(d.qvel)) < tol and np.max(np.abs(d.qacc)) < 1e5 * tol:
            return
    raise AssertionError(f"did not settle: max |qvel| {np.max(np.abs(d.qvel)):.1e}")


@pytest.mark.parametrize("kind", list(SCENES))
def test_stiffness_predicts_mujocos_rest_under_a_load(kind):
    m, d = _scene(kind)
    _settle(m, d)
    joints = range(m.njnt)
    hf = model_hand_forces(m, d, joints)
    q0 = d.qpos.copy()
    assert np.linalg.norm(hf.tau0) < 1e-6 * (1 + np.abs(hf.K).max()), "MuJoCo's static forces vanish at its own rest"
    direction = np.random.default_rng(len(kind)).normal(size=m.nv)
    errors = []
    for amplitude in (1e-4, 1e-5):  # small enough that no one-sided row (limit, contact) lets go
        dF = amplitude * direction * np.abs(np.diag(hf.K)).max()
        d.qfrc_applied[:] = dF
        _settle(m, d)
        dq, predicted = d.qpos - q0, np.linalg.solve(hf.K, dF)
        errors.append(np.linalg.norm(dq - predicted) / np.linalg.norm(predicted))
    d.qfrc_applied[:] = 0
    assert errors[1] < 2e-3, errors
    assert errors[1] < 0.3 * errors[0] or errors[1] < 1e-6, errors  # it falls with the load: first-order right


@pytest.mark.parametrize("kind", ["actuators and springs", "motor and intvelocity actuators"])
def test_input_map_predicts_mujocos_rest_when_the_inputs_move(kind):
    m, d = _scene(kind)
    _settle(m, d)
    hf = model_hand_forces(m, d, range(m.njnt))
    q0, ctrl0, act0 = d.qpos.copy(), d.ctrl.copy(), d.act.copy()
    dx = 1e-4 * np.random.default_rng(3).normal(size=m.nu)
    for a in range(m.nu):
        if hf.inputs[a] == "act":
            d.act[m.actuator_actadr[a]] = act0[m.actuator_actadr[a]] + dx[a]
        else:
            d.ctrl[a] = ctrl0[a] + dx[a]
    _settle(m, d)
    dq = d.qpos - q0
    predicted = np.linalg.solve(hf.K, hf.B @ dx)
    assert np.linalg.norm(dq - predicted) < 2e-3 * np.linalg.norm(predicted)


def test_elements_are_named_by_kind():
    m, d = _scene("tendon equality")
    _settle(m, d)
    keys = {e.key for e in model_hand_forces(m, d, range(m.njnt)).elements}
    assert {"actuator:pa1", "actuator:ga2", "actuator:pb1", "equality:equality0"} <= keys


def test_a_limit_at_its_boundary_is_named_as_a_kink():
    """A tendon held at length 0 by an equality, limited to [0, 1] (as the MPL's coupling tendons
    are): its limit switches on or off within the step, so K is the mean of two one-sided ones."""
    xml = _BASE.format(gravity="0 0 0", a1="", a2="", b2="", actuators="", extra="""<tendon><fixed name="t" limited="true"
      range="0 1"><joint joint="b1" coef="1"/><joint joint="b2" coef="-1"/></fixed></tendon>
      <equality><tendon tendon1="t" polycoef="0 1 0 0 0"/></equality>""")
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)  # at qpos0 the tendon's length is exactly its limit
    assert model_hand_forces(m, d, range(m.njnt)).kinks == ("tendon_limit:t",)
    m, d = _scene("tendon equality")  # no limit there
    _settle(m, d)
    assert model_hand_forces(m, d, range(m.njnt)).kinks == ()
