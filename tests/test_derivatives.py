"""The analytic preload terms (graspkit.scene.derivatives) against central differences.

The complex-step check of tests/test_extraction.py covers hinge chains; here the kinematic
trees MuJoCo adds: a free-floating palm, a ball joint inside a finger and a ball joint on the
object chain, whose axes turn with their own dofs. The differences move the configuration with
``mj_integratePos`` and read ``mj_jac`` at every perturbed pose, so they share nothing with the
closed form but MuJoCo's kinematics. And on the bundled hands both methods agree within the
differences' own error estimate.
"""

import importlib.util
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from graspkit.errors import SpecError
from graspkit.scene.contact_models import selection
from graspkit.scene.extraction import Kinematics, MaterialContact, extract
from graspkit.scene.grasp import load_grasp
from graspkit.scene.vectors import cross, skew

MODELS = Path(__file__).resolve().parents[1] / "models"

TREE = """<mujoco><worldbody>
<body name="palm" pos="0.1 0.2 0.3" quat="0.9 0.1 0.3 0.2"><freejoint/>
 <geom type="sphere" size="0.02"/>
 <body name="l1" pos="0.05 0.01 0.02" quat="0.8 0.3 0.1 0.4"><joint type="ball"/>
  <geom type="capsule" size="0.01" fromto="0 0 0 0.05 0 0"/>
  <body name="l2" pos="0.05 0 0"><joint type="hinge" axis="0.2 0.5 0.8"/>
   <geom type="capsule" size="0.01" fromto="0 0 0 0.04 0.01 0"/></body></body></body>
<body name="chain"><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
 <joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 1 0"/><joint type="slide" axis="0 0 1"/>
 <joint axis="1 0 0"/><joint axis="0 1 0"/><joint axis="0 0 1"/>
 <body name="object" pos="0.2 0.25 0.3"><joint type="ball"/><geom type="box" size="0.03 0.03 0.03"/></body></body>
</worldbody></mujoco>"""


def _unit(q):
    return np.asarray(q, float) / np.linalg.norm(q)


@pytest.mark.parametrize("point", ["material", "coincident"])
@pytest.mark.parametrize("hand_dofs, object_dofs", [
    (range(10), range(10, 16)), (range(10), range(10, 19)), (range(6, 10), range(10, 16)), (range(6, 10), range(10, 19)),
])
def test_free_and_ball_joints_match_the_differences(point, hand_dofs, object_dofs):
    m = mujoco.MjModel.from_xml_string(TREE)
    qpos = m.qpos0.copy()
    qpos[3:7], qpos[7:11] = _unit([0.7, 0.2, -0.4, 0.5]), _unit([0.6, -0.3, 0.5, 0.2])  # palm, finger ball
    qpos[11], qpos[18:22] = 0.4, _unit([0.9, 0.1, 0.2, -0.3])  # hinge, object ball
    kin = Kinematics(m, qpos, list(hand_dofs), list(object_dofs))
    rng = np.random.default_rng(1)
    contacts = []
    for body, r in (("l1", [0.03, 0.01, 0.0]), ("l2", [0.02, 0.0, 0.01])):
        frame, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        contacts.append(MaterialContact(m.body(body).id, m.body("object").id, np.array(r), 0.02 * rng.normal(size=3),
                                        frame, selection("complete")))
    fc = rng.normal(size=12)
    a = extract(kin, contacts, fc, point=point, method="analytic")
    d = extract(kin, contacts, fc, point=point, method="differences")
    for name in ("G", "J"):
        np.testing.assert_allclose(getattr(a, name), getattr(d, name), atol=1e-14, err_msg=name)
    for name in ("Qj", "Uj", "Ug"):
        assert np.max(np.abs(getattr(d, name))) > 0.1  # every term is exercised
        np.testing.assert_allclose(getattr(a, name), getattr(d, name), atol=max(d.error[name], 1e-11), err_msg=name)


BUNDLED = ["seed_power_grasp_synergy", "tripod_hand", "shadow_hand_grasp"]


@pytest.mark.parametrize("name", BUNDLED)
def test_the_bundled_hands_agree_with_the_differences(name):
    if "shadow" in name and importlib.util.find_spec("gymnasium_robotics") is None:
        pytest.skip("gymnasium-robotics is not installed")
    grasp = load_grasp(MODELS / f"{name}.toml", progress=lambda s: None)
    assert grasp.extraction.method == "analytic"  # the default for material points
    scene = grasp.scene
    kin = Kinematics(scene.model, scene.qpos_ref, scene.hand_dofs, scene.object_dofs)
    d = extract(kin, list(grasp.material), grasp.fc, method="differences")
    for term in ("Qj", "Uj", "Ug"):
        np.testing.assert_allclose(getattr(grasp.model, term), getattr(d, term), atol=d.error[term], err_msg=term)
    assert any(line.startswith("derivative terms: analytic") for line in grasp.report_lines())


def test_the_rolling_model_refuses_analytic_terms(tmp_path):
    text = (MODELS / "seed_power_grasp_rolling.toml").read_text()
    spec = tmp_path / "rolling.toml"
    spec.write_text(text.replace('mjcf = "', f'mjcf = "{MODELS}/') + '\n[extraction]\nmethod = "analytic"\n')
    with pytest.raises(SpecError, match=r"extraction\.method is 'analytic'.*differences"):
        load_grasp(spec, progress=lambda s: None)
    spec.write_text(text.replace('mjcf = "', f'mjcf = "{MODELS}/') + '\n[extraction]\nmethod = "simplex"\n')
    with pytest.raises(SpecError, match=r"extraction\.method is 'simplex'; expected one of 'analytic', 'differences'"):
        load_grasp(spec, progress=lambda s: None)


def test_generalized_forces_at_once_equal_mj_applyFT():
    """Spring mode adds every contact wrench's generalized force in one pass from the dof axes
    (derivatives.generalized_force); MuJoCo's mj_applyFT, one wrench at a time, is the reference."""
    from graspkit.scene.derivatives import Tree, generalized_force

    m = mujoco.MjModel.from_xml_string(TREE)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    d.qpos[:] = m.qpos0
    mujoco.mj_integratePos(m, d.qpos, rng.normal(size=m.nv), 1.0)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    bodies = np.array([m.body(b).id for b in ("l1", "l2", "object", "palm", "l2")])
    points, F, M = rng.normal(size=(3, bodies.size, 3))
    expected = np.zeros(m.nv)
    for b, p, f, t in zip(bodies, points, F, M):
        mujoco.mj_applyFT(m, d, f, t, p, int(b), expected)
    tree = Tree(m)
    np.testing.assert_allclose(generalized_force(tree, d, tree.below(bodies), points, F, M), expected, atol=1e-13)


def test_rotation_vectors_at_once_equal_mujocos():
    from graspkit.sim.forces import rotvec, rotvecs

    rng = np.random.default_rng(4)
    axes = rng.normal(size=(40, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([[0.0, 1e-12, 1e-9, 1e-6, 1e-3, 0.5, 2.0, 3.0, np.pi - 1e-6, np.pi], rng.uniform(0, np.pi, 30)])
    R = np.zeros((40, 3, 3))
    for i, (a, t) in enumerate(zip(axes, angles)):
        q = np.concatenate([[np.cos(t / 2)], np.sin(t / 2) * a])
        mujoco.mju_quat2Mat(R[i].reshape(9), q)
    expected = np.array([rotvec(r) for r in R])
    got = rotvecs(R)
    # a half turn has two rotation vectors (+-pi a): compare rotations there
    for i in range(40):
        if angles[i] > np.pi - 1e-3:
            assert abs(np.linalg.norm(got[i]) - angles[i]) < 1e-9
            assert abs(abs(got[i] @ axes[i]) - angles[i]) < 1e-9
        else:
            np.testing.assert_allclose(got[i], expected[i], atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([(3,), (1, 3), (7, 3), (2, 5, 3), (0, 3)]),
       st.sampled_from(["same", "vector", "broadcast"]))
def test_cross_products_equal_numpys(seed, shape, kind):
    """graspkit's small-array cross product (one matmul by the Levi-Civita symbol for equal
    shapes, component formulas otherwise) against numpy's own, exactly."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=shape) * 10.0 ** rng.uniform(-3, 3)
    b = rng.normal(size={"same": shape, "vector": (3,), "broadcast": (1,) * (len(shape) - 1) + (3,)}[kind])
    expected = np.cross(a, b)
    got = cross(a, b)
    assert got.shape == expected.shape
    np.testing.assert_array_equal(got, expected)


def test_skew_matrices_are_the_cross_product_matrices():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(5, 2, 3))
    S = skew(v)
    assert S.shape == (5, 2, 3, 3)
    for index in np.ndindex(5, 2):
        x, y, z = v[index]
        np.testing.assert_array_equal(S[index], [[0, -z, y], [z, 0, -x], [-y, x, 0]])
