"""What a batch's rows belong to: per spec, a hash of its spec file, its MJCF as graspkit compiles
it (includes resolved) and its configurations. A results file carries them in its metadata, and
``--resume`` keeps an earlier file's rows only where they match this run's."""

from __future__ import annotations

import hashlib
import json

import numpy as np

from ..errors import InputError

__all__ = ["fingerprints", "check_resumable", "METADATA_KEY"]

#: the key of the fingerprints in a Parquet file's schema metadata (and the name of the .npz array)
METADATA_KEY = "graspkit_fingerprints"


def _spec_hash(rows) -> str:
    from ..scene.mjcf import mjcf_text
    from ..scene.spec import load_spec

    h = hashlib.sha256()
    spec = rows.entry.spec
    h.update(spec.read_bytes())
    try:
        mjcf = load_spec(spec).mjcf
        h.update((mjcf_text(mjcf) or mjcf.read_text()).encode())
    except Exception:  # a spec that does not load fails its rows; its text and configurations still identify it
        pass
    q = np.ascontiguousarray(rows.qpos, dtype=float)
    h.update(str(q.shape).encode())
    h.update(q.tobytes())
    return h.hexdigest()


def fingerprints(specs) -> dict[str, str]:
    """{spec key: hash} of a batch's :class:`~graspkit.batch.dataset.SpecRows`."""
    return {rows.entry.key: _spec_hash(rows) for rows in specs}


def encode(prints: dict[str, str]) -> str:
    return json.dumps(prints, sort_keys=True)


def check_resumable(path, stored: str | None, prints: dict[str, str], rows: list[dict]) -> None:
    """Refuse to resume from ``path`` unless its rows are this run's: its stored fingerprints
    (``stored``, None for a file without them) match every spec it has rows of."""
    if stored is None:
        raise InputError(f"{path}: cannot resume: the file carries no graspkit fingerprint of its specs, MJCF and "
                         "configurations (written by another program or an older graspkit), so nothing shows its rows "
                         "are this run's; use another output or --force")
    try:
        theirs = json.loads(stored)
        if not isinstance(theirs, dict):
            raise ValueError
    except ValueError:
        raise InputError(f"{path}: cannot resume: its fingerprint metadata is not readable; use another output or --force") from None
    keys = sorted({r["spec"] for r in rows} | set(theirs))
    other = [k for k in keys if k not in prints]
    changed = [k for k in keys if k in prints and theirs.get(k) != prints[k]]
    if other or changed:
        why = []
        if other:
            why.append(f"rows of spec(s) not in this run: {', '.join(other[:5])}")
        if changed:
            why.append(f"spec(s) whose file, MJCF or configurations changed since: {', '.join(changed[:5])}")
        raise InputError(f"{path}: cannot resume: it holds {'; '.join(why)}; use another output or --force")
