"""Extraction through MuJoCo against closed forms and complex-step derivatives.

- The paper's power grasp (models/seed_power_grasp.xml): G, J, Q_j, U_j, U_g equal the planar
  closed forms of tests/planar.py.
- Random spatial chains (tests/spatial.py, written to MJCF): every term equals the complex-step
  derivative of the same kinematics, for hard, soft-finger and complete contacts, for both hand
  Jacobian points, by both methods (analytic, central differences), and U_g = 0 in the
  object-frame wrench convention.
"""

from pathlib import Path

import mujoco
import numpy as np
import pytest
from planar import load_reference, seed_power_grasp_terms
from spatial import hand_mjcf, random_spatial_hand

from graspkit.scene.contact_models import selection
from graspkit.scene.extraction import Kinematics, MaterialContact, extract
from graspkit.scene.grasp import load_grasp

MODELS = Path(__file__).resolve().parents[1] / "models"
MODEL_OF_SIZE = {3: "hard_finger", 4: "soft_finger", 6: "complete"}


@pytest.fixture(scope="module")
def seed_grasp():
    return load_grasp(MODELS / "seed_power_grasp.toml")


def test_seed_terms_equal_the_closed_form(seed_grasp):
    closed = seed_power_grasp_terms()
    for name in ("G", "J"):
        np.testing.assert_allclose(getattr(seed_grasp.model, name), closed[name], atol=1e-12, err_msg=name)
    for name in ("Qj", "Uj", "Ug"):
        np.testing.assert_allclose(getattr(seed_grasp.model, name), closed[name], atol=1e-9, err_msg=name)
    assert seed_grasp.extraction.error["Qj"] < 1e-6


def test_seed_contacts_joints_and_sources(seed_grasp):
    ref = load_reference()
    assert list(seed_grasp.joints) == ref["hand"]["joint_order"]
    for c, expected in zip(seed_grasp.contacts, ref["contacts"]["order"]):
        np.testing.assert_allclose(c.point[:2], expected["point"], atol=1e-9)
        assert c.hand_body == "f" + expected["hand_link"][-3] + "l" + expected["hand_link"][-1]
        assert c.model == "planar_hard_finger" and list(c.preload) == expected["preload"]
        # the normal points into the object: from the corner towards the centre
        assert np.dot(c.normal[:2], expected["point"]) < 0
    assert "joint stiffness" in seed_grasp.sources["Kq"]
    np.testing.assert_allclose(seed_grasp.model.Kq, 10 * np.eye(8))
    np.testing.assert_allclose(seed_grasp.w0, 0, atol=1e-12)  # self-balanced preload


def spatial_case(seed, point="material", wrench="world", zero_preload=False, method="analytic"):
    rng = np.random.default_rng(seed)
    hand = random_spatial_hand(rng, fingers=3, joints=3)
    if zero_preload:
        for c in hand.contacts:
            c.preload = np.zeros(c.size)
    m = mujoco.MjModel.from_xml_string(hand_mjcf(hand))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
    contacts = []
    for c in hand.contacts:
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"f{c.finger}l{c.link}")
        p = hand._reference_point(c)
        contacts.append(MaterialContact(body, obj, np.asarray(c.local, float), p - hand.origin, c.frame,
                                        selection(MODEL_OF_SIZE[c.size])))
    hand_dofs = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"f{f}j{j}")]
                 for f in range(3) for j in range(3)]
    object_dofs = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]
                   for n in ("ux", "uy", "uz", "urx", "ury", "urz")]
    kin = Kinematics(m, m.qpos0, hand_dofs, object_dofs)
    fc = np.concatenate([c.preload for c in hand.contacts])
    return hand, extract(kin, contacts, fc, point=point, wrench=wrench, method=method)


@pytest.mark.parametrize("method", ["analytic", "differences"])
@pytest.mark.parametrize("point", ["material", "coincident"])
@pytest.mark.parametrize("seed", range(6))
def test_spatial_terms_equal_complex_step(seed, point, method):
    hand, ex = spatial_case(seed, point=point, method=method)
    expected = hand.terms(point=point)
    assert ex.method == method
    np.testing.assert_allclose(ex.G, expected["G"], atol=1e-12)
    np.testing.assert_allclose(ex.J, expected["J"], atol=1e-12)
    exact = 1e-13 if method == "analytic" else 1e-9  # closed form: rounding only
    for name in ("Qj", "Uj", "Ug"):
        scale = max(1.0, np.max(np.abs(expected[name])))
        np.testing.assert_allclose(getattr(ex, name), expected[name], atol=exact * scale, err_msg=name)
        assert ex.error[name] < 1e-6 * scale
        # the reported bound holds: the analytic rounding bound and the differences' estimate
        assert np.max(np.abs(getattr(ex, name) - expected[name])) <= max(ex.error[name], 1e-15 * scale)


def test_material_and_coincident_points_differ_with_preload():
    _, a = spatial_case(0, point="material")
    _, b = spatial_case(0, point="coincident")
    assert np.max(np.abs(a.Qj - b.Qj)) > 1e-3


def test_object_frame_wrench_has_no_ug():
    _, world = spatial_case(1)
    _, obj = spatial_case(1, wrench="object")
    assert np.max(np.abs(world.Ug)) > 1e-3
    assert np.all(obj.Ug == 0)
    np.testing.assert_array_equal(obj.G, world.G)
    np.testing.assert_array_equal(obj.Qj, world.Qj)


def test_all_four_conventions_agree_without_preload():
    results = [spatial_case(2, point=p, wrench=w, zero_preload=True)[1]
               for p in ("material", "coincident") for w in ("world", "object")]
    for r in results[1:]:
        for name in ("G", "J", "Qj", "Uj", "Ug"):
            np.testing.assert_allclose(getattr(r, name), getattr(results[0], name), atol=1e-12)
    assert np.all(results[0].Qj == 0)


def test_contacts_of_a_convex_pair_against_the_closed_form():
    """Capsules pressed on a disc's rim (MuJoCo's convex collider: a capsule-cylinder pair),
    0.4 um apart: the closed form puts the contact points at x = +-(0.05 + 0.2e-6), y = 0, with
    normals along x. Detection runs the collider at a tight tolerance and says what that changed."""
    from graspkit import load_grasp

    grasp = load_grasp(Path(__file__).parent / "scenes" / "disc_pinch.toml", progress=lambda s: None)
    for c, sign in zip(grasp.contacts, (-1.0, 1.0)):
        assert abs(c.point[0] - sign * 0.0500002) < 1e-12
        assert abs(c.point[1]) < 1e-12 and abs(c.point[2]) < 1e-12  # along the rim too: the closed form
        assert np.allclose(c.normal, [-sign, 0, 0], atol=1e-12)
        assert abs(c.distance - 4e-7) < 1e-12
    assert any("ccd_tolerance" in n and "from those at its default" in n for n in grasp.notes)
    assert any("2 cylinder side contact(s) in closed form" in n for n in grasp.notes)


def _cylinder_pair(kind: str, pose, size, cyl=(0.05, 0.02)):
    """A cylinder (radius, half height) at the origin and a sphere or capsule at ``pose``."""
    import mujoco

    other = (f'<geom name="o" type="{kind}" size="{size}" pos="{pose[0]} {pose[1]} {pose[2]}" '
             f'euler="{pose[3]} {pose[4]} {pose[5]}"/>')
    xml = (f'<mujoco><worldbody><geom name="c" type="cylinder" size="{cyl[0]} {cyl[1]}"/>'
           f'<body>{other}<freejoint/></body></worldbody></mujoco>')
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    m.geom_margin[:] = 0.01
    mujoco.mj_forward(m, d)
    return m, d


@pytest.mark.parametrize("kind, pose, size", [
    ("sphere", (0.0610, 0.0, 0.005, 0, 0, 0), "0.011"),                # a sphere on the side
    ("capsule", (0.0, -0.0605, -0.004, 0, 90, 35), "0.01 0.03"),       # a tilted capsule on the side
    ("capsule", (0.04, 0.0415, 0.0, 20, 0, 90), "0.008 0.02"),         # off the axis plane, turned
])
def test_cylinder_side_contacts_against_the_closed_form(kind, pose, size):
    """The refined contact of a cylinder against a sphere or capsule, checked without its formula."""
    from graspkit.scene.detection import DetectedContact
    from graspkit.scene.refine import refine

    m, d = _cylinder_pair(kind, pose, size)
    assert d.ncon >= 1
    con = d.contact[0]
    frame = np.array(con.frame).reshape(3, 3)
    sign = 1.0 if con.geom1 == 1 else -1.0  # normal from the hand (the other geom) into the object (the cylinder)
    c = DetectedContact(1, 0, 1, 0, np.array(con.pos), sign * frame[0], sign * frame[1], float(con.dist), np.zeros(2))
    r = refine(m, d, c)
    assert r is not None
    # independent checks: the gap against a dense sampling of the other geom's axis, the
    # optimality of the normal (perpendicular to the axis where the nearest point is inside it),
    # and the cylinder's surface point at radius R
    half = d.geom_xmat[1].reshape(3, 3)[:, 2] * (m.geom_size[1][1] if kind == "capsule" else 0.0)
    a, b = d.geom_xpos[1] - half, d.geom_xpos[1] + half
    ts = np.linspace(0.0, 1.0, 2_000_001)
    rho = np.hypot(a[0] + ts * (b - a)[0], a[1] + ts * (b - a)[1])
    R, rr = m.geom_size[0][0], m.geom_size[1][0]
    assert abs(r.distance - (rho.min() - R - rr)) < 1e-12
    k = int(rho.argmin())
    if 0 < k < ts.size - 1:
        assert abs(r.normal @ (b - a)) < 1e-12 * np.linalg.norm(b - a)
    assert abs(r.normal[2]) < 1e-15 and abs(np.linalg.norm(r.normal) - 1) < 1e-15
    on_cylinder = r.point + 0.5 * r.distance * r.normal
    assert abs(np.hypot(on_cylinder[0], on_cylinder[1]) - R) < 1e-15
    nearest = a + ts[k] * (b - a)
    assert np.linalg.norm(on_cylinder[:2] / R - nearest[:2] / np.hypot(*nearest[:2])) < 1e-6
    assert np.linalg.norm(r.point - c.point) < 1e-5  # and MuJoCo's collider agrees to its tolerance
