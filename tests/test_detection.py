"""MuJoCo's contact wrenches summed per geom pair, and the contact frames, against closed forms."""

import mujoco
import numpy as np
import pytest

from graspkit.scene.contact_models import contact_frames
from graspkit.scene.detection import pair_wrench, pair_wrenches
from graspkit.scene.rolling import nearest_contact, nearest_contacts, rotation_between, rotations_between

BOX = """
<mujoco>
  <option gravity="0 0 -9.81" timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 .1"/>
    <geom name="post" type="box" size=".05 .05 .2" pos=".8 0 .2"/>
    <body name="box" pos="0.1 -0.2 .06">
      <freejoint/>
      <geom name="box" type="box" size=".1 .08 .06" mass="{mass}"/>
    </body>
  </worldbody>
</mujoco>
"""


def _resting_box(mass):
    m = mujoco.MjModel.from_xml_string(BOX.format(mass=mass))
    d = mujoco.MjData(m)
    for _ in range(1500):  # settle on the floor
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    return m, d


@pytest.mark.parametrize("mass", [0.5, 2.0])
def test_a_resting_box_carries_its_weight_about_its_centre(mass):
    """Four floor contacts of one geom pair: their sum is the weight, upward on the box, with no
    moment about the box's centre line; the floor (the pair reversed) gets the opposite force."""
    m, d = _resting_box(mass)
    floor, box, post = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("floor", "box", "post"))
    assert d.ncon == 4
    centre = d.xpos[m.body("box").id]
    below = centre - [0.0, 0.0, 0.06]
    F, M = pair_wrenches(m, d, [(floor, box), (box, floor), (post, box)], [below, below, below])
    weight = mass * 9.81
    np.testing.assert_allclose(F[0], [0.0, 0.0, weight], atol=1e-6 * weight)
    np.testing.assert_allclose(M[0], 0.0, atol=1e-6 * weight)
    np.testing.assert_allclose(F[1], -F[0], atol=1e-12)
    np.testing.assert_array_equal(F[2], 0.0)  # no contact between the post and the box
    # the moment about another point: r x F with r from that point to the centre line
    elsewhere = below + [0.3, -0.1, 0.2]
    _, M2 = pair_wrenches(m, d, [(floor, box)], [elsewhere])
    np.testing.assert_allclose(M2[0], np.cross(below - elsewhere, F[0]), atol=1e-6 * weight)
    one = pair_wrench(m, d, floor, box, below)
    np.testing.assert_array_equal(one[0], F[0])
    np.testing.assert_array_equal(one[1], M[0])


def test_the_nearest_contact_of_each_pair_is_the_corner_nearest_the_point():
    """The box's four floor contacts sit under its corners: a point beside a corner picks that
    contact, with the floor's normal into the box (up) whichever way the pair is named; a pair
    without a contact gets none."""
    m, d = _resting_box(1.0)
    floor, box, post = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("floor", "box", "post"))
    corners = np.array([d.contact.pos[k] for k in range(d.ncon)])
    order = [2, 0, 3, 1]
    points = corners[order] + [0.01, -0.02, 0.05]  # nearer its own corner than any other (they are 0.16 m apart)
    k, normals = nearest_contacts(d, [(floor, box), (box, floor), (floor, box), (floor, box), (post, box)],
                                  np.vstack([points, corners[:1]]))
    np.testing.assert_array_equal(k[:4], order)
    assert k[4] == -1 and np.array_equal(normals[4], np.zeros(3))
    np.testing.assert_allclose(normals[[0, 2, 3]], np.tile([0.0, 0.0, 1.0], (3, 1)), atol=1e-9)  # into the box
    np.testing.assert_allclose(normals[1], [0.0, 0.0, -1.0], atol=1e-9)  # into the floor, the pair's object
    con, n = nearest_contact(d, floor, box, points[0])
    assert np.array_equal(np.array(con.pos), corners[2]) and np.array_equal(n, normals[0])
    assert nearest_contact(d, post, box, points[0]) is None


def test_the_smallest_rotation_between_two_directions_turns_about_their_common_normal():
    """Rodrigues' formula about a x b by the angle between them, written out per pair."""
    rng = np.random.default_rng(5)
    a = rng.normal(size=(8, 3))
    b = rng.normal(size=(8, 3))
    b[0] = a[0] * 2.0  # the same direction: no turn
    a, b = a / np.linalg.norm(a, axis=1)[:, None], b / np.linalg.norm(b, axis=1)[:, None]
    R = rotations_between(a, b)
    for Ri, ai, bi in zip(R, a, b):
        axis = np.cross(ai, bi)
        s = np.linalg.norm(axis)
        K = np.zeros((3, 3)) if s == 0 else np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]) / s
        angle = np.arctan2(s, ai @ bi)
        np.testing.assert_allclose(Ri, np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K, atol=1e-12)
        np.testing.assert_allclose(Ri @ ai, bi, atol=1e-12)
    np.testing.assert_array_equal(rotation_between(a[3], b[3]), R[3])
    with pytest.raises(Exception, match="turned over"):
        rotations_between(a[:2], -a[:2])


def test_contact_frames_are_right_handed_with_the_normal_first():
    rng = np.random.default_rng(3)
    normals = rng.normal(size=(6, 3)) * rng.uniform(0.1, 5, size=(6, 1))
    tangents = np.cross(normals, rng.normal(size=(6, 3))) + 1e-3 * normals  # a hair off orthogonal
    R = contact_frames(normals, tangents, frames="contact", planar=False)
    for Ri, n, t in zip(R, normals, tangents):
        np.testing.assert_allclose(Ri.T @ Ri, np.eye(3), atol=1e-12)
        assert np.isclose(np.linalg.det(Ri), 1.0)
        np.testing.assert_allclose(Ri[:, 0], n / np.linalg.norm(n), atol=1e-12)
        t = t - (t @ Ri[:, 0]) * Ri[:, 0]
        np.testing.assert_allclose(Ri[:, 1], t / np.linalg.norm(t), atol=1e-12)
    P = contact_frames(normals, tangents, frames="contact", planar=True)
    for Pi, n in zip(P, normals):
        flat = np.array([n[0], n[1], 0.0])
        np.testing.assert_allclose(Pi[:, 0], flat / np.linalg.norm(flat), atol=1e-12)
        np.testing.assert_allclose(Pi[:, 2], [0.0, 0.0, 1.0])
        np.testing.assert_allclose(Pi[:, 1], np.cross([0.0, 0.0, 1.0], Pi[:, 0]), atol=1e-12)
    np.testing.assert_array_equal(contact_frames(normals, tangents, frames="world", planar=False), np.tile(np.eye(3), (6, 1, 1)))
