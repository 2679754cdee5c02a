"""MJCF files: compile a scene, with ``pkg://PACKAGE/path`` expanded to an installed Python
package's files (so that a scene including a package's assets is portable), and small look-ups
by MuJoCo id."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import mujoco

from ..errors import SceneError

__all__ = ["compile_mjcf", "load_mjspec", "mjcf_text", "mjcf_notes", "mj_name", "subtree"]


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
KNOWN_DISTRIBUTIONS = {"gymnasium_robotics": "pip install gymnasium-robotics, graspkit's hands extra",
                       "dexterity": "pip install --no-deps dexterity==0.0.15: its other requirements pin an older MuJoCo"}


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
        hint = (KNOWN_DISTRIBUTIONS[name] if name in KNOWN_DISTRIBUTIONS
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


#: MJCF attributes that name files or folders, by element
_PATH_ATTRIBUTES = {"include": ("file",), "compiler": ("meshdir", "texturedir", "assetdir"),
                    "mesh": ("file",), "texture": ("file", "fileright", "fileleft", "fileup", "filedown", "filefront",
                                                   "fileback"),
                    "hfield": ("file",), "skin": ("file",), "model": ("file",)}
#: attributes older MJCF files carry that MuJoCo 4 refuses: dropped (the file is not changed), with a note
_RETIRED = {"option": ("apirate",)}


def mjcf_text(path: Path) -> str | None:
    """The MJCF with its includes resolved, or None when MuJoCo reads it as it is (no
    ``pkg://`` path, no include, no retired attribute; XML comments do not count).

    ``pkg://NAME/path`` names an installed package's file (its paths stay inside the package);
    every path an included file names is resolved against that file's folder where it exists
    there (a packaged hand's ``<compiler meshdir>`` and its own includes), else against the scene's
    folder, as MuJoCo does; attributes MuJoCo 4 no longer has (``option apirate``) are dropped."""
    return _resolved(path)[0]


def mjcf_notes(path: Path) -> list[str]:
    """What :func:`mjcf_text` changed in the text MuJoCo compiles (the files stay as they are)."""
    return list(_resolved(path)[1])


def _resolved(path: Path) -> tuple[str | None, tuple[str, ...]]:
    path = Path(path)
    try:
        stamp = path.stat().st_mtime_ns
    except OSError:
        stamp = None
    return _resolve(path.resolve(), stamp)


@lru_cache(maxsize=32)
def _resolve(path: Path, stamp) -> tuple[str | None, tuple[str, ...]]:
    text = path.read_text()
    bare = re.sub(r"<!--.*?-->", "", text, flags=re.S)
    if "pkg://" not in bare and "<include" not in bare and not any(a in bare for v in _RETIRED.values() for a in v):
        return None, ()
    notes: list[str] = []
    root = _parse(path, text)
    _inline(root, path, path.parent, notes, (path,))
    return ET.tostring(root, encoding="unicode"), tuple(dict.fromkeys(notes))


def _parse(path: Path, text: str | None = None) -> ET.Element:
    try:
        text = text if text is not None else path.read_text()
        return ET.fromstring(re.sub(r"<!--.*?-->", "", text, flags=re.S))  # MuJoCo's parser takes "--" in comments
    except ET.ParseError as exc:
        raise SceneError(f"{path}: not valid XML ({exc})") from None
    except OSError as exc:
        raise SceneError(f"{path}: cannot be read ({exc.strerror})") from None


def _inline(element: ET.Element, path: Path, top: Path, notes: list, seen: tuple) -> None:
    """Resolve the paths in ``element``'s tree (read from the file ``path``; ``top`` the scene's
    folder), drop retired attributes, and splice each include's children in its place."""
    for key in _RETIRED.get(element.tag, ()):
        if key in element.attrib:
            del element.attrib[key]
            notes.append(f"{path.name}: <{element.tag} {key}> is ignored (MuJoCo 4 no longer has it; the file is not "
                         "changed)")
    for key in _PATH_ATTRIBUTES.get(element.tag, ()):
        if key in element.attrib and element.tag != "include":
            element.set(key, _path(element.get(key), path, top, folder=element.tag == "compiler"))
    children = []
    for child in list(element):
        if child.tag != "include":
            _inline(child, path, top, notes, seen)
            children.append(child)
            continue
        name = child.get("file", "")
        target = Path(_path(name, path, top, folder=False, include=True))
        if not target.is_file():
            where = f"{path.parent}" + (f" and {top}" if top != path.parent else "")
            raise SceneError(f"{path}: <include file={name!r}> names no file (looked in {where})")
        target = target.resolve()
        if target in seen:
            raise SceneError(f"{path}: <include file={name!r}> includes a file that includes it ({target.name})")
        included = _parse(target)
        _inline(included, target, top, notes, (*seen, target))
        children.extend(list(included))
    element[:] = children


def _path(value: str, path: Path, top: Path, *, folder: bool, include: bool = False) -> str:
    """``value`` as MuJoCo should see it: ``pkg://`` expanded; in an included file, a relative path
    that exists beside it made absolute; a folder (or include) of the scene's own file made
    absolute against its folder; any other left to MuJoCo (asset files under meshdir/texturedir)."""
    mo = PKG.fullmatch(value.strip())
    if mo is not None:
        return _expand(mo, path)
    p = Path(value)
    if p.is_absolute():
        return value
    slash = "/" if folder else ""
    if path.parent != top and (path.parent / p).exists():
        return str((path.parent / p).resolve()) + slash
    if folder or include:
        return str(top / p) + slash
    return value


def load_mjspec(path: Path) -> mujoco.MjSpec:
    """An MjSpec of the MJCF at ``path`` (includes and ``pkg://`` paths resolved, :func:`mjcf_text`)."""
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

