"""graspkit batch --engine ray on a real local Ray cluster (2 CPUs on 127.0.0.1), joined with --address."""

import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ray", reason="the Ray engine needs the cluster extra (pip install 'graspkit[cluster]')")

import pyarrow.parquet as pq  # noqa: E402
from test_batch import MODELS, _interrupt_and_resume, killer_spec, seed_rows  # noqa: E402

RESULT_COLUMNS = ("contacts", "fgm_rows", "fgm_cols", "rank", "condition_number", "solution_space_dim",
                  "dim_internal", "dim_pure_squeeze", "dim_kinematic_grasp", "grasp_compliance", "error")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    ray = shutil.which("ray", path=os.path.dirname(sys.executable)) or shutil.which("ray")
    port = _free_port()
    tmp = tmp_path_factory.mktemp("ray")
    cmd = [ray, "start", "--head", "--node-ip-address", "127.0.0.1", "--port", str(port), "--num-cpus", "2",
           "--include-dashboard", "false", "--disable-usage-stats", "--temp-dir", str(tmp)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    try:
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([ray, "stop", "--force"], capture_output=True, timeout=120)


def _three_specs(folder: Path) -> Path:
    """3 specs x 100 configurations: the seed grasp fully actuated, with the synergy, with compliant joints."""
    folder.mkdir()
    for k, name in enumerate(("seed_power_grasp", "seed_power_grasp_synergy", "seed_compliant_joints")):
        text = (MODELS / f"{name}.toml").read_text().replace('mjcf = "seed_power_grasp.xml"',
                                                              f'mjcf = "{MODELS / "seed_power_grasp.xml"}"')
        (folder / f"{name}.toml").write_text(text)
        np.savez(folder / f"{name}.npz", qpos=seed_rows(100, seed=k))
    return folder


def _rows(path: Path) -> dict:
    return {(r["spec"], r["config"]): r for r in pq.read_table(path).to_pylist()}


def test_ray_gives_the_local_engines_rows(tmp_path, cluster):
    folder = _three_specs(tmp_path / "data")
    local, remote = tmp_path / "local.parquet", tmp_path / "ray.parquet"
    base = [sys.executable, "-m", "graspkit", "batch", str(folder)]
    p1 = subprocess.run(base + ["-o", str(local)], capture_output=True, text=True, timeout=600)
    p2 = subprocess.run(base + ["-o", str(remote), "--engine", "ray", "--address", cluster], capture_output=True,
                        text=True, timeout=600)
    assert p1.returncode == 0 and p2.returncode == 0, p1.stderr + p2.stderr
    assert "ray engine, 2 worker(s)" in p2.stderr and "round trip" in p2.stderr and "300 rows (0 failed)" in p2.stderr
    a, b = _rows(local), _rows(remote)
    assert len(a) == len(b) == 300 and a.keys() == b.keys()
    for key in a:
        for col in RESULT_COLUMNS:
            assert a[key][col] == b[key][col], (key, col)  # the same computation, bit for bit


def test_a_killed_actor_loses_no_row(tmp_path, cluster):
    from graspkit.batch import run_batch

    spec = killer_spec(tmp_path / "k")
    np.savez(tmp_path / "c.npz", qpos=seed_rows(60))
    report = run_batch(spec, tmp_path / "c.npz", output=tmp_path / "r.parquet", engine="ray", address=cluster, chunk=4)
    rows = pq.read_table(tmp_path / "r.parquet").to_pylist()
    assert (tmp_path / "k" / "killer.killed").exists() and report.lost >= 1
    assert sorted(r["config"] for r in rows) == list(range(60)) and not any(r["error"] for r in rows)


def test_ray_resumes_an_interrupted_run_with_every_row_once(tmp_path, cluster):
    first, rows = _interrupt_and_resume(tmp_path, ["--engine", "ray", "--address", cluster])
    assert not any(r["error"] for r in rows)
