"""The second hostile corpus (steer, optimize, quality, batch configurations and --resume, signals,
view): each case is one clear line (exit 2) naming the input, or works and says what it could not
do; a resumed output never mixes runs; a killed driver takes its workers along. A table per kind."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_hostile import one_line

from graspkit.cli import main

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
SEED = MODELS / "seed_power_grasp.toml"
TRIPOD = MODELS / "tripod_hand.toml"

CLI_CASES = [
    (["steer", SEED, "--target-u", "nan,0,0"], "the object motion target [nan, 0.0, 0.0]: expected finite numbers"),
    (["steer", SEED, "--target-u", "1e300,0,0"], "expected finite numbers of at most 1000 (m, rad)"),
    (["steer", SEED, "--target-w", "1e300,0,0"], "the load dw [1e+300, 0.0, 0.0]: expected finite numbers of at most"),
    (["steer", SEED, "--target-fc", "nan,0,0,0,0,0,0,0"], "the force pattern [nan"),
    (["steer", TRIPOD, "--load", "1e300"], "the load factor is 1e+300"),
    (["steer", SEED, "--target-u", "0,0,0.1", "--png", "{tmp}/missing/x.png"], "the folder {tmp}/missing does not exist"),
    (["report", SEED, "-o", "{tmp}/missing/r.html"], "the folder {tmp}/missing does not exist"),
    (["optimize", SEED, "--dw", "nan,0,0"], "--dw nan,0,0: expected finite numbers"),
    (["batch", SEED, "-o", "{tmp}/r.parquet", "--workers", "100000"], "--workers 100000: expected a whole number from 1 to"),
    (["batch", SEED, "-o", "{tmp}/r.parquet", "--row-budget", "inf"], "--row-budget inf: expected positive seconds"),
    (["view", "{tmp}/fake.rrd", "--web"], "not a Rerun recording"),
]


@pytest.mark.parametrize("argv, words", CLI_CASES, ids=lambda v: " ".join(map(str, v))[:48] if isinstance(v, list) else "")
def test_bad_command_lines_are_one_line_before_any_work(tmp_path, capsys, argv, words):
    (tmp_path / "fake.rrd").write_text("not a recording\n")
    argv = [str(a).replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    # the one line, and before it at most the reference's settling (the load factor needs w0):
    # no path steered, report drawn or batch started first
    lines = [line for line in err.strip().splitlines() if not line.startswith(("graspkit: settling", "graspkit: settled"))]
    assert len(lines) == 1 and lines[0].startswith("graspkit: error:") and "Traceback" not in err, err
    assert words.replace("{tmp}", str(tmp_path)) in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fake.rrd"]  # nothing written


def _matrix(path: Path, **arrays) -> Path:
    np.savez(path, **arrays)
    return path


def _kinematics(rng, c=9):
    return rng.normal(size=(6, c)), rng.normal(size=(c, 5))


QUALITY_CASES = {
    "G with NaN": (lambda G, J: {"G": np.where(np.arange(G.size).reshape(G.shape) == 0, np.nan, G), "J": J,
                                 "contact_sizes": [3, 3, 3]}, "array G has non-finite entries"),
    "S with the wrong row count": (lambda G, J: {"G": G, "J": J, "S": np.ones((4, 2)), "contact_sizes": [3, 3, 3]},
                                   "S (4, 2) must have one row per hand joint: J has 5 columns"),
    "NaN contact sizes": (lambda G, J: {"G": G, "J": J, "contact_sizes": [3.0, np.nan, 3.0]},
                          "contact_sizes [3.0, nan, 3.0] must be whole numbers"),
    "contact sizes short of G": (lambda G, J: {"G": G, "J": J, "contact_sizes": [3, 3]}, "summing to G's 9 columns"),
    "no contact sizes": (lambda G, J: {"G": G, "J": J}, "no array contact_sizes"),
}


@pytest.mark.parametrize("case", sorted(QUALITY_CASES))
def test_bad_quality_inputs_are_one_line(tmp_path, capsys, case):
    make, words = QUALITY_CASES[case]
    G, J = _kinematics(np.random.default_rng(0))
    path = _matrix(tmp_path / "m.npz", **make(G, J))
    assert words in one_line(capsys, ["quality", path, "--mu", "0.5"])


def test_quality_of_a_grasp_whose_G_lacks_row_rank_is_no_closure(tmp_path, capsys):
    G, J = _kinematics(np.random.default_rng(0))
    G[5] = 0.0  # no contact resists the object's last motion
    path = _matrix(tmp_path / "m.npz", G=G, J=J, contact_sizes=[3, 3, 3])
    assert main(["quality", str(path), "--mu", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "epsilon 0, volume 0, force closure no" in out and "G is not of full row rank (5 of 6)" in out
    assert "no array 'normals' in the file" in out  # the cones' frames are a guess: said


def _seed_qpos(n: int) -> np.ndarray:
    from graspkit.scene.mjcf import compile_mjcf
    from graspkit.scene.spec import load_spec

    m = compile_mjcf(load_spec(SEED).mjcf)
    q = np.tile(m.key_qpos[0], (n, 1))
    q[1:, 3:] += np.random.default_rng(1).normal(scale=1e-4, size=(n - 1, 8))
    return q


def _configs(tmp_path, name: str, make) -> Path:
    from graspkit.scene.grasp import load_grasp

    joints = load_grasp(SEED, progress=lambda s: None).joints
    path = tmp_path / name
    make(path, joints)
    return path


def _bool_parquet(path, joints):
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({joints[0]: pa.array([True, False])}), path)


CONFIG_CASES = {
    "bool.parquet": (_bool_parquet, "column 'f1j1' holds bool; expected numbers"),
    "twice.csv": (lambda p, j: p.write_text(f"{j[0]},{j[0]}\n0.1,0.2\n"), "f1j1 appear more than once in the header"),
    "bool.npz": (lambda p, j: np.savez(p, qpos=np.ones((2, 3), bool)), "array 'qpos' holds booleans"),
    "truncated.npz": (lambda p, j: p.write_bytes(b"PK\x03\x04" + b"\0" * 20), "not a readable .npz archive"),
}


@pytest.mark.parametrize("name", sorted(CONFIG_CASES))
def test_bad_configuration_files_are_one_line(tmp_path, capsys, name):
    make, words = CONFIG_CASES[name]
    path = _configs(tmp_path, name, make)
    assert words in one_line(capsys, ["batch", SEED, path, "-o", tmp_path / "r.parquet"])


def _first_run(tmp_path, suffix: str) -> tuple[Path, Path]:
    configs = tmp_path / "c.npz"
    np.savez(configs, qpos=_seed_qpos(3))
    out = tmp_path / f"r{suffix}"
    assert main(["batch", str(SEED), str(configs), "-o", str(out), "--workers", "1"]) == 0
    return configs, out


def _other_spec_same_name(tmp_path, configs, out):
    other = tmp_path / "other"
    other.mkdir()
    text = SEED.read_text().replace('mjcf = "', f'mjcf = "{MODELS}/', 1).replace("kc = 10.0", "kc = 20.0")
    (other / SEED.name).write_text(text)
    return [str(other / SEED.name), str(configs)]


def _other_configs(tmp_path, configs, out):
    np.savez(configs, qpos=_seed_qpos(4)[1:])
    return [str(SEED), str(configs)]


def _no_fingerprint(tmp_path, configs, out):
    if out.suffix == ".npz":
        with np.load(out) as data:
            cols = {k: data[k] for k in data.files if not k.startswith("graspkit_")}
        np.savez(out, **cols)
    else:
        import pyarrow.parquet as pq

        table = pq.read_table(out)
        pq.write_table(table.replace_schema_metadata(None), out)
    return [str(SEED), str(configs)]


def _string_config(tmp_path, configs, out):
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(out)
    i = table.column_names.index("config")
    pq.write_table(table.set_column(i, "config", pa.array([str(x) for x in table.column("config").to_pylist()])), out)
    return [str(SEED), str(configs)]


def _truncated(tmp_path, configs, out):
    out.write_bytes(out.read_bytes()[:100])
    return [str(SEED), str(configs)]


RESUME_CASES = [
    ("another spec of the same name", ".parquet", _other_spec_same_name, "changed since: seed_power_grasp.toml"),
    ("other configurations", ".npz", _other_configs, "changed since: seed_power_grasp.toml"),
    ("a file without fingerprint", ".npz", _no_fingerprint, "carries no graspkit fingerprint"),
    ("a Parquet file without fingerprint", ".parquet", _no_fingerprint, "carries no graspkit fingerprint"),
    ("a string config column", ".parquet", _string_config, "its columns differ from this run's"),
    ("a truncated .npz", ".npz", _truncated, "not a readable .npz archive"),
]


@pytest.mark.parametrize("case, suffix, edit, words", RESUME_CASES, ids=[c[0] for c in RESUME_CASES])
def test_a_resumed_output_must_be_this_runs(tmp_path, capsys, case, suffix, edit, words):
    configs, out = _first_run(tmp_path, suffix)
    capsys.readouterr()
    before = out.read_bytes()
    argv = ["batch", *edit(tmp_path, configs, out), "-o", str(out), "--resume"]
    edited = out.read_bytes()
    assert words in one_line(capsys, argv)
    assert out.read_bytes() == edited and (edited == before or case != "other configurations")  # left as it was


def test_resuming_this_runs_output_keeps_its_rows(tmp_path, capsys):
    configs, out = _first_run(tmp_path, ".parquet")
    capsys.readouterr()
    assert main(["batch", str(SEED), str(configs), "-o", str(out), "--resume"]) == 0
    assert "3 from the earlier run kept" in capsys.readouterr().err


def test_one_amplitude_above_the_threshold_does_not_agree(capsys):
    assert main(["validate", str(SEED), "--amplitudes", "0.3"]) == 1
    out = capsys.readouterr().out
    assert "verdict: one amplitude cannot confirm the prediction" in out and "agrees" not in out.splitlines()[-1]


def _wait_for(what: str, ready, seconds: float = 60.0):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if (got := ready()):
            return got
        time.sleep(0.1)
    pytest.fail(f"{what} did not happen within {seconds:g} s")


def _end(proc) -> None:
    """Teardown: the process and whatever is left under it end, whatever the test found."""
    if proc.poll() is None:
        proc.kill()
    for p in _alive(_descendants(proc.pid)):
        os.kill(p, signal.SIGKILL)


def _kill_and_watch(driver, tree) -> None:
    """SIGKILL the driver; every process of ``tree`` must end within 10 s."""
    os.kill(driver.pid, signal.SIGKILL)
    driver.wait(timeout=10)
    for _ in range(100):
        if not _alive(tree):
            break
        time.sleep(0.1)
    assert not _alive(tree), f"processes {_alive(tree)} outlived their killed driver"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_killed_batch_driver_takes_its_workers_along_and_resume_keeps_its_rows(tmp_path, capsys):
    """SIGKILL a batch once its journal holds rows: its pool workers end with it, its rows are in
    its journal, a new run without --resume or --force is refused naming them, and --resume keeps
    them: every row once, the killed run's rows unchanged."""
    from graspkit.batch.journal import journals, read_journal

    configs, out = tmp_path / "c.npz", tmp_path / "r.parquet"
    np.savez(configs, qpos=_seed_qpos(4000))
    cmd = [sys.executable, "-m", "graspkit", "batch", str(SEED), str(configs), "-o", str(out), "--workers", "2"]
    driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    try:
        workers = _wait_for("two pool workers", lambda: len(_descendants(driver.pid)) >= 2 and _descendants(driver.pid))
        journal = _wait_for("a journal with rows", lambda: (j := journals(out)[1]) and read_journal(j[0][0])[0] and j[0][0])
        _kill_and_watch(driver, workers)
    finally:
        _end(driver)
    assert not out.exists() and journals(out) == ([journal], [])  # a killed run's journal, no process holds it
    rows = {(r["spec"], r["config"]): r for r in read_journal(journal)[0]}
    assert 0 < len(rows) < 4000
    line = one_line(capsys, ["batch", SEED, configs, "-o", out])
    assert f"a run that was killed left {len(rows)} finished rows" in line and "--resume continues" in line, line
    assert main(["batch", str(SEED), str(configs), "-o", str(out), "--resume"]) == 0
    assert f"({len(rows)} from the earlier run kept)" in capsys.readouterr().err
    import pyarrow.parquet as pq

    table = pq.read_table(out).to_pylist()
    assert sorted(r["config"] for r in table) == list(range(4000))  # every row once
    assert all(rows[(r["spec"], r["config"])] == r for r in table if (r["spec"], r["config"]) in rows)
    assert journals(out) == ([], []) and sorted(p.name for p in tmp_path.iterdir()) == ["c.npz", "r.parquet"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_killed_batch_driver_takes_its_own_ray_cluster_along(tmp_path):
    """Ray's raylet and GCS die with a SIGKILLed driver, its agents do not: graspkit's reaper ends them."""
    pytest.importorskip("ray")
    configs = tmp_path / "c.npz"
    np.savez(configs, qpos=_seed_qpos(20000))
    cmd = [sys.executable, "-m", "graspkit", "batch", str(SEED), str(configs), "-o", str(tmp_path / "r.parquet"),
           "--engine", "ray", "--workers", "1"]
    driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)

    def analyzing():
        tree = _descendants(driver.pid)
        names = [Path(f"/proc/{p}/cmdline").read_bytes() if os.path.exists(f"/proc/{p}") else b"" for p in tree]
        return tree if any(b"ray::Analyzer" in n for n in names) and any(b"Agent" in n for n in names) else None

    try:
        tree = _wait_for("Ray's actors and agents", analyzing, seconds=120)
        time.sleep(0.5)  # the reaper looks every 0.2 s
        _kill_and_watch(driver, tree)
    finally:
        _end(driver)


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _descendants(pid: int) -> list[int]:
    out = [int(p) for p in subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()]
    return out + [d for c in out for d in _descendants(c)]


def _alive(pids) -> list[int]:
    return [p for p in pids if os.path.exists(f"/proc/{p}") and Path(f"/proc/{p}/stat").read_text().split()[2] != "Z"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_killed_view_takes_its_viewer_along(tmp_path):
    """Once the web viewer answers on its port, SIGKILL graspkit view: every process under it ends."""
    import socket

    pytest.importorskip("rerun")
    rrd = tmp_path / "v.rrd"
    assert main(["validate", str(SEED), "--amplitudes", "0.01,0.001", "--rrd", str(rrd)]) == 0
    port = _free_port()
    cmd = [sys.executable, "-m", "graspkit", "view", str(rrd), "--web", "--port", str(port), "--grpc-port", str(_free_port())]
    view = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    try:
        for _ in range(300):
            time.sleep(0.1)
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
        else:
            pytest.fail("the web viewer did not answer on its port")
        tree = _descendants(view.pid)
        assert tree
        _kill_and_watch(view, tree)
    finally:
        _end(view)


def test_a_singular_H_O_is_zero_distance_and_infinite_uniformity():
    """Two joints that move the contacts identically: H_O = G^+ J has rank 5 of 6, its smallest
    singular value is rounding (1e-16), and the indices say 0 and inf, not 1e-31 and 1e32."""
    from graspkit.quality.indices import quality_indices

    G, J = _kinematics(np.random.default_rng(3))
    J = np.hstack([J, J[:, :1]])  # 6 joints, the last a copy of the first
    q = quality_indices(G, J)
    assert q.distance_singular_configuration == 0.0 and q.uniform_transformation == float("inf")
    assert q.manipulability_ellipsoid_volume == 0.0


def _http_answer(sock):
    conn, _ = sock.accept()
    with conn:
        conn.recv(64)
        conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")


def _silent(sock):
    conn, _ = sock.accept()
    time.sleep(8)
    conn.close()


@pytest.mark.parametrize("serve, words", [(_http_answer, "is not a Ray head (it does not speak gRPC)"),
                                          (_silent, "does not answer as a Ray head within")],
                         ids=["http-server", "silent-listener"])
def test_ray_address_where_something_else_listens_is_one_line(tmp_path, capsys, serve, words):
    """Ray waits without end (and ignores Ctrl-C) at a port where a process that is not Ray listens;
    graspkit asks the port in Ray's own protocol first and refuses in seconds."""
    import socket
    import threading

    pytest.importorskip("ray")
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        threading.Thread(target=serve, args=(sock,), daemon=True).start()
        address = f"127.0.0.1:{sock.getsockname()[1]}"
        line = one_line(capsys, ["batch", SEED, "-o", tmp_path / "r.parquet", "--engine", "ray", "--address", address])
    assert words in line and address in line, line
    assert not (tmp_path / "r.parquet").exists()
