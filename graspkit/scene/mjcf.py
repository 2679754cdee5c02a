"""MJCF files: compile a scene, with ``pkg://PACKAGE/path`` expanded to an installed Python
package's files (so that a scene including a package's assets is portable), and small look-ups
by MuJoCo id."""

from __future__ import annotations

import re
from pathlib import Path

import mujoco

from ..errors import SceneError

__all__ = ["compile_mjcf", "load_mjspec", "mjcf_text", "mj_name", "subtree"]


def mj_name(m, kind, i, fallback: str) -> str:
    """The name of MuJoCo object ``i`` of ``kind``, or ``fallback`` + its id when it has none."""
    return mujoco.mj_id2name(m, kind, i) or f"{fallback}{i}"


def subtree(m, root: int) -> set[int]:
    """The ids of body ``root`` and of every body below it."""
    out = {root}
    for b in range(root + 1, m.nbody):
        if m.body_parentid[b] in out:
            out.add(b)
    return out


#: a path into an installed Python package's files: pkg://PACKAGE/relative/path
PKG = re.compile(r"pkg://([A-Za-z_][A-Za-z0-9_]*)/([^\"'\s<>]*)")
#: the distributions that ship MJCF assets graspkit's scenes use (module -> what to pip install)
KNOWN_DISTRIBUTIONS = {"gymnasium_robotics": "gymnasium-robotics (graspkit's hands extra)"}


def _package_root(name: str, path: Path) -> Path:
    import importlib.util
    import sys

    try:
        found = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        found = None
    if found is not None and not found.submodule_search_locations:
        raise SceneError(f"{path}: pkg://{name}/ names a module, not a package with files; pkg:// paths point "
                         "into an installed package's folder")
    if found is None:
        hint = (f"pip install {KNOWN_DISTRIBUTIONS[name]}" if name in KNOWN_DISTRIBUTIONS
                else "install the distribution that provides it")
        if name in sys.stdlib_module_names:
            hint = "it is part of Python, not a package with files"
        raise SceneError(f"{path}: the scene uses files of the Python package {name!r}, which is not installed ({hint})")
    return Path(list(found.submodule_search_locations)[0]).resolve()


def _expand(mo, path: Path) -> str:
    root = _package_root(mo.group(1), path)
    target = (root / mo.group(2)).resolve()
    if not target.is_relative_to(root):
        raise SceneError(f"{path}: pkg://{mo.group(1)}/{mo.group(2)} leaves the package {mo.group(1)!r}; a pkg:// "
                         "path stays inside its package's folder")
    return str(target) + ("/" if mo.group(2).endswith("/") or not mo.group(2) else "")


def mjcf_text(path: Path) -> str | None:
    """The MJCF with ``pkg://NAME/...`` paths expanded to the installed package's files, or None
    when it uses none (XML comments do not count). ``pkg://`` makes a scene that includes a
    package's assets portable; its paths stay inside the package."""
    text = path.read_text()
    if "pkg://" not in text:
        return None
    text = re.sub(r"<!--.*?-->", "", text, flags=re.S)
    if "pkg://" not in text:
        return None
    return PKG.sub(lambda mo: _expand(mo, path), text)


def load_mjspec(path: Path) -> mujoco.MjSpec:
    """An MjSpec of the MJCF at ``path`` (``pkg://`` paths expanded)."""
    text = mjcf_text(path)
    if text is None:
        return mujoco.MjSpec.from_file(str(path))
    spec = mujoco.MjSpec.from_string(text)
    spec.modelfiledir = str(path.parent)
    return spec


def compile_mjcf(path: Path) -> mujoco.MjModel:
    """The compiled MJCF at ``path``; a :class:`SceneError` that names the file when it fails."""
    if not path.is_file():
        raise SceneError(f"{path}: no such MJCF file")
    try:
        text = mjcf_text(path)
        if text is None:
            return mujoco.MjModel.from_xml_path(str(path))
        return load_mjspec(path).compile()
    except ValueError as exc:
        raise SceneError(f"{path}: MuJoCo could not compile it: {'; '.join(str(exc).strip().splitlines())}") from None

