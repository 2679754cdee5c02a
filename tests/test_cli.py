"""The ``graspkit analyze`` command on matrix files: report, JSON keys and one-line errors."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from planar import load_reference, seed_power_grasp_terms

from graspkit import GraspModel
from graspkit.cli import main
from graspkit.io.matrixfile import load_matrix_file, save_matrix_file

REF = load_reference()
S1 = np.array(REF["cases"]["one_synergy"]["synergy_matrix"])


@pytest.fixture()
def seed_npz(tmp_path):
    path = tmp_path / "seed.npz"
    np.savez(path, **seed_power_grasp_terms(REF), Kc=10.0, Kq=10.0, Ks=10.0, S=S1)
    return path


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_json_document_has_the_documented_keys(seed_npz, capsys):
    code, out, _ = run(capsys, "analyze", seed_npz, "--json", "--dsigma-r", "1", "--dw", "0,0,0")
    assert code == 0
    doc = json.loads(out)
    assert doc["sizes"] == {"fc": 8, "tau": 8, "eta": 1, "u": 3, "q": 8, "sigma": 1, "w": 3, "sigma_r": 1}
    assert doc["fgm"]["rows"] == 29 and doc["fgm"]["cols"] == 33 and doc["fgm"]["rank"] == 29
    assert doc["solution_space_dim"] == 4
    subs = doc["subspaces"]
    assert set(subs) == {"internal", "pure_squeeze", "spurious_squeeze", "kinematic_grasp",
                         "external_structural", "redundant_motions"}
    assert subs["pure_squeeze"]["dim"] == 1
    for s in subs.values():
        assert set(s["basis"]) == {"fc", "tau", "eta", "u", "q", "sigma", "w", "sigma_r"}
        assert len(s["basis"]["fc"]) == 8 and all(len(row) == s["dim"] for row in s["basis"]["fc"])
    for key in ("W", "R"):
        assert set(doc["canonical"][key]) == {"fc", "tau", "eta", "u", "q", "sigma"}
    assert np.array(doc["grasp_compliance"]).shape == (3, 3)
    np.testing.assert_allclose(doc["response"]["fc"], REF["cases"]["one_synergy"]["expected"]["dfc"], atol=5e-5)
    assert set(doc["response"]) == {"fc", "tau", "eta", "u", "q", "sigma"}
    # eq. 19's sign convention: dfc = -(W_f dw + R_f dsigma_r)
    np.testing.assert_allclose(-np.array(doc["canonical"]["R"]["fc"])[:, 0], doc["response"]["fc"], atol=1e-12)


def test_text_report(seed_npz, capsys):
    code, out, _ = run(capsys, "analyze", seed_npz, "--dsigma-r", "1")
    assert code == 0
    for text in ("29 x 33, rank 29", "solution space: dim 4", "pure squeeze", "grasp compliance", "dfc"):
        assert text in out


def test_mat_file_and_negative_vector(tmp_path, capsys):
    path = tmp_path / "seed.mat"
    scipy.io.savemat(path, dict(seed_power_grasp_terms(REF), Kc=10.0, Kq=10.0, Ks=10.0))
    code, out, _ = run(capsys, "analyze", path, "--json", "--dw", "-1,0,0")
    assert code == 0
    doc = json.loads(out)
    assert doc["fgm"]["rows"] == 43 and doc["subspaces"]["kinematic_grasp"]["dim"] == 3
    # du = C_g dw at constant actuation
    np.testing.assert_allclose(doc["response"]["u"], -np.array(doc["grasp_compliance"])[:, 0], atol=1e-12)


def test_other_inputs_footnote_5(seed_npz, capsys):
    code, out, _ = run(capsys, "analyze", seed_npz, "--json", "--du", "0.001,0,0", "--deta", "0")
    assert code == 0
    doc = json.loads(out)
    assert doc["canonical"]["inputs"] == ["u", "eta"]
    assert set(doc["response"]) == {"fc", "tau", "w", "q", "sigma", "sigma_r"}


def test_methods_agree(seed_npz, capsys):
    docs = []
    for method in ("lu", "gerome-b"):
        code, out, _ = run(capsys, "analyze", seed_npz, "--json", "--method", method, "--dsigma-r", "1")
        docs.append(json.loads(out))
    np.testing.assert_allclose(docs[0]["response"]["fc"], docs[1]["response"]["fc"], atol=1e-12)


@pytest.mark.parametrize(
    "content, words",
    [
        (None, ["no such file"]),
        (b"not a zip", ["not a readable .npz"]),
        ("missing", ["missing array(s) Kq, Ks", "found: G, J, Kc"]),
        ("objects", ["holds Python objects", "never unpickles"]),
        ("badkc", ["Kc", "not symmetric"]),
        ("huge", ["array 'G' declares shape (50000, 50000)", "GiB", "up to 1 GiB"]),
        ("truncated", ["array 'J' is truncated or damaged"]),
    ],
)
def test_bad_files_one_line_no_traceback(tmp_path, capsys, content, words):
    path = tmp_path / "bad.npz"
    terms = seed_power_grasp_terms(REF)
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content == "missing":
        np.savez(path, G=terms["G"], J=terms["J"], Kc=1.0)
    elif content == "objects":
        np.savez(path, G=np.array([{"a": 1}], dtype=object), J=terms["J"], Kc=1.0, Kq=1.0, Ks=1.0)
    elif content == "badkc":
        np.savez(path, **terms, Kc=np.triu(np.ones((8, 8))), Kq=1.0, Ks=1.0)
    elif content in ("huge", "truncated"):  # a header that claims 20 GB; a member cut short
        import io
        import zipfile

        with zipfile.ZipFile(path, "w") as z:
            for name in ("G", "J", "Kc", "Kq", "Ks"):
                buf = io.BytesIO()
                np.save(buf, np.asarray(terms.get(name, 1.0)))
                data = buf.getvalue()
                if name == "G" and content == "huge":
                    buf = io.BytesIO()
                    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False,
                                                               "shape": (50000, 50000)})
                    data = buf.getvalue()
                if name == "J" and content == "truncated":
                    data = data[: len(data) - 40]
                z.writestr(f"{name}.npy", data)
    code, out, err = run(capsys, "analyze", path)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("graspkit: error:")
    assert "Traceback" not in err
    for word in words:
        assert word in err, (word, err)


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--dw", "1,2"], ["dw has 2 entries", "#w = 3"]),
        (["--dw", "1,0,0", "--du", "0,0,0"], ["not both"]),
        (["--rtol", "5"], ["--rtol"]),
        (["--dsigma-r", "nan"], ["non-finite"]),
    ],
)
def test_bad_arguments(seed_npz, capsys, argv, words):
    code, out, err = run(capsys, "analyze", seed_npz, *argv)
    assert code == 2 and "Traceback" not in err
    for word in words:
        assert word in err, (word, err)


def test_unknown_suffix_and_unparsable_vector(tmp_path, capsys):
    path = tmp_path / "x.csv"
    path.write_text("1")
    code, _, err = run(capsys, "analyze", path)
    assert code == 2 and ".npz, .mat" in err
    with pytest.raises(SystemExit) as info:
        main(["analyze", str(path), "--dw", "a,b"])
    assert info.value.code == 2
    assert "numbers separated by commas or spaces" in capsys.readouterr().err


def test_save_and_load_round_trip_refuses_overwrite(tmp_path):
    model = GraspModel(**seed_power_grasp_terms(REF), Kc=[np.eye(2) * k for k in (1, 2, 3, 4)], Kq=10.0, Ks=10.0)
    for suffix in (".npz", ".mat"):
        path = save_matrix_file(tmp_path / f"m{suffix}", model)
        back = load_matrix_file(path)
        assert back.actuation == model.actuation
        for name, value in model.arrays().items():
            if name == "actuation":
                continue
            np.testing.assert_allclose(np.asarray(getattr(back, name) if name != "contact_sizes" else back.contact_sizes), value)
        with pytest.raises(Exception, match="refusing to overwrite"):
            save_matrix_file(path, model)


def test_module_entry_point(seed_npz):
    proc = subprocess.run([sys.executable, "-m", "graspkit", "analyze", str(seed_npz)], capture_output=True, text=True)
    assert proc.returncode == 0 and "solution space: dim 4" in proc.stdout


def test_report_prints_physical_maps_with_significant_digits(capsys):
    root = Path(__file__).resolve().parents[1] / "models"
    assert main(["analyze", str(root / "seed_power_grasp_synergy.toml"), "--dsigma-r", "1"]) == 0
    out = capsys.readouterr().out
    maps = out[out.index("controllable internal forces: dfc per dsigma_r (-R_f)"):]
    first = float(maps.splitlines()[1].strip(" []"))
    response = out[out.index("  dfc      = ["):].split("[", 1)[1].split()[0]
    assert first == pytest.approx(0.5043, abs=1e-4) and float(response) == pytest.approx(first, abs=1e-4)
    assert main(["analyze", str(root / "tripod_hand.toml")]) == 0
    out = capsys.readouterr().out
    compliance = out[out.index("grasp compliance: du per dw"):].split("\n", 1)[1].split("quality")[0]
    assert "e-0" in compliance and not re.search(r"(?<![\d.])-?0\.(?!\d)", compliance)  # no bare 0. or -0.
    assert main(["analyze", str(root / "seed_power_grasp.toml"), "--exact"]) == 0
    out = capsys.readouterr().out
    assert "nullspace from the exact" not in out and "exact rational arithmetic" in out


_GL_PROBE = """
import os, sys
from graspkit.cli import main
import contextlib, io
with contextlib.redirect_stdout(io.StringIO()):
    code = main([{argv}])
loaded = sorted(m for m in sys.modules if m in ("glfw", "mujoco.egl", "mujoco.osmesa"))
print(code, os.environ.get("MUJOCO_GL"), loaded)
"""


@pytest.mark.parametrize(("env", "expected"), [
    ({}, "0 disable []"),  # analyze does not render: no GL stack to import
    ({"MUJOCO_GL": "egl"}, "0 egl ['mujoco.egl']"),  # a user's setting stands
])
def test_commands_that_do_not_render_import_no_gl(env, expected):
    import os

    root = Path(__file__).resolve().parents[1]
    base = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    probe = _GL_PROBE.format(argv='"analyze", ' + repr(str(root / "models" / "seed_power_grasp.toml")))
    out = subprocess.run([sys.executable, "-c", probe], env={**base, **env}, capture_output=True, text=True, timeout=120)
    assert out.stdout.strip().splitlines()[-1] == expected, out.stderr


class _Terminal:
    """A stderr that says it is a terminal, keeping what is written."""

    def __init__(self):
        import io

        self.buffer = io.StringIO()

    def isatty(self):
        return True

    def write(self, text):
        return self.buffer.write(text)

    def flush(self):
        pass


def test_progress_is_a_bar_on_a_terminal_and_plain_lines_elsewhere(monkeypatch, capsys):
    """Counted work (validation replays) is one bar redrawn in place on a terminal, with its rate
    and time left, ended by a newline; in a log each step is one plain line, printed once."""
    spec = str(Path(__file__).resolve().parents[1] / "models" / "seed_power_grasp_synergy.toml")
    argv = ["validate", spec, "--dsigma-r", "1", "--amplitudes", "0.004,0.002,0.001"]
    assert main(argv) == 0
    plain = capsys.readouterr().err.splitlines()
    steps = [line for line in plain if line.startswith("graspkit: [")]
    assert steps == [f"graspkit: [{k}/3] input at amplitude {a}" for k, a in ((1, 0.004), (2, 0.002), (3, 0.001))]
    assert len(plain) == len(set(plain))  # each line once
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert main(argv) == 0
    drawn = terminal.buffer.getvalue()
    frames = drawn.split("\r\033[K")[1:]
    assert len(frames) == 3 and all(f.startswith("graspkit: [") and "/s, " in f for f in frames)
    assert "0/3" in frames[0] and "2/3" in frames[-1] and ("s left" in frames[-1] or "time left -" in frames[-1])
    assert "\ngraspkit: [" not in drawn  # redrawn in place, not one line per step
