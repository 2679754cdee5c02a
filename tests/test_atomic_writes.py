"""Outputs are written atomically: the old file survives a failed or interrupted write, the name
written is the name asked for, and a missing or read-only folder is one line, before any work."""

import os
from pathlib import Path

import numpy as np
import pytest

from graspkit.cli import main
from graspkit.io.atomic import atomic_path

ROOT = Path(__file__).resolve().parents[1]
SPEC = str(ROOT / "models" / "seed_power_grasp.toml")


def leftovers(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.endswith(tuple(f".part{s}" for s in ("", ".npz", ".png", ".rrd", ".mat", ".NPZ")))]


def test_a_failed_write_keeps_the_old_file(tmp_path):
    target = tmp_path / "r.npz"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("disk full")
    assert target.read_bytes() == b"old" and not leftovers(tmp_path)
    with atomic_path(target) as tmp:
        tmp.write_bytes(b"new")
    assert target.read_bytes() == b"new" and not leftovers(tmp_path)


def test_extract_writes_the_name_it_is_given(tmp_path, capsys):
    out = tmp_path / "out.NPZ"
    assert main(["extract", SPEC, "-o", str(out)]) == 0
    assert out.is_file() and not (tmp_path / "out.NPZ.npz").exists()
    assert set(np.load(out).files) >= {"G", "J"}
    assert main(["extract", SPEC, "-o", str(out)]) == 2  # the file that is there is the one checked
    assert "exists" in capsys.readouterr().err


def test_a_force_write_that_fails_keeps_the_old_file(tmp_path, monkeypatch, capsys):
    out = tmp_path / "m.npz"
    assert main(["extract", SPEC, "-o", str(out)]) == 0
    before = out.read_bytes()
    capsys.readouterr()

    def full(*args, **kwargs):
        args[0].write(b"partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez", full)
    assert main(["extract", SPEC, "-o", str(out), "--force"]) == 2
    err = capsys.readouterr().err
    assert "No space left on device" in err and len(err.strip().splitlines()) == 1
    assert out.read_bytes() == before and not leftovers(tmp_path)


@pytest.mark.parametrize("command", [["extract", SPEC, "-o", "{d}/x.npz"], ["render", SPEC, "-o", "{d}/x.png"],
                                     ["animate", SPEC, "--subspace", "pure_squeeze", "--rrd", "{d}/x.rrd"],
                                     ["batch", SPEC, "-o", "{d}/x.parquet"]])
@pytest.mark.parametrize("kind", ["missing", "read-only"])
def test_an_unwritable_folder_is_one_line(tmp_path, capsys, command, kind):
    folder = tmp_path / "out"
    if kind == "read-only":
        if os.geteuid() == 0:
            pytest.skip("root writes into read-only folders")
        folder.mkdir()
        folder.chmod(0o500)
    args = [a.replace("{d}", str(folder)) for a in command]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert ("does not exist" if kind == "missing" else "not writable") in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err


def test_an_interrupted_recording_leaves_nothing(tmp_path):
    from graspkit.io.recording import Recorder

    path = tmp_path / "v.rrd"
    with pytest.raises(KeyboardInterrupt):
        with Recorder(path) as rec:
            rec.text("started")
            raise KeyboardInterrupt
    assert not path.exists() and not leftovers(tmp_path)
    with Recorder(path) as rec:
        rec.text("done")
    assert path.stat().st_size > 0 and not leftovers(tmp_path)
