"""Every number of the paper's Sec. 7, through MJCF -> MuJoCo -> extraction -> analysis."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from planar import REFERENCE, load_reference

from graspkit.cli import main
from graspkit.reference import compare_seed

ROOT = Path(__file__).resolve().parents[1]
CHECKS = compare_seed(ROOT / "models", REFERENCE)


@pytest.mark.parametrize("check", CHECKS, ids=[c.what for c in CHECKS])
def test_paper_number(check):
    assert check.ok, f"{check.what}: paper {check.paper}, graspkit {check.graspkit}"


def test_every_printed_number_is_checked():
    ref = load_reference()
    n_kgd = len(ref["cases"]["fully_actuated"]["expected"]["kinematic_grasp_displacements"])
    assert len(CHECKS) == 5 + 3 * n_kgd + 5


def test_reproduce_script_prints_side_by_side():
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "reproduce_seed.py"), "--reference", str(REFERENCE)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert f"{len(CHECKS)} of {len(CHECKS)} numbers reproduced" in proc.stdout


def test_analyze_spec_json(capsys):
    code = main(["analyze", str(ROOT / "models" / "seed_power_grasp_synergy.toml"), "--json", "--matrices"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0
    assert doc["fgm"]["rows"] == 29 and doc["subspaces"]["pure_squeeze"]["dim"] == 1
    assert doc["joints"] == load_reference()["hand"]["joint_order"]
    assert [c["model"] for c in doc["contacts"]] == ["planar_hard_finger"] * 4
    assert set(doc["contacts"][0]) >= {"hand_body", "object_body", "point", "normal", "model", "preload"}
    # the spec's [inputs] give the response of eq. (32)
    np.testing.assert_allclose(doc["response"]["fc"], load_reference()["cases"]["one_synergy"]["expected"]["dfc"], atol=5e-5)
    assert set(doc["matrices"]) >= {"G", "J", "Qj", "Uj", "Ug", "Kc", "Kq", "Ks"}


def test_extract_then_analyze_the_matrix_file(tmp_path, capsys):
    out = tmp_path / "seed.npz"
    spec = str(ROOT / "models" / "seed_power_grasp.toml")
    assert main(["extract", spec, "-o", str(out)]) == 0
    assert main(["extract", spec, "-o", str(out)]) == 2  # refuses to overwrite
    assert "refusing to overwrite" in capsys.readouterr().err
    assert main(["extract", spec, "-o", str(out), "--force"]) == 0
    capsys.readouterr()
    main(["analyze", str(out), "--json"])
    from_file = json.loads(capsys.readouterr().out)
    main(["analyze", spec, "--json"])
    from_spec = json.loads(capsys.readouterr().out)
    assert from_file["subspaces"]["kinematic_grasp"]["dim"] == 3
    np.testing.assert_allclose(from_file["grasp_compliance"], from_spec["grasp_compliance"], atol=1e-12)
