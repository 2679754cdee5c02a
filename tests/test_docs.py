"""The documentation's examples run: every ```python block of a page (in order, one namespace a
page), every transcript ($ graspkit ... and what it prints: each line shown is printed), and the
JSON reference covers every key each command's --json prints. The contacts-mode transcripts
(45 s and more each) are run by tests/test_contacts_mode.py's own cases, not here."""

import contextlib
import io
import re
import shlex
import sys
from pathlib import Path

import pytest

from graspkit.cli import main

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = sorted(p for p in DOCS.rglob("*.md"))
sys.path.insert(0, str(DOCS))
from json_keys import JSON_EXAMPLES, JSON_KEYS  # noqa: E402

SLOW = "--mode contacts"


def _in_tmp(tmp_path, monkeypatch):
    (tmp_path / "models").symlink_to(ROOT / "models")
    (tmp_path / "scripts").symlink_to(ROOT / "scripts")
    monkeypatch.chdir(tmp_path)


def _blocks(page: Path, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", page.read_text(), re.S)


def _transcripts():
    out = []
    for page in PAGES:
        for block in re.findall(r"```(?:console|text)?\n(\$ graspkit .*?)```", page.read_text(), re.S):
            for part in re.split(r"(?m)^(?=\$ graspkit )", block):  # a block may show several commands
                if not part.strip():
                    continue
                lines = part.rstrip("\n").split("\n")
                out.append(pytest.param(page, lines[0][2:], lines[1:], id=f"{page.stem}: {lines[0][2:60]}",
                                        marks=[pytest.mark.skip(reason="contacts mode: run by test_contacts_mode")]
                                        if SLOW in lines[0] else []))
    return out


@pytest.mark.parametrize("page", [p for p in PAGES if _blocks(p, "python")], ids=lambda p: str(p.relative_to(DOCS)))
def test_every_python_example_runs(page, tmp_path, monkeypatch, capsys):
    _in_tmp(tmp_path, monkeypatch)
    namespace: dict = {}
    for k, block in enumerate(_blocks(page, "python")):
        exec(compile(block, f"{page.name} block {k + 1}", "exec"), namespace)


@pytest.mark.parametrize("page, command, shown", _transcripts())
def test_every_transcript_prints_what_it_shows(page, command, shown, tmp_path, monkeypatch):
    _in_tmp(tmp_path, monkeypatch)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(shlex.split(command)[1:])
    assert code in (0, 1), err.getvalue()
    printed = [" ".join(line.split()) for line in out.getvalue().splitlines()]
    for line in shown:
        want = " ".join(line.split())
        if not want or want == "..." or want.startswith("#"):
            continue
        pieces = [p.strip() for p in want.split("...")]  # "a ... b": a printed line with a, then b
        found = any(_in_order(pieces, got) for got in printed)
        assert found, f"{page.name}: `{command}` does not print {line!r}"


def _in_order(pieces: list[str], line: str) -> bool:
    if not line.startswith(pieces[0]):
        return False
    at = len(pieces[0])
    for piece in pieces[1:]:
        at = line.find(piece, at)
        if at < 0:
            return False
        at += len(piece)
    return True


@pytest.mark.parametrize("name", sorted(JSON_EXAMPLES))
def test_the_json_reference_describes_every_key(name, tmp_path, monkeypatch):
    import json

    monkeypatch.chdir(ROOT)
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        assert main([str(a) for a in JSON_EXAMPLES[name]] + ["--json"]) in (0, 1)
    missing = sorted(set(json.loads(out.getvalue())) - set(JSON_KEYS[name]))
    assert not missing, f"graspkit {name} --json keys not in docs/json_keys.py: {missing}"
