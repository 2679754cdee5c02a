"""MkDocs hooks: the reference pages' generated parts, from graspkit itself at build time, so they
cannot drift from the code. A page asks for one with a marker line:

    <!-- generate: cli -->        every command and option, from graspkit's own parser
    <!-- generate: spec -->       every spec key, from graspkit.scene.spec_keys (what the parser accepts)
    <!-- generate: json NAME -->  the keys of NAME --json, from its real output on a bundled model

A JSON key without a description in JSON_KEYS fails the build (a new key must be documented)."""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from json_keys import JSON_EXAMPLES, JSON_KEYS  # noqa: E402

MARKER = re.compile(r"^<!-- generate: (\w+)(?: (\w+))? -->$", re.M)


def on_page_markdown(markdown: str, page, config, files) -> str:
    return MARKER.sub(lambda m: GENERATORS[m.group(1)](m.group(2)), markdown)


def _cli(_=None) -> str:
    from graspkit.cli.main import parser

    top = parser()
    sub = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))
    out = []
    for name, p in sub.choices.items():
        help_line = next((c.help for c in sub._choices_actions if c.dest == name), "")
        out += [f"## graspkit {name}", "", f"{help_line[:1].upper()}{help_line[1:]}." if help_line else "", "",
                "```text", p.format_usage().strip(), "```", "", p.description or "", "",
                "| option | what it does |", "|---|---|"]
        for action in p._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            flags = ", ".join(f"`{s}`" for s in action.option_strings) or f"`{action.metavar or action.dest}`"
            text = (action.help or "").replace("|", "\\|")
            if action.choices and "choices" not in text:
                text += f" (one of {', '.join(map(str, action.choices))})"
            out.append(f"| {flags} | {text} |")
        out.append("")
    return "\n".join(out)


def _spec(_=None) -> str:
    from graspkit.scene.spec_keys import SPEC_KEYS

    out = []
    for section, keys in SPEC_KEYS.items():
        out += [f"## {'[' + section + ']' if section else 'The top level'}", "", "| key | example | what it means |",
                "|---|---|---|"]
        out += [f"| `{k}` | `{ex}` | {text.replace('|', chr(92) + '|')} |" for k, (ex, text) in keys.items()]
        out.append("")
    return "\n".join(out)


def _json(name: str) -> str:
    from graspkit.cli import main

    argv = [str(a) for a in JSON_EXAMPLES[name]]
    buffer = io.StringIO()
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        with contextlib.redirect_stdout(buffer), contextlib.redirect_stderr(io.StringIO()):
            main(argv + ["--json"])
    finally:
        os.chdir(cwd)
    doc = json.loads(buffer.getvalue())
    described = JSON_KEYS[name]
    missing = [k for k in doc if k not in described]
    if missing:
        raise RuntimeError(f"graspkit {name} --json has keys docs/json_keys.py does not describe: {missing}")
    out = [f"The types are those of `graspkit {' '.join(argv)} --json`; a key it does not have is marked *other "
           "inputs* (present for other files or options).", "", "| key | type | what it holds |", "|---|---|---|"]
    for key, text in described.items():
        kind = _kind(doc[key]) if key in doc else "*other inputs*"
        out.append(f"| `{key}` | {kind} | {text} |")
    return "\n".join(out) + "\n"


def _kind(value) -> str:
    return {"NoneType": "null", "dict": "object", "list": "array", "str": "string", "float": "number", "int": "integer",
            "bool": "boolean"}.get(type(value).__name__, type(value).__name__)


GENERATORS = {"cli": _cli, "spec": _spec, "json": _json}
