"""graspkit's model of the hand against MuJoCo's forces (graspkit.scene.hand_check), as analyze and
validate report it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from graspkit.cli import main
from graspkit.scene.grasp import load_grasp
from graspkit.sim.validation import validate

MODELS = Path(__file__).resolve().parents[1] / "models"
QUIET = {"progress": lambda s: None}


def spec_with(tmp_path, name, edit) -> Path:
    text = (MODELS / name).read_text()
    text = text.replace('mjcf = "', f'mjcf = "{MODELS}/', 1)
    path = tmp_path / name
    path.write_text(edit(text))
    return path


def test_the_seed_hand_is_the_hand_mujoco_simulates(capsys):
    assert main(["analyze", str(MODELS / "seed_power_grasp_synergy.toml"), "--json"]) == 0
    captured = capsys.readouterr()
    check = json.loads(captured.out)["hand_check"]
    assert check["agrees"] and check["max_relative_difference"] < 1e-8 and "warning" not in captured.err
    assert check["compared_level"] == "joint" and check["balance"] < 1e-12  # its springs push with the preload


def test_a_spring_twice_mujocos_is_half_its_compliance(tmp_path):
    """K_q = 20 in the spec against the MJCF's joint stiffness 10: the model's joints are twice as
    stiff along every direction, max |lambda - 1| = |10/20 - 1| = 0.5."""
    grasp = load_grasp(spec_with(tmp_path, "seed_compliant_joints.toml",
                                 lambda t: t.replace("[stiffness]", "[stiffness]\nkq = 20.0", 1)), **QUIET)
    check = grasp.hand_check()
    assert check.joints == pytest.approx(0.5, abs=1e-9)
    assert check.grasp > 0.05 and not check.agrees
    assert any(line.startswith("WARNING: graspkit's model of the hand is not the hand MuJoCo simulates")
               for line in check.lines())


def test_analyze_and_validate_say_when_the_model_is_not_mujocos_hand(capsys):
    path = str(MODELS / "seed_coupled_joints.toml")  # rigid couplings where MuJoCo's equalities are soft
    assert main(["analyze", path]) == 0
    captured = capsys.readouterr()
    assert "graspkit: warning:" in captured.err and "not the hand MuJoCo simulates" in captured.err
    assert "hand model vs MuJoCo's forces: max relative difference" in captured.out
    grasp = load_grasp(path, **QUIET)
    result = validate(grasp, mode="statics", amplitudes=(1e-2, 1e-3))
    verdict = result.report().splitlines()[-1]
    assert verdict.startswith("verdict: the prediction agrees") and "cannot speak for MuJoCo's hand" in verdict
    assert result.to_dict()["hand_check"]["agrees"] is False
