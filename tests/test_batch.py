"""graspkit batch: many grasps, one row of results each, failures recorded, nothing lost."""

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from graspkit.batch import run_batch
from graspkit.batch.engines import WorkerLost
from graspkit.batch.run import BatchReport, _Rows, _schedule
from graspkit.cli import main
from graspkit.scene.grasp import load_grasp
from graspkit.scene.mjcf import compile_mjcf
from graspkit.scene.spec import load_spec
from graspkit.scene.template import SceneTemplate

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
SPEC = MODELS / "seed_power_grasp.toml"


def seed_rows(n, seed=1, scale=1e-4):
    m = compile_mjcf(load_spec(SPEC).mjcf)
    q = np.tile(m.key_qpos[0], (n, 1))
    q[1:, 3:] += np.random.default_rng(seed).normal(scale=scale, size=(n - 1, 8))
    return q


@pytest.fixture()
def configs(tmp_path):
    q = seed_rows(6)
    q[5, 3:] += 1.0  # the fingers swing away: no contact
    path = tmp_path / "configs.npz"
    np.savez(path, qpos=q)
    return path


def test_batch_rows_match_single_analyses(tmp_path, configs, capsys):
    out = tmp_path / "results.npz"
    assert main(["batch", str(SPEC), str(configs), "-o", str(out), "--workers", "2"]) == 0
    err = capsys.readouterr().err
    assert "grasps/s" in err and "6/6 rows" in err and "(1 failed)" in err and "ETA" in err
    r = np.load(out)
    assert list(r["config"]) == [0, 1, 2, 3, 4, 5] and set(r["spec"]) == {"seed_power_grasp.toml"}
    assert list(r["dim_kinematic_grasp"][:5]) == [3] * 5 and list(r["solution_space_dim"][:5]) == [11] * 5
    assert "no hand/object contact" in r["error"][5] and np.isnan(r["rank"][5])
    # row 0 is the reference itself: the same compliance as analyze
    main(["analyze", str(SPEC), "--json"])
    doc = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(r["grasp_compliance"][0].reshape(3, 3), doc["grasp_compliance"], atol=1e-9)
    assert main(["batch", str(SPEC), str(configs), "-o", str(out)]) == 2  # refuses to overwrite
    assert "--resume continues it, --force starts over" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["seed_power_grasp", "tripod_hand"])
def test_a_template_moves_the_object_exactly_as_a_fresh_compile_places_it(name):
    """The batch's compiled-once analysis model against one compiled per configuration."""
    spec = load_spec(MODELS / f"{name}.toml")
    ref = load_grasp(spec)
    m = ref.scene.source_model
    template = SceneTemplate.build(spec, m)
    assert template.in_place
    rng = np.random.default_rng(0)
    for _ in range(2):
        q = ref.reference_qpos.copy()
        for j in range(m.njnt):
            a = m.jnt_qposadr[j]
            if m.jnt_type[j] in (2, 3):
                q[a] += rng.normal(scale=2e-4)
            elif m.jnt_type[j] == 0:  # the object's free joint: moved and turned
                q[a : a + 3] += rng.normal(scale=1e-4, size=3)
                axis = rng.normal(size=3)
                turn = np.r_[np.cos(0.01), np.sin(0.01) * axis / np.linalg.norm(axis)]
                w0, v0 = q[a + 3], q[a + 4 : a + 7]
                w1, v1 = turn[0], turn[1:]
                q[a + 3 : a + 7] = np.r_[w0 * w1 - v0 @ v1, w0 * v1 + w1 * v0 + np.cross(v0, v1)]
        fresh = load_grasp(spec, qpos=q, model=m)
        moved = load_grasp(spec, qpos=q, template=template)
        for key in ("G", "J", "Qj", "Uj", "Ug"):
            a, b = getattr(fresh.model, key), getattr(moved.model, key)
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(a))), err_msg=key)
        np.testing.assert_allclose(moved.model.Kc, fresh.model.Kc, rtol=1e-12)
    assert template.compiles == 1


def _dataset(tmp_path):
    """A folder of three specs: one with a CSV by joint name, one with object poses in Parquet,
    one with no configurations (its reference alone)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    tmp_path.mkdir()
    for name in ("seed_power_grasp", "tripod_hand"):
        shutil.copy(MODELS / f"{name}.toml", tmp_path)
        shutil.copy(MODELS / f"{name}.xml", tmp_path)
    shutil.copy(MODELS / "seed_power_grasp_synergy.toml", tmp_path)
    ref = compile_mjcf(load_spec(SPEC).mjcf).key_qpos[0]
    (tmp_path / "seed_power_grasp.csv").write_text(
        "f1j1,f2j3\n" + f"{float(ref[3])!r},{float(ref[9])!r}\n" + f"{float(ref[3]) + 1e-4!r},{float(ref[9]) - 1e-4!r}\n")
    tripod = load_grasp(MODELS / "tripod_hand.toml")
    pose = tripod.reference_qpos[:7]  # the ball's free joint comes first
    rows = {c: [float(pose[k]), float(pose[k]) + (1e-5 if k == 2 else 0.0)]
            for k, c in enumerate(("object.x", "object.y", "object.z", "object.qw", "object.qx", "object.qy", "object.qz"))}
    pq.write_table(pa.table(rows), tmp_path / "tripod_hand.parquet")
    return tmp_path, tripod


def test_a_folder_of_specs_with_csv_parquet_and_reference_rows(tmp_path, capsys):
    import pyarrow.parquet as pq

    folder, tripod = _dataset(tmp_path / "data")
    out = tmp_path / "r.parquet"
    assert main(["batch", str(folder), "-o", str(out), "--workers", "2", "--quality"]) == 0
    rows = {(r["spec"], r["config"]): r for r in pq.read_table(out).to_pylist()}
    assert sorted(rows) == [("seed_power_grasp.toml", 0), ("seed_power_grasp.toml", 1),
                            ("seed_power_grasp_synergy.toml", 0), ("tripod_hand.toml", 0), ("tripod_hand.toml", 1)]
    assert all(r["error"] == "" for r in rows.values())
    # the CSV's first row is the keyframe: the same grasp as the reference analysis
    main(["analyze", str(SPEC), "--json"])
    doc = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(rows[("seed_power_grasp.toml", 0)]["grasp_compliance"],
                               np.ravel(doc["grasp_compliance"]), atol=1e-9)
    # the tripod's first pose is its settled reference, at rest (the settled state still moves at
    # ~velocity_tolerance, which changes MuJoCo's contact forces, the preload, by ~1e-4)
    from graspkit.analysis import analyze

    C = np.ravel(analyze(tripod.model).canonical.grasp_compliance)
    np.testing.assert_allclose(rows[("tripod_hand.toml", 0)]["grasp_compliance"], C, rtol=0, atol=1e-3 * np.abs(C).max())
    assert rows[("tripod_hand.toml", 1)]["contacts"] == rows[("tripod_hand.toml", 0)]["contacts"]
    assert isinstance(rows[("seed_power_grasp.toml", 0)]["class_graspable"], bool)
    assert rows[("seed_power_grasp_synergy.toml", 0)]["quality_min_singular_value_G"] > 0


@pytest.mark.parametrize("args, needle", [
    (["--workers", "0"], "--workers must be at least 1"),
    (["-o", "{tmp}/r.csv"], "results are written as .parquet or .npz"),
    (["-o", "{tmp}/missing/r.parquet"], "does not exist"),
    (["--engine", "dask"], "--engine 'dask' is unknown; expected one of local, ray"),
    (["--address", "127.0.0.1:6379"], "--address is for --engine ray"),
    (["--chunk", "0"], "--chunk must be at least 1"),
    (["--resume", "--force"], "contradict"),
])
def test_bad_options_stop_before_any_work(tmp_path, configs, capsys, args, needle):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    out = [] if "-o" in args else ["-o", str(tmp_path / "r.parquet")]
    assert main(["batch", str(SPEC), str(configs), *out, *args]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "r.parquet").exists()


@pytest.mark.parametrize("header, rows, needle", [
    ("f1j1,wrist", "0.1,0.2", "column(s) wrist name no hinge or slide joint"),
    ("f1j1", "abc", "expected numbers"),
    ("object.x,object.y,object.z,object.qw,object.qx,object.qy,object.qz", "0,0,0,1,0,0,0", "needs the object 'object' on a free joint"),
])
def test_bad_configurations_are_refused_by_name(tmp_path, capsys, header, rows, needle):
    csv = tmp_path / "c.csv"
    csv.write_text(f"{header}\n{rows}\n")
    assert main(["batch", str(SPEC), str(csv), "-o", str(tmp_path / "r.npz")]) == 2
    assert needle in capsys.readouterr().err and not (tmp_path / "r.npz").exists()


def test_a_batch_whose_every_row_failed_exits_nonzero(tmp_path, capsys):
    q = seed_rows(2)
    q[:, 3:] += 1.0
    np.savez(tmp_path / "c.npz", qpos=q)
    assert main(["batch", str(SPEC), str(tmp_path / "c.npz"), "-o", str(tmp_path / "r.npz"), "--workers", "1"]) == 1
    assert "every row failed" in capsys.readouterr().err and (tmp_path / "r.npz").exists()


class FakeEngine:
    """An engine whose workers die whenever a chunk holding config ``killer`` is in flight."""

    name, workers, slots = "fake", 2, 4

    def __init__(self, killer):
        self.killer, self.flight = killer, {}

    def submit(self, chunk):
        h = object()
        self.flight[h] = chunk
        return h

    def wait(self, handles, timeout):
        return list(handles)

    def result(self, h):
        chunk = self.flight.pop(h)
        doomed = any(self.killer in c.configs for c in [chunk, *self.flight.values()])
        if doomed:
            raise WorkerLost("a worker process died")
        return [{"spec": chunk.key, "config": i, "error": "", "seconds": 1e-3, "worker": "w"} for i in chunk.configs]


def test_a_row_that_kills_its_worker_is_isolated_and_the_others_are_kept():
    from graspkit.batch.dataset import Entry, SpecRows

    specs = [SpecRows(Entry("s", Path("s.toml"), None), np.zeros((40, 2)))]
    rows, report = [], BatchReport("fake", 2, 40)
    _schedule(FakeEngine(killer=13), _Rows(specs, set()), rows.extend, report, 5, None, time.perf_counter())
    assert sorted(r["config"] for r in rows) == list(range(40))  # every row exactly once
    failed = [r for r in rows if r["error"]]
    assert [r["config"] for r in failed] == [13] and "killed its worker when run alone" in failed[0]["error"]
    assert report.lost >= 2


KILLER = '''
import os, signal
from pathlib import Path
import numpy as np
S0 = np.array([[-0.65], [0.0], [-0.32], [-0.40], [0.65], [0.0], [0.32], [0.40]])
def S(dsigma):
    count = Path(__file__).with_suffix(".count")
    with open(count, "a") as f:
        f.write("x")
    if count.stat().st_size >= {after}:
        try:
            os.close(os.open(Path(__file__).with_suffix(".killed"), os.O_CREAT | os.O_EXCL))
            os.kill(os.getpid(), signal.SIGKILL)  # once: this worker dies in the middle of a chunk
        except FileExistsError:
            pass
    return S0
'''


def killer_spec(folder: Path, after: int = 40) -> Path:
    """The synergy seed grasp with a synergy function that kills its worker once, mid-run."""
    folder.mkdir(parents=True, exist_ok=True)
    text = (MODELS / "seed_curved_synergy.toml").read_text()
    text = text.replace('mjcf = "seed_power_grasp.xml"', f'mjcf = "{MODELS / "seed_power_grasp.xml"}"')
    assert 'function = "seed_curved_synergy.py:S"' in text
    text = text.replace('function = "seed_curved_synergy.py:S"', 'function = "killer.py:S"')
    (folder / "killer.py").write_text(KILLER.format(after=after))
    (folder / "killer.toml").write_text(text)
    return folder / "killer.toml"


def test_a_killed_worker_loses_no_row(tmp_path):
    spec = killer_spec(tmp_path / "k")
    np.savez(tmp_path / "c.npz", qpos=seed_rows(60))
    report = run_batch(spec, tmp_path / "c.npz", output=tmp_path / "r.npz", workers=2, chunk=4)
    r = np.load(tmp_path / "r.npz")
    assert (tmp_path / "k" / "killer.killed").exists() and report.lost >= 1
    assert sorted(r["config"]) == list(range(60)) and not any(r["error"])


def _interrupt_and_resume(tmp_path, extra=()):
    """Start a CLI batch, Ctrl-C it once rows are done, then resume it; returns the rows."""
    import pyarrow.parquet as pq

    np.savez(tmp_path / "c.npz", qpos=seed_rows(400))
    out = tmp_path / "r.parquet"
    cmd = [sys.executable, "-m", "graspkit", "batch", str(SPEC), str(tmp_path / "c.npz"), "-o", str(out), "--chunk", "2",
           *extra]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    for line in proc.stderr:
        if " rows (" in line and not line.split("]")[1].strip().startswith("0/"):
            break
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, err
    assert "interrupted: wrote" in err and "--resume continues" in err and "Traceback" not in err
    first = pq.read_table(out).to_pylist()
    assert 0 < len(first) < 400
    done = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"({len(first)} from the earlier run kept)" in done.stderr
    rows = pq.read_table(out).to_pylist()
    assert sorted(r["config"] for r in rows) == list(range(400))  # every row exactly once
    return first, rows


def test_ctrl_c_keeps_the_finished_rows_and_resume_completes_them(tmp_path):
    first, rows = _interrupt_and_resume(tmp_path, ["--workers", "2"])
    assert not any(r["error"] for r in rows)


def test_bench_script_json():
    # contacts and mujoco mode's figures come from replays test_contacts_mode and test_mujoco_mode
    # run (minutes): not here
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench.py"), "--json", "--repeat", "2", "--batch", "4",
                           "--no-contacts", "--no-mujoco"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    cases = doc["cases"]
    assert {"seed_power_grasp_synergy", "tripod_hand"} <= set(cases)
    import importlib.util

    if importlib.util.find_spec("gymnasium_robotics") is not None:
        assert any("shadow" in name for name in cases)
    for case in cases.values():
        assert case["floor_s"] > 0 and case["graspkit_s"] > 0 and case["ratio"] == case["graspkit_s"] / case["floor_s"]
        assert set(case["stages_s"]) == {"extraction", "model_and_fgm", "canonical", "decompose"}
        assert sum(case["stages_s"].values()) <= case["graspkit_s"] * (1 + 1e-9)  # minima of the same runs
        assert case["grasps_per_s_per_core"] > 0 and case["differences_s"] > 0
        assert case["replay_statics_s"] > 0 and case["replay_springs_s"] > 0 and case["replay_springs_steps"] > 0
    assert doc["cli"]["start_s"] > 0 and doc["cli"]["import_floor_s"] > 0
    sweep = doc["sweep"]
    assert [r["q"] for r in sweep["rows"]] == [10, 20, 50, 100, 200]
    assert set(sweep["growth_exponents"]) == {"extraction", "model_and_fgm", "canonical", "decompose", "graspkit", "lu"}
    assert doc["threads"] and "contacts" not in doc
