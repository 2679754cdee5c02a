"""The rolling-contact model's preload terms against closed forms on primitive pairs.

Each scene is a hand body on three slides and a hinge (about z, through a pivot off the body)
carrying one geom, and an object on graspkit's spatial virtual chain (slides along x, y, z, then
hinges about x, y, z in series) carrying the other. The contact geometry (point, normal) of the
pair is written out by hand for each primitive pair, the generalized forces of fc held in the
rolling frame follow, and complex steps differentiate them exactly: Q_j, U_j, U_g and Q_g must agree with
graspkit's differences over MuJoCo's re-detected contacts to 1e-8.
"""

import mujoco
import numpy as np
import pytest

from graspkit.errors import SpecError
from graspkit.scene.contact_models import contact_frame
from graspkit.scene.detection import DetectedContact
from graspkit.scene.extraction import Kinematics, extract, material_contacts
from graspkit.scene.rolling import RollingContacts

PIVOT = np.array([-0.1, 0.05, 0.0])  # the hand hinge's anchor in the hand body frame
CHAIN = """
      <joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 1 0"/><joint type="slide" axis="0 0 1"/>
      <joint type="hinge" axis="1 0 0"/><joint type="hinge" axis="0 1 0"/><joint type="hinge" axis="0 0 1"/>"""


def scene(hand_pos, hand_geom: str, object_pos, object_geom: str) -> mujoco.MjModel:
    xml = f"""<mujoco><option gravity="0 0 0"/><worldbody>
    <body name="hand" pos="{' '.join(map(str, hand_pos))}">
      <joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 1 0"/><joint type="slide" axis="0 0 1"/>
      <joint type="hinge" axis="0 0 1" pos="{' '.join(map(str, PIVOT))}"/>
      {hand_geom}
    </body>
    <body name="object" pos="{' '.join(map(str, object_pos))}">{CHAIN}
      {object_geom}
    </body></worldbody></mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


def graspkit_terms(m: mujoco.MjModel, fc: np.ndarray):
    """Q_j, U_j, U_g, Q_g by graspkit's rolling extraction, and the reference contact."""
    d = mujoco.MjData(m)
    m.geom_margin[:] = 1e-3
    mujoco.mj_forward(m, d)
    assert d.ncon >= 1
    con = d.contact[0]
    frame = np.array(con.frame).reshape(3, 3)
    sign = 1.0 if m.geom_bodyid[con.geom2] == 2 else -1.0  # normal into the object (body 2)
    g1, g2 = int(con.geom1), int(con.geom2)
    hand_geom, object_geom = (g1, g2) if sign > 0 else (g2, g1)
    c = DetectedContact(1, 2, hand_geom, object_geom, np.array(con.pos), sign * frame[0], sign * frame[1],
                        float(con.dist), np.array(con.solref))
    m.geom_margin[:] = 0.0
    frames = [contact_frame(c.normal, c.tangent, frames="contact", planar=False)]
    material = material_contacts(m, d, [c], frames, ["hard_finger"])
    kin = Kinematics(m, np.zeros(m.nq), np.arange(4), np.arange(4, 10))
    rolling = RollingContacts(kin, [c], material, 1e-3)
    ex = extract(kin, material, fc, rolling=rolling)
    return ex, c, frames[0]


def rot(axis: int, angle):
    """The rotation by ``angle`` about the world axis ``axis`` (Rodrigues)."""
    K = np.zeros((3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    K[j, i], K[i, j] = 1.0, -1.0
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def closed_form(hand_pos, object_pos, geometry, fc_world_ref, n_ref):
    """Q_j, U_j, U_g, Q_g of the closed-form contact ``geometry(hand, object) -> (point, normal)``
    with the force held in the rolling frame (``fc_world_ref``: the force at the reference,
    world; the frame turns with the object and then from its normal to the contact's), by
    complex-step differentiation (exact to rounding)."""

    def forces(x):
        q, u = x[:4], x[4:]
        pivot = np.asarray(hand_pos) + q[:3] + PIVOT
        R_h = rot(2, q[3])
        hand = {"R": R_h, "at": lambda local: pivot + R_h @ (np.asarray(local, float) - PIVOT)}
        o = np.asarray(object_pos) + u[:3]
        R_o = rot(0, u[3]) @ rot(1, u[4]) @ rot(2, u[5])
        obj = {"R": R_o, "at": lambda local: o + R_o @ np.asarray(local, float)}
        p, n = geometry(hand, obj)
        a = R_o @ n_ref
        v = np.cross(a, n)
        vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        F = (np.eye(3) + vx + vx @ vx / (1 + a @ n)) @ R_o @ fc_world_ref
        tau = np.concatenate([F, [np.cross(p - pivot, F)[2]]])
        axes = [np.array([1.0, 0, 0]), rot(0, u[3]) @ [0, 1.0, 0], rot(0, u[3]) @ rot(1, u[4]) @ [0, 0, 1.0]]
        w = np.concatenate([F, [ax @ np.cross(p - o, F) for ax in axes]])
        return np.concatenate([tau, w])

    h = 1e-30
    D = np.array([forces(1j * h * e).imag / h for e in np.eye(10)]).T  # rows: tau (4), w (6); columns: q, u
    return D[:4, :4], D[:4, 4:], D[4:, 4:], D[4:, :4]


def sphere_on_plane(r, face_point, face_normal):
    def geometry(hand, obj):
        c = hand["at"]((0, 0, 0))
        m_ = obj["R"] @ face_normal
        dist = m_ @ (c - obj["at"](face_point)) - r
        return c - m_ * (r + dist / 2), -m_
    return geometry


def sphere_on_sphere(r1, r2, centre):
    def geometry(hand, obj):
        c, s = hand["at"]((0, 0, 0)), obj["at"](centre)
        length = np.sqrt((s - c) @ (s - c))
        n = (s - c) / length
        return c + n * (r1 + (length - r1 - r2) / 2), n
    return geometry


def capsule_on_edge(r, axis, edge_point, edge_direction):
    def geometry(hand, obj):
        c, dh = hand["at"]((0, 0, 0)), hand["R"] @ axis
        e, t = obj["at"](edge_point), obj["R"] @ np.asarray(edge_direction, float)
        w0 = c - e
        A, B, C, D, E = dh @ dh, dh @ t, t @ t, dh @ w0, t @ w0
        den = A * C - B * B
        s_, t_ = (B * E - C * D) / den, (A * E - B * D) / den
        gap = (e + t * t_) - (c + dh * s_)
        length = np.sqrt(gap @ gap)
        n = gap / length
        return c + dh * s_ + n * (r + (length - r) / 2), n
    return geometry


def sphere_on_cylinder_side(r, R, axis_point):
    def geometry(hand, obj):
        c, a, z = hand["at"]((0, 0, 0)), obj["at"](axis_point), obj["R"] @ np.array([0.0, 0.0, 1.0])
        radial = (c - a) - ((c - a) @ z) * z
        rho = np.sqrt(radial @ radial)
        out = radial / rho
        return c - out * (r + (rho - R - r) / 2), -out
    return geometry


def check(ex, reference):
    for name, want in zip(("Qj", "Uj", "Ug", "Qg"), reference):
        got = getattr(ex, name)
        assert np.max(np.abs(got - want)) <= 1e-8 * max(1.0, float(np.max(np.abs(want)))), (name, got, want)


def test_sphere_on_a_tilted_box_face_with_a_tangential_preload():
    """Sphere on plane: the face of a tilted box (MuJoCo's planes are static; the object moves)."""
    tilt = np.array([0.3, -0.2, 0.9])
    normal = tilt / np.linalg.norm(tilt)
    face = 0.1 * normal  # the face through this point of the object frame, normal `normal`
    r, obj_pos = 0.05, np.array([0.01, 0.02, 0.0])
    centre = obj_pos + face + r * normal + 0.02 * np.cross(normal, [0, 0, 1.0])
    m = scene(centre, f'<geom type="sphere" size="{r}"/>', obj_pos,
              f'<geom type="box" size="0.3 0.3 0.05" pos="{" ".join(map(str, face - 0.05 * normal))}" '
              f'zaxis="{" ".join(map(str, normal))}"/>')
    fc = np.array([2.0, 0.3, -0.2])  # hard finger: normal and two tangential components
    ex, c, frame = graspkit_terms(m, fc)
    assert np.allclose(c.normal, -normal, atol=1e-12)
    check(ex, closed_form(centre, obj_pos, sphere_on_plane(r, face, normal), frame @ fc, -normal))


def test_sphere_on_sphere():
    r1, r2, obj_pos = 0.04, 0.07, np.array([0.0, 0.0, 0.0])
    centre_local = np.array([0.01, -0.02, 0.03])
    direction = np.array([0.5, 0.4, 0.6]) / np.linalg.norm([0.5, 0.4, 0.6])
    hand = obj_pos + centre_local + (r1 + r2) * direction
    m = scene(hand, f'<geom type="sphere" size="{r1}"/>', obj_pos,
              f'<geom type="sphere" size="{r2}" pos="{" ".join(map(str, centre_local))}"/>')
    fc = np.array([1.5, 0.0, 0.0])
    ex, c, frame = graspkit_terms(m, fc)
    check(ex, closed_form(hand, obj_pos, sphere_on_sphere(r1, r2, centre_local), frame @ fc, -direction))


def test_capsule_side_on_a_box_edge():
    # the box's edge along z at (0.1, 0.1) in the object frame; the capsule's axis in the xy plane,
    # across the edge's diagonal, touching it at its side (the seed power grasp's contacts)
    half, r, obj_pos = 0.1, 0.03, np.array([0.0, 0.0, 0.0])
    diagonal = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    axis = np.array([-1.0, 1.0, 0.3]) / np.linalg.norm([-1.0, 1.0, 0.3])
    corner = np.array([half, half, 0.0])
    hand = obj_pos + corner + r * diagonal
    m = scene(hand, f'<geom type="capsule" size="{r}" fromto="{" ".join(map(str, -0.05 * axis))} '
                    f'{" ".join(map(str, 0.05 * axis))}"/>', obj_pos, f'<geom type="box" size="{half} {half} {half}"/>')
    fc = np.array([1.0, 0.0, 0.0])
    ex, c, frame = graspkit_terms(m, fc)
    assert np.allclose(c.normal, -diagonal, atol=1e-9)
    check(ex, closed_form(hand, obj_pos, capsule_on_edge(r, axis, corner, (0.0, 0.0, 1.0)), frame @ fc, -diagonal))


def test_sphere_on_a_cylinders_side():
    """MuJoCo's convex collider handles this pair; graspkit's closed form (refine.py) replaces it
    in every difference step."""
    r, R, obj_pos = 0.03, 0.08, np.array([0.0, 0.0, 0.0])
    direction = np.array([0.6, 0.8, 0.0])
    hand = obj_pos + np.array([0.0, 0.0, 0.02]) + (R + r) * direction
    m = scene(hand, f'<geom type="sphere" size="{r}"/>', obj_pos, f'<geom type="cylinder" size="{R} 0.1"/>')
    fc = np.array([1.2, 0.1, -0.05])
    ex, c, frame = graspkit_terms(m, fc)
    assert np.allclose(c.normal, -direction, atol=1e-6)
    check(ex, closed_form(hand, obj_pos, sphere_on_cylinder_side(r, R, (0.0, 0.0, 0.0)), frame @ fc, c.normal))


def test_material_and_rolling_terms_differ_by_the_curvature():
    """On the sphere pair the two models' U_g differ (the contact point moves with the hand):
    the rolling model is not the material-point one under another name."""
    r1, r2 = 0.04, 0.07
    direction = np.array([0.0, 0.6, 0.8])
    m = scene((r1 + r2) * direction, f'<geom type="sphere" size="{r1}"/>', (0, 0, 0), f'<geom type="sphere" size="{r2}"/>')
    ex, c, frame = graspkit_terms(m, np.array([1.0, 0.0, 0.0]))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    material = material_contacts(m, d, [c], [frame], ["hard_finger"])
    plain = extract(Kinematics(m, np.zeros(m.nq), np.arange(4), np.arange(4, 10)), material, np.array([1.0, 0.0, 0.0]))
    assert np.max(np.abs(ex.Ug - plain.Ug)) > 1e-3
    assert plain.Qg is None and np.max(np.abs(ex.Qg)) > 1e-3


def test_a_mesh_pair_is_refused(tmp_path):
    from graspkit.scene.grasp import load_grasp

    xml = tmp_path / "mesh.xml"
    xml.write_text("""<mujoco><asset><mesh name="tet" vertex="0 0 0  0.1 0 0  0 0.1 0  0 0 0.1"/></asset><worldbody>
      <body name="finger" pos="0 0 0.1501"><joint name="j" type="slide" axis="0 0 1" stiffness="10"/>
        <geom type="mesh" mesh="tet"/></body>
      <body name="object" pos="0 0 0"><freejoint/><geom type="box" size="0.2 0.2 0.05" pos="0 0 0.1"/></body>
    </worldbody></mujoco>""")
    spec = tmp_path / "mesh.toml"
    spec.write_text('mjcf = "mesh.xml"\nobject = "object"\n[contacts]\nmodel = "hard_finger"\nmargin = 1e-3\n'
                    '[preload]\nsource = "zero"\n[stiffness]\nkc = 100.0\nkq = 10.0\n[conventions]\ncontact = "rolling"\n')
    with pytest.raises(SpecError, match="convex collider.*conventions.contact = 'material'"):
        load_grasp(spec)


def _welded_tripod(folder):
    """The tripod with its distal capsules colliding too, in soft-finger contacts: each distal
    link touches the ball twice."""
    from pathlib import Path

    models = Path(__file__).resolve().parents[1] / "models"
    xml = (models / "tripod_hand.xml").read_text()
    assert xml.count(' contype="0" conaffinity="0"/>') == 3
    (folder / "tripod_hand.xml").write_text(xml.replace(' contype="0" conaffinity="0"/>', "/>"))
    spec = (models / "tripod_hand_rolling.toml").read_text().replace('model = "hard_finger"', 'model = "soft_finger"').replace(
        "[stiffness]\n", "[stiffness]\nkc_torsion = 0.002\n")
    (folder / "welded.toml").write_text(spec)
    return folder / "welded.toml"


def test_an_over_constrained_sticking_grasp_is_said_to_be_one(tmp_path):
    """When each distal link touches the ball twice (capsule and pad), with friction and torsion
    sticking, friction forces are indeterminate and friction alone locks the ball in most
    directions, which the analysis says rather than presenting the sticking springs' numbers as
    MuJoCo's."""
    from pathlib import Path

    from graspkit.scene.grasp import load_grasp

    grasp = load_grasp(_welded_tripod(tmp_path), progress=lambda s: None)
    import re

    notes = " ".join(grasp.notes)
    # six soft-finger contacts, each sticking in two tangents and its torsion
    rows, rank, free = map(int, re.search(r"the (\d+) sticking directions have rank (\d+): (\d+) combination", notes).groups())
    assert rows == 6 * 3 and rank < rows and free == rows - rank
    # two sticking contacts weld each distal link to the ball: three fingers of three joints cannot follow it freely
    locked = int(re.search(r"sticking friction alone locks (\d+) of the object's 6 directions", notes).group(1))
    assert 1 <= locked <= 6
    from graspkit.sim.contacts import ContactReplay

    replay = ContactReplay(grasp)
    replay_notes = " ".join(replay.notes)  # and contacts mode repeats it beside its errors
    assert "statically indeterminate" in replay_notes and f"locks {locked} of the object's 6 directions" in replay_notes
    assert (replay.determinate.indeterminate, replay.determinate.locked) == (free, locked)
    seed = load_grasp(Path(__file__).resolve().parents[1] / "models" / "seed_power_grasp_synergy_rolling.toml")
    assert not any("sticking directions have rank" in n or "locks" in n for n in seed.notes)


def test_q_g_travels_through_a_matrix_file(tmp_path):
    from pathlib import Path

    from graspkit.cli import main
    from graspkit.io.matrixfile import load_matrix_file
    from graspkit.scene.grasp import load_grasp

    spec = Path(__file__).resolve().parents[1] / "models" / "seed_power_grasp_synergy_rolling.toml"
    assert main(["extract", str(spec), "-o", str(tmp_path / "m.npz")]) == 0
    model = load_matrix_file(tmp_path / "m.npz")
    assert np.array_equal(model.Qg, load_grasp(spec).model.Qg) and np.max(np.abs(model.Qg)) > 1.0
