"""Batch inputs: which specs, and which configurations of each.

A batch reads one of

- a spec (``SPEC.toml``) and, optionally, its configurations file;
- a folder: every ``*.toml`` spec in it, each with the configurations file of the same stem
  beside it (``hand.toml`` with ``hand.npz``, ``hand.csv`` or ``hand.parquet``), or its reference
  alone (one row) when it has none;
- a list file (``.txt``): one spec per line, ``SPEC.toml [CONFIGS]``, paths relative to the list
  file, ``#`` starting a comment.

A configurations file holds one grasp per row:

- ``.npz``: ``qpos`` (N x nq, the MJCF's whole configuration) and/or ``object_pose`` (N x 7);
- ``.csv`` (a header line) or ``.parquet``: one column per MJCF joint to set, by joint name
  (hinge and slide joints; a Parquet list column ``qpos`` of nq values sets them all), and the
  object's pose as ``object.x, object.y, object.z, object.qw, object.qx, object.qy, object.qz``
  (world frame, quaternion w first).

What a row leaves out keeps the spec's reference value. The object pose sets the object's free
joint; an object on other joints takes its joints' columns instead.
"""

from __future__ import annotations

import csv
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import GraspkitError, InputError

__all__ = ["Entry", "SpecRows", "entries", "load_rows", "CONFIG_SUFFIXES", "POSE_COLUMNS"]

CONFIG_SUFFIXES = (".npz", ".csv", ".parquet")
POSE_COLUMNS = ("object.x", "object.y", "object.z", "object.qw", "object.qx", "object.qy", "object.qz")


@dataclass(frozen=True)
class Entry:
    """One spec of a batch: ``key`` names it in the results (its path relative to the input)."""

    key: str
    spec: Path
    configs: Path | None


@dataclass(frozen=True)
class SpecRows:
    """The configurations of one spec, as whole qpos rows of its MJCF."""

    entry: Entry
    qpos: np.ndarray  # (N, nq)


def entries(source: str | Path, configs: str | Path | None = None) -> list[Entry]:
    """The specs a batch input names (the module doc lists the forms)."""
    source = Path(source)
    if source.is_dir():
        if configs is not None:
            raise InputError(f"{source} is a folder: each spec's configurations are the file of its stem beside it "
                             f"({', '.join(CONFIG_SUFFIXES)}); drop {configs}")
        specs = sorted(source.glob("*.toml"))
        if not specs:
            raise InputError(f"{source}: no .toml spec in this folder")
        return [Entry(p.name, p, _beside(p)) for p in specs]
    if not source.is_file():
        raise InputError(f"{source}: no such file or folder; expected a spec (.toml), a folder of specs or a list file (.txt)")
    if source.suffix == ".toml":
        return [Entry(source.name, source, Path(configs) if configs is not None else None)]
    if source.suffix == ".txt":
        if configs is not None:
            raise InputError(f"{source} is a list file: give each spec's configurations on its line; drop {configs}")
        return _list_file(source)
    raise InputError(f"{source}: unknown batch input {source.suffix or '(no suffix)'!r}; expected a spec (.toml), "
                     "a folder of specs or a list file (.txt)")


def _beside(spec: Path) -> Path | None:
    found = [spec.with_suffix(s) for s in CONFIG_SUFFIXES if spec.with_suffix(s).is_file()]
    if len(found) > 1:
        raise InputError(f"{spec}: more than one configurations file beside it ({', '.join(p.name for p in found)}); keep one")
    return found[0] if found else None


def _list_file(path: Path) -> list[Entry]:
    out, seen = [], set()
    for n, line in enumerate(path.read_text().splitlines(), 1):
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        if len(words) > 2 or not words[0].endswith(".toml"):
            raise InputError(f"{path}:{n}: expected 'SPEC.toml [CONFIGS]', got {line.strip()!r}")
        spec = path.parent / words[0]
        if not spec.is_file():
            raise InputError(f"{path}:{n}: {words[0]}: no such spec")
        if words[0] in seen:
            raise InputError(f"{path}:{n}: {words[0]} is listed twice (its rows would be analyzed twice)")
        seen.add(words[0])
        out.append(Entry(words[0], spec, path.parent / words[1] if len(words) == 2 else None))
    if not out:
        raise InputError(f"{path}: lists no spec")
    return out


def load_rows(entry: Entry, progress: Callable[[str], None] | None = None) -> SpecRows:
    """Check ``entry``'s spec and configurations and turn them into qpos rows (before any work:
    a bad input stops the batch here, with one line)."""
    from ..scene.mjcf import compile_mjcf
    from ..scene.scene import object_body, reference_qpos
    from ..scene.spec import load_spec

    spec = load_spec(entry.spec)
    m = compile_mjcf(spec.mjcf)
    obj = object_body(spec, m)
    if entry.configs is None:
        return SpecRows(entry, reference_qpos(spec, m, progress)[None, :])
    table = _read_table(entry.configs)
    try:
        return SpecRows(entry, _resolve(spec, m, obj, table, entry.configs, progress))
    except GraspkitError:
        raise
    except ValueError as exc:
        raise InputError(f"{entry.configs}: {exc}") from None


def _read_table(path: Path) -> dict[str, np.ndarray]:
    if path.suffix not in CONFIG_SUFFIXES or not path.is_file():
        raise InputError(f"{path}: expected a configurations file ({', '.join(CONFIG_SUFFIXES)})")
    if path.suffix == ".npz":
        from ..io.matrixfile import check_npz

        try:
            check_npz(path)
        except GraspkitError as exc:
            raise InputError(str(exc)) from None
        try:
            with np.load(path, allow_pickle=False) as data:
                table = {k: data[k] for k in data.files if k in ("qpos", "object_pose")}
                if not table:
                    raise InputError(f"{path}: no array 'qpos' or 'object_pose' (found: {', '.join(data.files) or 'none'})")
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
            raise InputError(f"{path}: not a readable .npz archive ({str(exc).splitlines()[0]})") from None
        for name, col in table.items():
            if col.dtype.kind == "b":
                raise InputError(f"{path}: array {name!r} holds booleans; expected numbers (joint values, object pose)")
        return table
    if path.suffix == ".csv":
        return _read_csv(path)
    try:
        import pyarrow.parquet as pq
    except ModuleNotFoundError:
        raise InputError(f"{path}: reading Parquet needs pyarrow (pip install pyarrow)") from None
    try:
        t = pq.read_table(path)
    except Exception as exc:  # pyarrow's own errors: one line
        raise InputError(f"{path}: not a readable Parquet file ({str(exc).splitlines()[0]})") from None
    import pyarrow as pa

    out = {}
    names = t.column_names
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputError(f"{path}: column(s) {', '.join(twice)} appear more than once; expected one column per name")
    for name in names:
        col = t.column(name)
        if not (pa.types.is_integer(col.type) or pa.types.is_floating(col.type)):
            raise InputError(f"{path}: column {name!r} holds {col.type}; expected numbers (joint values, object pose)")
        try:
            out[name] = np.array(col.to_pylist(), dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{path}: column {name!r} holds {col.type}; expected numbers") from None
    return out


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if len(rows) < 2:
        raise InputError(f"{path}: expected a header line of joint names and at least one row")
    header = [h.strip() for h in rows[0]]
    twice = sorted({h for h in header if header.count(h) > 1})
    if twice:
        raise InputError(f"{path}: column(s) {', '.join(twice)} appear more than once in the header; expected one "
                         "column per joint")
    values = []
    for n, row in enumerate(rows[1:], 2):
        if not row:
            continue
        if len(row) != len(header):
            raise InputError(f"{path}:{n}: {len(row)} values for {len(header)} columns")
        try:
            values.append([float(x) for x in row])
        except ValueError:
            raise InputError(f"{path}:{n}: expected numbers, got {row}") from None
    data = np.array(values, dtype=float).reshape(-1, len(header))
    return {name: data[:, k] for k, name in enumerate(header)}


def _resolve(spec, m, obj: int, table: dict, path: Path, progress) -> np.ndarray:
    """Whole qpos rows from a table of named columns (module doc)."""
    import mujoco

    from ..scene.scene import reference_qpos

    for name, col in table.items():
        if col.dtype.kind not in "iuf":
            raise InputError(f"{path}: {name} has dtype {col.dtype}; expected real numbers")
    lengths = {name: len(col) for name, col in table.items()}
    if len(set(lengths.values())) > 1 or 0 in lengths.values():
        raise InputError(f"{path}: the columns have different or zero lengths ({lengths})")
    n = next(iter(lengths.values()))
    if "qpos" in table:
        qpos = np.asarray(table["qpos"], dtype=float)
        if qpos.ndim != 2 or qpos.shape[1] != m.nq:
            raise InputError(f"{path}: qpos has shape {qpos.shape}; expected (N, {m.nq}) (the MJCF's nq)")
        qpos = qpos.copy()
    else:
        qpos = np.tile(reference_qpos(spec, m, progress), (n, 1))
    joints = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j): j for j in range(m.njnt)}
    scalar = {name: j for name, j in joints.items() if name and m.jnt_type[j] in (2, 3)}  # slide, hinge
    clash = [c for c in POSE_COLUMNS if c in joints]
    if clash:
        raise InputError(f"{path}: {spec.mjcf.name} has joint(s) named {', '.join(clash)}, which read as the object pose; "
                         "rename them")
    pose = [c for c in POSE_COLUMNS if c in table]
    unknown = [c for c in table if c not in scalar and c not in POSE_COLUMNS and c not in ("qpos", "object_pose")]
    if unknown:
        raise InputError(f"{path}: column(s) {', '.join(unknown)} name no hinge or slide joint of {spec.mjcf.name}; "
                         f"expected joint names ({', '.join(scalar) or 'none'}), qpos, or the pose {', '.join(POSE_COLUMNS)}")
    for name, j in scalar.items():
        if name in table:
            qpos[:, m.jnt_qposadr[j]] = table[name]
    if pose and len(pose) != len(POSE_COLUMNS):
        raise InputError(f"{path}: the object pose needs all of {', '.join(POSE_COLUMNS)}; missing "
                         f"{', '.join(c for c in POSE_COLUMNS if c not in table)}")
    given = np.column_stack([table[c] for c in POSE_COLUMNS]) if pose else table.get("object_pose")
    if given is not None:
        _set_pose(spec, m, obj, qpos, np.asarray(given, dtype=float), path)
    return qpos


def _set_pose(spec, m, obj: int, qpos: np.ndarray, pose: np.ndarray, path: Path) -> None:
    free = [j for j in range(m.njnt) if m.jnt_bodyid[j] == obj and m.jnt_type[j] == 0]
    if not free:
        raise InputError(f"{path}: an object pose needs the object {spec.object!r} on a free joint; give its joints' "
                         "values as columns instead")
    if pose.ndim != 2 or pose.shape[1] != 7:
        raise InputError(f"{path}: object_pose has shape {pose.shape}; expected (N, 7): x, y, z, qw, qx, qy, qz")
    norms = np.linalg.norm(pose[:, 3:], axis=1)
    bad = np.flatnonzero(~np.isfinite(norms) | (np.abs(norms - 1.0) > 1e-3))
    if bad.size:
        raise InputError(f"{path}: row {int(bad[0])}: the object's quaternion has norm {norms[bad[0]]:.6g}; expected a unit quaternion")
    a = m.jnt_qposadr[free[0]]
    qpos[:, a : a + 3] = pose[:, :3]
    qpos[:, a + 3 : a + 7] = pose[:, 3:] / norms[:, None]
