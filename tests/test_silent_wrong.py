"""Inputs that used to give a silently wrong result now give one clear line (exit 2), or a
verdict: one row per case, so the next case is one line."""

import re
from pathlib import Path

import numpy as np
import pytest

from graspkit.cli import main
from graspkit.cli.common import vector as _vector
from graspkit.errors import SceneError, SpecError
from graspkit.scene.grasp import load_grasp

ROOT = Path(__file__).resolve().parents[1]
SEED_XML = (ROOT / "models" / "seed_power_grasp.xml").read_text()
SEED_TOML = (ROOT / "models" / "seed_power_grasp.toml").read_text()


def _object_on_finger(xml: str) -> str:
    """The seed scene with the square a child of finger 1's first link (same world pose)."""
    block = re.search(r'    <body name="object".*?\n    </body>\n', xml, re.S).group(0)
    xml = xml.replace(block, "")
    inner = block.replace('<body name="object" childclass="object">', '<body name="object" childclass="object" pos="-1.5 2.5 0">')
    return xml.replace('<joint name="f1j1" springref="0.5"/>', '<joint name="f1j1" springref="0.5"/>\n' + inner, 1)


SCENES = [
    # (what, xml edit, toml edit, words of the one-line error)
    ("object welded to the world", lambda x: x.replace("</worldbody>", "</worldbody>\n  <equality><weld name=\"hold\" body1=\"object\"/></equality>"),
     lambda t: t, ["weld equality 'hold'", "object 'object'", "active=\"false\""]),
    ("object welded to a finger", lambda x: x.replace("</worldbody>", "</worldbody>\n  <equality><connect body1=\"object\" body2=\"f1l4\" anchor=\"0 0 0\"/></equality>"),
     lambda t: t, ["connect equality", "ties object 'object'"]),
    ("object joint coupled", lambda x: x.replace("</worldbody>", "</worldbody>\n  <equality><joint joint1=\"object_rz\" joint2=\"f1j1\"/></equality>"),
     lambda t: t, ["joint equality", "ties object"]),
    ("object mounted on a hand link", _object_on_finger, lambda t: t, ["child body of hand link 'f1l1'", "child of the world"]),
    ("margin far larger than the scene", lambda x: x, lambda t: t.replace("margin = 1e-3", "margin = 1e300"),
     ["contacts.margin 1e+300 is large against the scene", "at most 0.05 x the extent"]),
    ("a step that underflows", lambda x: x, lambda t: t + "\n[extraction]\nstep = 1e-300\n", ["extraction.step", "[1e-06, 0.05]"]),
    ("a step past the kinematics' curvature", lambda x: x, lambda t: t + "\n[extraction]\nstep = 10\n", ["extraction.step", "curvature"]),
]


@pytest.mark.parametrize(("what", "xml_edit", "toml_edit", "words"), SCENES, ids=[s[0] for s in SCENES])
def test_a_scene_graspkit_cannot_model_is_refused(tmp_path, capsys, what, xml_edit, toml_edit, words):
    (tmp_path / "seed_power_grasp.xml").write_text(xml_edit(SEED_XML))
    spec = tmp_path / "spec.toml"
    spec.write_text(toml_edit(SEED_TOML))
    with pytest.raises((SceneError, SpecError)) as info:
        load_grasp(spec, progress=lambda s: None)
    for w in words:
        assert w in str(info.value), str(info.value)
    assert main(["analyze", str(spec)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("graspkit: error:")


def test_an_inactive_weld_is_fine(tmp_path):
    xml = SEED_XML.replace("</worldbody>", "</worldbody>\n  <equality><weld body1=\"object\" active=\"false\"/></equality>")
    (tmp_path / "seed_power_grasp.xml").write_text(xml)
    spec = tmp_path / "spec.toml"
    spec.write_text(SEED_TOML)
    assert load_grasp(spec, progress=lambda s: None).model.sizes["q"] == 8


def test_the_error_estimate_is_never_below_rounding():
    grasp = load_grasp(ROOT / "models" / "seed_power_grasp.toml", progress=lambda s: None)
    err = grasp.extraction.error
    assert all(v > 0 for v in err.values())  # U_g is exactly zero in differences, not in rounding


@pytest.mark.parametrize(("text", "expected"), [
    ("1 0", [1.0, 0.0]), ("2 5", [2.0, 5.0]), ("1,0,0", [1.0, 0.0, 0.0]), ("1, 0, -0.5", [1.0, 0.0, -0.5]),
    (" 3 ", [3.0]), ("-1e-3,2", [-1e-3, 2.0]),
])
def test_vector_options_keep_their_separators(text, expected):
    assert _vector(text) == expected


@pytest.mark.parametrize("text", ["1,,0", "1,", ",1", "", "1 x", "1;2"])
def test_vector_options_refuse_what_they_cannot_read(text):
    import argparse

    with pytest.raises(argparse.ArgumentTypeError):
        _vector(text)


def test_complex_configurations_are_refused(tmp_path, capsys):
    configs = tmp_path / "configs.npz"
    np.savez(configs, qpos=np.zeros((2, 11)) + 1j)
    out = tmp_path / "out.npz"
    assert main(["batch", str(ROOT / "models" / "seed_power_grasp.toml"), str(configs), "-o", str(out)]) == 2
    assert "qpos has dtype complex128; expected real numbers" in capsys.readouterr().err and not out.exists()


def test_validate_says_when_the_prediction_is_wrong(capsys):
    """A model with a wrong derivative term (Q_j dropped) converges with order 1: exit 1, and why."""
    import dataclasses

    from graspkit.sim.validation import validate

    grasp = load_grasp(ROOT / "models" / "seed_power_grasp_synergy.toml", progress=lambda s: None)
    wrong = dataclasses.replace(grasp, model=dataclasses.replace(grasp.model, Qj=np.zeros_like(grasp.model.Qj)))
    result = validate(wrong, mode="statics", amplitudes=(1e-2, 3e-3, 1e-3))
    bad = result.disagreements()
    assert bad and all("order 1." in line or "order 0." in line for line in bad)
    assert "verdict: the prediction disagrees" in result.report()
    good = validate(grasp, mode="statics", amplitudes=(1e-2, 3e-3, 1e-3))
    assert not good.disagreements() and "verdict: the prediction agrees" in good.report()
    single = validate(grasp, mode="statics", amplitudes=(1e-2,))
    assert "one amplitude: no order can be fitted" in single.report()


def test_errors_hidden_in_the_replays_resolution_are_not_agreement(capsys):
    """A replay 5% off at every amplitude (a first-order error) whose runs report a creep larger
    than that: no order can be fitted, so nothing "disagrees", but the replay cannot confirm the
    prediction either, and validate says so (exit 1). With a creep below the error the same
    replay converges with order 1 and disagrees."""
    import dataclasses

    from graspkit import assemble_fgm, canonical_form
    from graspkit.sim.settle import Replay, Settle
    from graspkit.sim.validation import validate

    grasp = load_grasp(ROOT / "models" / "seed_power_grasp_synergy.toml", progress=lambda s: None)
    cf = canonical_form(assemble_fgm(grasp.model))
    ref = grasp.model.actuation.reference

    class Off:
        notes, precision = [], 1e-6

        def __init__(self, creep):
            self.creep = creep

        def reference_residual(self):
            return 0.0

        def run(self, *, dw, dref, **_):
            pred = cf.response({"w": dw, ref: dref})
            outputs = {k: 1.05 * np.asarray(v) for k, v in pred.items()}
            creep = {k: self.creep * float(np.linalg.norm(v)) + 1e-300 for k, v in pred.items()}
            return Replay(outputs, Settle(True, 1.0, 10, 0.0, 0.0, 0.0, 0.0, 1e-9, 0.0), creep)

    hidden = validate(grasp, mode="springs", replay=Off(creep=0.1))
    assert not hidden.disagreements() and hidden.unconfirmed()
    assert all("within the replay's resolution" in line for line in hidden.unconfirmed())
    assert "verdict: the replay cannot confirm the prediction" in hidden.report()
    shown = validate(grasp, mode="springs", replay=Off(creep=1e-4))
    assert shown.disagreements() and "verdict: the prediction disagrees" in shown.report()
    # a variable whose first order is nearly zero against its reach is left out, and said to be
    tiny = dataclasses.replace(hidden, cases=tuple(dataclasses.replace(c, share={k: 1e-5 for k in c.share})
                                                   for c in hidden.cases))
    assert not tiny.unconfirmed() and "of its reach)" in tiny.report()
