"""graspkit batch: many configurations in parallel, one row of results each, failures recorded."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from graspkit.cli import main
from graspkit.scene.mjcf import compile_mjcf
from graspkit.scene.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "models" / "seed_power_grasp.toml"


@pytest.fixture()
def configs(tmp_path):
    m = compile_mjcf(load_spec(SPEC).mjcf)
    q = np.tile(m.key_qpos[0], (6, 1))
    q[1:5, 3:] += np.random.default_rng(1).normal(scale=1e-4, size=(4, 8))
    q[5, 3:] += 1.0  # the fingers swing away: no contact
    path = tmp_path / "configs.npz"
    np.savez(path, qpos=q)
    return path


def test_batch_rows_match_single_analyses(tmp_path, configs, capsys):
    out = tmp_path / "results.npz"
    assert main(["batch", str(SPEC), str(configs), "-o", str(out), "--workers", "2"]) == 0
    err = capsys.readouterr().err
    assert "grasps/s" in err and "6/6" in err and "(1 failed)" in err
    r = np.load(out)
    assert list(r["index"]) == [0, 1, 2, 3, 4, 5]
    assert list(r["dim_kinematic_grasp"][:5]) == [3] * 5 and list(r["solution_space_dim"][:5]) == [11] * 5
    assert "no hand/object contact" in r["error"][5] and np.isnan(r["rank"][5])
    # row 0 is the reference itself: the same compliance as analyze
    main(["analyze", str(SPEC), "--json"])
    doc = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(r["grasp_compliance"][0].reshape(3, 3), doc["grasp_compliance"], atol=1e-9)
    assert main(["batch", str(SPEC), str(configs), "-o", str(out)]) == 2  # refuses to overwrite


def test_batch_parquet_and_bad_configs(tmp_path, configs, capsys):
    import pyarrow.parquet as pq

    out = tmp_path / "results.parquet"
    assert main(["batch", str(SPEC), str(configs), "-o", str(out), "--workers", "1"]) == 0
    table = pq.read_table(out)
    assert table.num_rows == 6 and "dim_pure_squeeze" in table.column_names
    bad = tmp_path / "bad.npz"
    np.savez(bad, q=np.zeros((2, 3)))
    assert main(["batch", str(SPEC), str(bad), "-o", str(tmp_path / "x.npz")]) == 2
    assert "no array 'qpos'" in capsys.readouterr().err
    np.savez(bad, qpos=np.zeros((2, 3)))
    assert main(["batch", str(SPEC), str(bad), "-o", str(tmp_path / "y.npz")]) == 0
    assert "needs 11 finite qpos values" in str(np.load(tmp_path / "y.npz")["error"][0])


def test_bench_script_json():
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench.py"), "--json", "--repeat", "2", "--batch", "4"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    cases = json.loads(proc.stdout)["cases"]
    assert {"seed_power_grasp_synergy", "tripod_hand"} <= set(cases)
    import importlib.util

    if importlib.util.find_spec("gymnasium_robotics") is not None:
        assert any("shadow" in name for name in cases)
    for case in cases.values():
        assert case["floor_s"] > 0 and case["graspkit_s"] > 0 and case["ratio"] == case["graspkit_s"] / case["floor_s"]
        assert case["grasps_per_s"] > 0
