"""MuJoCo's contact wrenches summed per geom pair, and the contact frames, against closed forms."""

import mujoco
import numpy as np
import pytest

from graspkit.scene.contact_models import contact_frames
from graspkit.scene.detection import pair_wrench, pair_wrenches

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
