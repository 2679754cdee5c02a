"""The README's Python example runs and prints what it says."""

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_readme_python_example_runs(capsys, tmp_path):
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks
    cwd = os.getcwd()
    (tmp_path / "models").symlink_to(ROOT / "models")  # the examples' paths; what they write stays here
    os.chdir(tmp_path)
    try:
        for block in blocks:
            exec(compile(block, "README.md", "exec"), {})
    finally:
        os.chdir(cwd)
    out = capsys.readouterr().out
    assert out.startswith("3 ") and "[-1.  1.  0.  0. -1.  1.  0.  0.]" in out


def test_readme_names_the_commands_ci_runs():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    test_command = 'pip install -e ".[test,hands]" && pip install --no-deps dexterity==0.0.15 && python -m pytest -q'
    assert test_command in readme and test_command in ci
    assert "pip install -e . && graspkit analyze models/seed_power_grasp_synergy.toml" in readme
