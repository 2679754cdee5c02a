"""The package layout is the pipeline: each stage imports only the stages below it.

Reads every module's imports (top-level and inside functions) with ast, so that a forbidden
import fails here with its file and line, whether or not the code path runs in a test."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "graspkit"

#: stage -> the graspkit stages it may import (besides itself and the shared base modules)
ALLOWED = {
    "model": set(),
    "algebra": {"model"},
    "quality": {"model", "algebra"},
    "scene": {"model", "algebra"},
    "sim": {"model", "algebra", "scene"},
    "io": {"model", "algebra", "scene", "sim"},
    "batch": {"model", "algebra", "quality", "scene", "sim", "io", "analysis"},  # on top: drives the whole analysis
    "cli": {"model", "algebra", "quality", "scene", "sim", "io", "batch", "analysis", "__init__", "__version__"},  # the top: each command
}
#: modules every stage may import: the exception hierarchy, the lazy re-export helper, BLAS threads,
#: wall-clock budgets, child processes that die with their parent
BASE = {"errors", "_lazy", "_threads", "_budget", "_process", "_progress"}
#: third-party packages the matrix-level stages never import
HEAVY = {"mujoco", "rerun", "trimesh", "PIL", "matplotlib", "ray", "pyarrow"}
PURE = {"model", "algebra", "quality"}


def _modules():
    for path in sorted(PKG.rglob("*.py")):
        parts = path.relative_to(PKG).with_suffix("").parts
        yield path, parts


def _imports(path: Path, parts: tuple[str, ...]):
    """(line, imported graspkit module as a tuple of parts or None, top-level package name)."""
    package = parts[:-1] if parts[-1] != "__init__" else parts[:-1]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                top = alias.name.split(".")[0]
                inner = tuple(alias.name.split(".")[1:]) if top == "graspkit" else None
                yield node.lineno, inner, top
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                top = (node.module or "").split(".")[0]
                inner = tuple(node.module.split(".")[1:]) if top == "graspkit" else None
                yield node.lineno, inner, top
            else:
                base = package[: len(package) - (node.level - 1)]
                target = base + tuple((node.module or "").split(".")) if node.module else base
                names = [a.name for a in node.names] if not node.module else [None]
                for name in names:  # "from . import x" imports the module x
                    yield node.lineno, target + ((name,) if name else ()), "graspkit"


def violations(path: Path, parts: tuple[str, ...]) -> list[str]:
    stage = parts[0] if len(parts) > 1 else None
    out = []
    for line, inner, top in _imports(path, parts):
        where = f"graspkit/{'/'.join(parts)}.py:{line}"
        if inner is None:
            if stage in PURE and top in HEAVY:
                out.append(f"{where}: the {stage} stage imports {top}")
            continue
        head = inner[0] if inner else None
        if head == "cli" and parts != ("__main__",) and stage != "cli":
            out.append(f"{where}: imports graspkit.cli (nothing imports the command line)")
            continue
        if stage is None or head is None or head in BASE or head == stage:
            continue
        if head not in ALLOWED.get(stage, set()):
            below = ", ".join(sorted(ALLOWED[stage])) or "none"
            out.append(f"{where}: the {stage} stage imports graspkit.{'.'.join(inner)} (it may import: {below})")
    return out


def test_every_module_keeps_to_its_stage():
    found = [v for path, parts in _modules() for v in violations(path, parts)]
    assert not found, "\n".join(found)


def test_every_stage_folder_is_a_known_stage():
    folders = {p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert folders <= set(ALLOWED), f"stage folders without boundary rules: {sorted(folders - set(ALLOWED))}"
    for folder in folders:
        doc = ast.get_docstring(ast.parse((PKG / folder / "__init__.py").read_text()))
        assert doc and len(doc.splitlines()) <= 4, f"graspkit/{folder}/__init__.py: say in 2-3 lines what the stage does"


@pytest.mark.parametrize(
    ("module", "source", "expected"),
    [
        (("algebra", "fgm"), "import mujoco\n", "the algebra stage imports mujoco"),
        (("model", "grasp_model"), "from ..algebra.fgm import FGM\n", "the model stage imports graspkit.algebra.fgm"),
        (("scene", "grasp"), "def f():\n    from ..sim.springs import SpringReplay\n", "the scene stage imports graspkit.sim"),
        (("scene", "grasp"), "from ..io import render\n", "the scene stage imports graspkit.io (it may"),
        (("algebra", "fgm"), "from graspkit.scene.grasp import Grasp\n", "the algebra stage imports graspkit.scene"),
        (("sim", "springs"), "from .. import cli\n", "imports graspkit.cli"),
        (("analysis",), "from .cli import main\n", "imports graspkit.cli"),
        (("batch", "run"), "from ..cli.batch import run\n", "imports graspkit.cli"),
        (("cli", "steer"), "from ..batch import run_batch\nfrom .common import progress\n", "never"),
    ],
)
def test_a_forbidden_import_is_caught(tmp_path, module, source, expected):
    path = tmp_path / "m.py"
    path.write_text(source)
    found = violations(path, module)
    if expected == "never":  # the command line may import every stage and its own helpers
        assert found == []
        return
    assert len(found) == 1 and expected in found[0] and ":" in found[0]


def test_allowed_imports_pass(tmp_path):
    path = tmp_path / "m.py"
    path.write_text("import numpy\nfrom ..errors import InputError\nfrom .fgm import FGM\nfrom ..model import GraspModel\n")
    assert violations(path, ("algebra", "canonical")) == []


def test_no_module_or_class_outgrows_a_screen_or_two():
    long_modules, long_classes = [], []
    for path, parts in _modules():
        text = path.read_text()
        if len(text.splitlines()) > 450:
            long_modules.append(f"{path.name}: {len(text.splitlines())} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ClassDef) and node.end_lineno - node.lineno + 1 > 200:
                long_classes.append(f"{'/'.join(parts)}.{node.name}: {node.end_lineno - node.lineno + 1} lines")
    assert not long_modules and not long_classes, long_modules + long_classes


def test_the_command_line_is_one_command_a_module():
    """graspkit/cli/: each command's module holds its parser and its body, none above ~300 lines."""
    from graspkit.cli.main import COMMANDS

    for name, module in COMMANDS.items():
        assert callable(getattr(module, "add_parser", None)) and callable(getattr(module, "run", None)), name
    long = [f"{p.name}: {len(p.read_text().splitlines())}" for p in (PKG / "cli").glob("*.py")
            if len(p.read_text().splitlines()) > 300]
    assert not long, long


def test_the_docs_layout_table_matches_the_tree():
    section = (PKG.parent / "docs" / "reference" / "layout.md").read_text()
    rows = [line for line in section.splitlines() if line.startswith("| ") and "`graspkit/" in line]
    listed = set()
    for row in rows:
        folder = row.split("`graspkit/")[1].split("`")[0]
        for name in row.split("|")[3].split("`")[1::2]:
            if name.endswith(".py"):
                listed.add(folder + name)
    actual = {str(p.relative_to(PKG)) for p in PKG.rglob("*.py") if not p.name.startswith("_")}
    assert actual == listed, f"in the tree, not docs/reference/layout.md: {sorted(actual - listed)}; " \
                             f"in docs/reference/layout.md, not the tree: {sorted(listed - actual)}"
