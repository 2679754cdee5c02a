"""Hostile and careless inputs: each is one clear line (exit 2), never a traceback, a hang or a
silently wrong number. A table of cases: the next one is one line."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from graspkit.cli import main

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"


def spec_copy(folder: Path, name: str = "seed_power_grasp", edits=(), append: str = "") -> Path:
    """A copy of a bundled spec in ``folder`` (its MJCF by absolute path), with text ``edits``."""
    text = (MODELS / f"{name}.toml").read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    text = text.replace('mjcf = "', f'mjcf = "{MODELS}/', 1) + append
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def one_line(capsys, argv) -> str:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = [line for line in err.strip().splitlines() if line.startswith("graspkit: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


SPEC_CASES = [
    # (spec, edits, expected words)
    ("seed_power_grasp", [("kc = 10.0", "kc = 1e300")], ["stiffness.kc", "magnitude 1e+300", "double precision"]),
    ("seed_power_grasp", [("kc = 10.0", "kc = 1e12")], ["stiffness.kc", "magnitude 1e+12"]),
    ("seed_power_grasp", [("ks = 10.0", "ks = 1e-300")], ["stiffness.ks", "magnitude 1e-300"]),
    ("seed_power_grasp", [("values = [[-1, -1]", "values = [[-1e300, -1]")], ["preload.values", "1e+300"]),
    ("seed_power_grasp", [("values = [[-1, -1]", "values = [[nan, -1]")], ["preload.values has non-finite entries"]),
    ("seed_power_grasp", [('object = "object"', 'object = "f1l4"')], ["'f1l4' is a child body of hand link"]),
    ("tripod_hand", [("[reference]", "[reference]\nduration = 0.001")], ["reference.duration is 0.001 s", "at least 0.1"]),
]


@pytest.mark.parametrize("name, edits, words", SPEC_CASES)
def test_bad_specs_are_one_line(tmp_path, capsys, name, edits, words):
    text = (MODELS / f"{name}.toml").read_text()
    edits = [(old, new) for old, new in edits]
    if name == "tripod_hand":  # its duration line goes: the edit adds one
        edits = [(line, "") for line in text.splitlines() if line.startswith("duration")][:1] + edits
    line = one_line(capsys, ["analyze", spec_copy(tmp_path, name, edits)])
    for word in words:
        assert word in line, (word, line)


USER_CODE = {
    "exits": "import sys\ndef S(ds):\n    sys.exit(3)\n",
    "os_exit": "import os\ndef S(ds):\n    os._exit(0)\n",
    "raises": "def S(ds):\n    raise KeyError('no such synergy')\n",
    "recurses": "def S(ds):\n    return S(ds)\n",
    "hangs": "import time\ndef S(ds):\n    time.sleep(60)\n",
    "breaks_on_import": "raise ImportError('missing dependency')\n",
}
USER_WORDS = {
    "exits": "called sys.exit(3)", "os_exit": "called os._exit(0)", "raises": "raised KeyError: 'no such synergy'",
    "recurses": "recursed without end", "hangs": "did not return within 0.5 s",
    "breaks_on_import": "failed to load: ImportError: missing dependency",
}


@pytest.mark.parametrize("case", sorted(USER_CODE))
def test_a_specs_code_is_guarded(tmp_path, capsys, monkeypatch, case):
    import graspkit.scene.user_code as uc

    monkeypatch.setattr(uc, "USER_CODE_BUDGET", 0.5)
    (tmp_path / "syn.py").write_text(USER_CODE[case])
    spec = spec_copy(tmp_path, "seed_curved_synergy", [('function = "seed_curved_synergy.py:S"', 'function = "syn.py:S"')])
    line = one_line(capsys, ["analyze", spec])
    assert USER_WORDS[case] in line, line


def test_code_outside_the_specs_folder_needs_consent(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("GRASPKIT_ALLOW_CODE", raising=False)
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "specs").mkdir()
    (tmp_path / "elsewhere" / "syn.py").write_text((MODELS / "seed_curved_synergy.py").read_text())
    (tmp_path / "specs" / "notes.txt").write_text("not python")
    spec = spec_copy(tmp_path / "specs", "seed_curved_synergy",
                     [('function = "seed_curved_synergy.py:S"', 'function = "../elsewhere/syn.py:S"')])
    assert "is outside the spec's folder" in one_line(capsys, ["analyze", spec])
    assert "--allow-code" in one_line(capsys, ["analyze", spec])
    assert main(["analyze", str(spec), "--allow-code"]) == 0
    out = capsys.readouterr().out
    assert f"ran code: {(tmp_path / 'elsewhere' / 'syn.py').resolve()}" in out
    spec.write_text(spec.read_text().replace("../elsewhere/syn.py:S", "notes.txt:S"))
    assert "notes.txt is not a Python file" in one_line(capsys, ["analyze", spec])


def test_a_specs_module_is_imported_once_per_process(tmp_path):
    from graspkit.scene.grasp import load_grasp

    (tmp_path / "syn.py").write_text((MODELS / "seed_curved_synergy.py").read_text()
                                     + "\nfrom pathlib import Path\n"
                                     "with open(Path(__file__).with_suffix('.log'), 'a') as f:\n    f.write('x')\n")
    spec = spec_copy(tmp_path, "seed_curved_synergy", [('function = "seed_curved_synergy.py:S"', 'function = "syn.py:S"')])
    for _ in range(3):
        load_grasp(spec)
    assert (tmp_path / "syn.log").read_text() == "x"


PKG_CASES = [
    ('<include file="pkg://numpy/../../../../etc/passwd"/>', "leaves the package 'numpy'"),
    ('<include file="pkg://os/x.xml"/>', "names a module, not a package with files"),
    ('<include file="pkg://graspkit_no_such_package/x.xml"/>', "install the distribution that provides it"),
    ('<include file="pkg://gymnasium_robotics_absent/x.xml"/>', "is not installed"),
]


@pytest.mark.parametrize("include, words", PKG_CASES)
def test_pkg_paths_stay_in_their_package(tmp_path, include, words):
    from graspkit.errors import SceneError
    from graspkit.scene.mjcf import compile_mjcf

    xml = tmp_path / "s.xml"
    xml.write_text(f"<mujoco><worldbody>{include}<geom size='1'/></worldbody></mujoco>")
    with pytest.raises(SceneError) as info:
        compile_mjcf(xml)
    assert words in str(info.value) and "pip install os" not in str(info.value)


def test_a_pkg_path_in_a_comment_is_not_an_include(tmp_path):
    from graspkit.scene.mjcf import compile_mjcf

    xml = tmp_path / "s.xml"
    xml.write_text("<mujoco><!-- <include file='pkg://nothing_here/x.xml'/> --><worldbody><geom size='1'/></worldbody></mujoco>")
    assert compile_mjcf(xml).ngeom == 1


SEED = MODELS / "seed_power_grasp.toml"
CLI_CASES = [
    (["render", SEED, "-o", "{tmp}/x.png", "--width", "0"], "--width 0: a picture is 16 to 8192 pixels"),
    (["render", SEED, "-o", "{tmp}/x.png", "--height", "100000"], "--height 100000"),
    (["analyze", MODELS / "seed_power_grasp.xml"], "is an MJCF scene; graspkit reads a grasp spec (.toml)"),
    (["analyze", MODELS], "is a folder; expected a grasp spec (.toml) or a matrix file"),
    (["validate", SEED, "--amplitudes", "1e300"], "expected 0 < a <= 1"),
    (["validate", SEED, "--mode", "springs", "--budget", "0.001"], "ran out of its wall-clock budget of 0.001 s"),
    (["validate", SEED, "--workers", "0"], "--workers 0: expected a whole number from 1 to"),
    (["analyze", MODELS / "seed_power_grasp_synergy.toml", "--dq-r", "0,0,0,0,0,0,0,0"], "dq_r cannot be an input"),
    (["batch", SEED, "-o", "{tmp}/r.parquet", "--engine", "ray", "--address", "127.0.0.1:1"], "nothing answers there"),
]


@pytest.mark.parametrize("argv, words", CLI_CASES, ids=lambda v: " ".join(map(str, v))[:40] if isinstance(v, list) else "")
def test_bad_command_lines_are_one_line(tmp_path, capsys, argv, words):
    if "ray" in argv:
        pytest.importorskip("ray")
    line = one_line(capsys, [str(a).replace("{tmp}", str(tmp_path)) for a in argv])
    assert words in line, line
    assert not list(tmp_path.iterdir())  # nothing written


def test_a_settle_that_runs_out_of_wall_clock_says_so(tmp_path, capsys):
    spec = spec_copy(tmp_path, "tripod_hand", [("[reference]", "[reference]\nbudget = 0.001")])
    assert "settling ran out of its wall-clock budget of 0.001 s" in one_line(capsys, ["analyze", spec])


def test_a_wrong_flag_shows_its_commands_usage(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["analyze", str(SEED), "--no-such-flag"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "usage: graspkit analyze" in err and "unrecognized arguments: --no-such-flag" in err


def test_a_bad_mujoco_gl_is_one_line(tmp_path):
    env = dict(os.environ, MUJOCO_GL="bogus")
    proc = subprocess.run([sys.executable, "-m", "graspkit", "analyze", str(SEED)], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "MUJOCO_GL='bogus' is not a MuJoCo rendering backend" in proc.stderr


MUJOCO_WARNS = """
import mujoco{quiet}
m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='.1'/></body></worldbody></mujoco>")
d = mujoco.MjData(m)
d.qvel[:] = 1e300
mujoco.mj_step(m, d)  # MuJoCo warns: bad qacc
"""


@pytest.mark.parametrize("quiet", [False, True])
def test_mujoco_writes_no_log_into_the_users_folder(tmp_path, quiet):
    """MuJoCo writes its warnings to MUJOCO_LOG.TXT in the working folder; the CLI keeps them out."""
    code = MUJOCO_WARNS.format(quiet="\nfrom graspkit.cli.common import mujoco_quietly\nmujoco_quietly()" if quiet else "")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "MUJOCO_LOG.TXT").exists() is not quiet  # without the CLI's handler, MuJoCo does write it


def test_view_refuses_a_busy_port_and_ends_its_viewer(tmp_path):
    import socket
    import time

    rrd = tmp_path / "a.rrd"
    assert main(["animate", str(SEED), "--subspace", "pure_squeeze", "--rrd", str(rrd)]) == 0
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        busy = s.getsockname()[1]
        s.listen()
        proc = subprocess.run([sys.executable, "-m", "graspkit", "view", str(rrd), "--web", "--port", str(busy)],
                              capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and f"port {busy} on 127.0.0.1 is in use" in proc.stderr and "--port" in proc.stderr
    port, grpc = _free_port(), _free_port()
    viewer = subprocess.Popen([sys.executable, "-m", "graspkit", "view", str(rrd), "--web", "--port", str(port),
                               "--grpc-port", str(grpc)], stderr=subprocess.PIPE, text=True)
    try:
        assert _listening(grpc, 30), "the viewer never listened"
        viewer.terminate()  # SIGTERM to graspkit: its viewer goes too
        viewer.wait(timeout=30)
        deadline = time.time() + 10
        while time.time() < deadline and _listening(grpc, 0.1):
            time.sleep(0.2)
        assert not _listening(grpc, 0.1), "the viewer outlived graspkit"
    finally:
        viewer.kill()


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int, wait: float) -> bool:
    import socket
    import time

    deadline = time.time() + wait
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return True
        except OSError:
            if time.time() > deadline:
                return False
            time.sleep(0.2)



def test_a_mat_file_that_claims_terabytes_is_refused_before_reading(tmp_path, capsys):
    import struct

    import numpy as np
    import scipy.io

    path = tmp_path / "huge.mat"
    scipy.io.savemat(path, {"G": np.ones((3, 8)), "J": np.ones((8, 8)), "Kc": 1.0, "Kq": 1.0, "Ks": 1.0})
    data = path.read_bytes()
    dims = struct.pack("<ii", 3, 8)
    assert data.count(dims) == 1
    path.write_bytes(data.replace(dims, struct.pack("<ii", 1_000_000, 1_000_000)))
    line = one_line(capsys, ["analyze", path])
    assert "array 'G' declares shape (1000000, 1000000)" in line and "GiB" in line


def test_ctrl_c_is_one_line(tmp_path):
    import signal

    proc = subprocess.Popen([sys.executable, "-m", "graspkit", "validate", str(SEED), "--mode", "springs", "--amplitudes", "0.01,0.001",
                             "--rrd", "v.rrd"], stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    for line in proc.stderr:
        if "case" in line or "settl" in line or "replay" in line:
            break
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1] == "graspkit: interrupted"
    assert not list(tmp_path.iterdir())  # no partial recording (nor its temporary file) is left


def test_a_tiny_joint_stiffness_names_its_field(tmp_path, capsys):
    spec = spec_copy(tmp_path, "seed_compliant_joints", append="")
    text = spec.read_text()
    assert "[stiffness]" in text
    spec.write_text(text.replace("[stiffness]", "[stiffness]\nkq = 1e-300", 1))
    assert "stiffness.kq has an entry of magnitude 1e-300" in one_line(capsys, ["analyze", spec])


def test_a_stated_stiffness_that_nothing_uses_is_said_to_be_unused(tmp_path):
    """kc_torsion with hard-finger contacts (no moment component) does nothing: the notes say so."""
    from graspkit.scene.grasp import load_grasp

    spec = spec_copy(tmp_path, "tripod_hand", [('model = "soft_finger"', 'model = "hard_finger"')])
    notes = load_grasp(spec, progress=lambda s: None).notes
    assert any("kc_torsion is not used (no contact has a moment component)" in n for n in notes)
    soft = load_grasp(MODELS / "tripod_hand.toml", progress=lambda s: None).notes  # there it is the torsion's
    assert not any("kc_torsion is not used" in n for n in soft)
