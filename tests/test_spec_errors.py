"""A spec or scene that does not fit gets one clear message naming the field and the choices."""

from pathlib import Path

import pytest

from graspkit.cli import main
from graspkit.errors import SceneError, SpecError
from graspkit.scene.grasp import load_grasp

ROOT = Path(__file__).resolve().parents[1]
SEED_XML = (ROOT / "models" / "seed_power_grasp.xml").read_text()
SEED_TOML = (ROOT / "models" / "seed_power_grasp.toml").read_text()
PINCH = Path(__file__).parent / "scenes"


def write(tmp_path, toml: str, xml: str | None = SEED_XML, name="seed_power_grasp.xml") -> Path:
    if xml is not None:
        (tmp_path / name).write_text(xml)
    spec = tmp_path / "spec.toml"
    spec.write_text(toml)
    return spec


def pinch(tmp_path, toml_edit=lambda t: t, xml_edit=lambda x: x) -> Path:
    (tmp_path / "pinch.xml").write_text(xml_edit((PINCH / "pinch.xml").read_text()))
    spec = tmp_path / "pinch.toml"
    spec.write_text(toml_edit((PINCH / "pinch.toml").read_text()))
    return spec


def error_of(spec: Path) -> str:
    with pytest.raises((SpecError, SceneError)) as info:
        load_grasp(spec)
    return str(info.value)


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda t: "colour = 'red'\n" + t, ["unknown key(s) colour", "the top level", "valid keys", "mjcf, object"]),
        (lambda t: t.replace('source = "keyframe"', 'source = "sometime"'), ["reference.source", "'qpos0', 'keyframe', 'settle'"]),
        (lambda t: t.replace('frames = "world"', 'frames = "mine"'), ["contacts.frames", "'contact', 'world'"]),
        (lambda t: t.replace('model = "planar_hard_finger"', 'model = "hard_finger"'), ["contacts.model", "planar problem takes", "planar_soft_finger"]),
        (lambda t: t.replace("margin = 1e-3", "margin = -1"), ["contacts.margin", "positive"]),
        (lambda t: t.replace("margin = 1e-3", "margin = 1e-3\nfriction = -0.5"), ["contacts.friction", "positive"]),
        (lambda t: t.replace("margin = 1e-3", "margin = 1e-3\nfriction = [1, 2, 3]"), ["contacts.friction", "[sliding, torsional]"]),
        (lambda t: t.replace("margin = 1e-3", "margin = 1e-3\nfriction = \"high\""), ["contacts.friction", "positive"]),
        (lambda t: t.replace("kc = 10.0", "kc = 'stiff'"), ["stiffness.kc", "numbers"]),
        (lambda t: t.replace("[stiffness]", "[stiffness]\nkz = 1"), ["unknown key(s) kz", "[stiffness]", "kc, kc_torsion, kq, ks"]),
        (lambda t: t.replace('mjcf = "seed_power_grasp.xml"', ""), ["mjcf", "missing"]),
        (lambda t: t + "\n[conventions]\njacobian = 'elsewhere'\n", ["conventions.jacobian", "'material', 'coincident'"]),
        (lambda t: t.replace("[preload]", "[preload]\nsource = 'zero'"), ["preload.values", "source = 'given'"]),
    ],
)
def test_spec_field_errors(tmp_path, edit, words):
    message = error_of(write(tmp_path, edit(SEED_TOML)))
    for word in words:
        assert word in message, (word, message)


def test_not_toml(tmp_path):
    assert "not valid TOML" in error_of(write(tmp_path, "mjcf = [unclosed"))


def test_mjcf_that_does_not_compile_names_file_and_line(tmp_path):
    message = error_of(write(tmp_path, SEED_TOML, SEED_XML.replace('<joint name="f1j2"', '<joint name="f1j2" typo="1"')))
    assert "MuJoCo could not compile it" in message and "seed_power_grasp.xml" in message and "line" in message


def test_missing_mjcf_file(tmp_path):
    assert "no such MJCF file" in error_of(write(tmp_path, SEED_TOML, xml=None))


def test_unknown_object_lists_the_bodies(tmp_path):
    message = error_of(write(tmp_path, SEED_TOML.replace('object = "object"', 'object = "cube"')))
    assert "'cube' is not a body" in message and "f1l1" in message and "object" in message


def test_unknown_hand_joint_lists_the_joints(tmp_path):
    message = error_of(write(tmp_path, 'hand_joints = ["f1j1", "f9j9"]\n' + SEED_TOML))
    assert "'f9j9' is not a joint of the hand" in message and "f2j4" in message


def test_object_without_degrees_of_freedom(tmp_path):
    xml = SEED_XML.replace('<joint name="object_x" type="slide" axis="1 0 0"/>', "").replace(
        '<joint name="object_y" type="slide" axis="0 1 0"/>', "").replace('<joint name="object_rz" type="hinge" axis="0 0 1"/>', "")
    xml = xml.replace('<key name="grasp" qpos="0 0 0  0 0 0 0  0 0 0 0"/>', '<key name="grasp" qpos="0 0 0 0  0 0 0 0"/>')
    assert "has no degrees of freedom" in error_of(write(tmp_path, SEED_TOML, xml))


def test_missing_keyframe_lists_the_keyframes(tmp_path):
    message = error_of(write(tmp_path, SEED_TOML.replace('keyframe = "grasp"', 'keyframe = "closed"')))
    assert "'closed' does not exist" in message and "grasp" in message


def test_synergy_rows_must_match_the_hand_joints(tmp_path):
    message = error_of(write(tmp_path, SEED_TOML + "\n[synergy]\nS = [[1.0], [0.0], [1.0]]\n"))
    assert "synergy.S has 3 rows" in message and "f1j1" in message


def test_preload_must_have_one_entry_per_contact(tmp_path):
    message = error_of(write(tmp_path, SEED_TOML.replace("values = [[-1, -1], [-1, 1], [1, -1], [1, 1]]", "values = [[-1, -1]]")))
    assert "preload.values has 1 entries" in message and "(4)" in message
    message = error_of(write(tmp_path, SEED_TOML.replace("values = [[-1, -1],", "values = [[-1, -1, 0],")))
    assert "preload.values[0] has 3 components" in message


def test_contact_order_names_must_match(tmp_path):
    message = error_of(write(tmp_path, SEED_TOML.replace('"f2l3"]', '"f2l3", "f2l1"]')))
    assert "'f2l1'" in message and "touch no object" in message
    message = error_of(write(tmp_path, SEED_TOML.replace('"f2l4", "f2l3"]', '"f2l4"]')))
    assert "does not name the contact of hand body 'f2l3'" in message


def test_no_contact_names_the_closest_pair(tmp_path):
    spec = pinch(tmp_path, lambda t: t.replace('source = "settle"', 'source = "keyframe"'))
    message = error_of(spec)
    assert "no hand/object contact" in message and "box_geom" in message and "distance 0.01" in message


def test_settle_that_does_not_come_to_rest(tmp_path):
    message = error_of(pinch(tmp_path, lambda t: t.replace("duration = 5.0", "duration = 0.12")))
    assert "did not settle within reference.duration = 0.12" in message
    message = error_of(pinch(tmp_path, lambda t: t.replace("duration = 5.0", "duration = 0.02")))
    assert "reference.duration is 0.02 s; settling needs at least 0.1 s" in message


def test_unknown_actuator_in_ctrl(tmp_path):
    message = error_of(pinch(tmp_path, lambda t: t.replace("left_servo = 0.02", "left_motor = 0.02")))
    assert "'left_motor' is not an actuator" in message and "left_servo" in message


def test_missing_joint_stiffness(tmp_path):
    xml = SEED_XML.replace('stiffness="10" damping="1"', 'damping="1"')
    message = error_of(write(tmp_path, SEED_TOML, xml))
    assert "stiffness.kq is missing" in message and "f1j1" in message and "no position actuator kp" in message


def test_missing_synergy_stiffness(tmp_path):
    assert "stiffness.ks" in error_of(pinch(tmp_path, lambda t: t.replace("ks = 100.0", "")))


def test_hand_hand_contacts_are_refused_by_name_left_out_on_request_or_read_from_mujoco(tmp_path):
    # two spheres on the fingers' base links overlap by 2 mm at x = 0: a contact between hand links
    # that MuJoCo pushes on
    xml = SEED_XML.replace(
        '<geom name="f1g1" fromto="0 0 0 0 1 0" mass="0.1"/>',
        '<geom name="f1g1" fromto="0 0 0 0 1 0" mass="0.1"/>'
        '<geom name="f1knob" type="sphere" pos="-1.401 0 0" size="0.1" contype="3" conaffinity="3"/>',
    ).replace(
        '<geom name="f2g1" fromto="0 0 0 0 1 0" mass="0.1"/>',
        '<geom name="f2g1" fromto="0 0 0 0 1 0" mass="0.1"/>'
        '<geom name="f2knob" type="sphere" pos="1.401 0 0" size="0.1" contype="3" conaffinity="3"/>',
    )
    message = error_of(write(tmp_path, SEED_TOML, xml))
    assert "contact between hand links or with the world 'f1knob/f2knob'" in message
    assert 'leave_out = ["contact:f1knob/f2knob"]' in message and 'stiffness.kq = "mujoco"' in message
    grasp = load_grasp(write(tmp_path, 'leave_out = ["contact:f1knob/f2knob"]\n' + SEED_TOML, xml))
    assert any("1 contact(s) between hand links are not grasp contacts" in n for n in grasp.notes)
    assert any("left out" in n and "contact:f1knob/f2knob" in n for n in grasp.notes)
    assert [e.key for e in grasp.left_out] == ["contact:f1knob/f2knob"] and len(grasp.contacts) == 4
    message = error_of(write(tmp_path, 'leave_out = ["contact:f1knob/nothing"]\n' + SEED_TOML, xml))
    assert "leave_out names 'contact:f1knob/nothing', which is no element of the MJCF" in message
    assert "contact:f1knob/f2knob" in message
    # an element of the MJCF that does not act here (another configuration's contact) may be listed
    grasp = load_grasp(write(tmp_path, 'leave_out = ["contact:f1knob/f2knob", "contact:f1g1/f2g1"]\n' + SEED_TOML, xml))
    assert [e.key for e in grasp.left_out] == ["contact:f1knob/f2knob"]


def test_cli_spec_error_is_one_line(tmp_path, capsys):
    spec = write(tmp_path, SEED_TOML.replace('object = "object"', 'object = "cube"'))
    assert main(["analyze", str(spec)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "is not a body" in err


def test_measured_preload_balances_gravity(tmp_path):
    grasp = load_grasp(pinch(tmp_path))
    assert [c.hand_body for c in grasp.contacts] == ["left", "right"]
    normals = [c.preload[0] for c in grasp.contacts]
    assert min(normals) > 1.0  # both pads push into the box
    # w + G fc = 0: the reference wrench is the box's weight (0.2 kg)
    assert grasp.w0[2] == pytest.approx(-0.2 * 9.81, rel=1e-3)
    assert abs(grasp.w0[0]) < 1e-6 and abs(grasp.w0[1]) < 1e-6
    assert "solref" in grasp.sources["Kc"] and "kp" in grasp.sources["Kq"]
    # MuJoCo's normal stiffness K / ((1 - d) A): solref K = 2000, the default solimp's d = 0.95 past
    # its width, and A = 1/m_box + 1/m_pad along the normal through the box's centre (0.2, 0.05 kg)
    A = 1 / 0.2 + 1 / 0.05
    assert grasp.model.Kc[0, 0] == pytest.approx(2000.0 / ((1 - 0.95) * A), rel=1e-6)
    assert grasp.model.Kq[0, 0] == pytest.approx(500.0)
