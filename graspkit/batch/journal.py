"""A batch's journal: the rows of a run as they finish, so that a run killed outright (SIGKILL, a
machine's power) keeps them.

The journal is an Arrow IPC stream beside the results file, ``.<name>.<pid>.journal.arrows``: one
record batch per group of rows, each readable once written, so the rows of a killed run up to its
last whole batch can be read back. A run's own journal becomes its results file at the end and is
removed; a journal whose process is gone is a killed run's, which ``--resume`` continues and
``--force`` removes. A journal whose process is alive is a run writing the same output now.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from ..errors import InputError

__all__ = ["Journal", "journals", "read_journal", "check_journals"]

_SUFFIX = ".journal.arrows"


def _pattern(path: Path) -> re.Pattern:
    return re.compile(rf"^\.{re.escape(path.name)}\.(\d+){re.escape(_SUFFIX)}$")


def _locked(journal: Path) -> bool:
    """Whether a live run holds the journal: its writer keeps an exclusive lock on it, which the
    kernel drops when the process dies (SIGKILL included; a reused pid holds no lock)."""
    try:
        import fcntl
    except ModuleNotFoundError:  # no flock (Windows): a journal is taken for a killed run's
        return False
    try:
        with open(journal, "rb") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
            fcntl.flock(f, fcntl.LOCK_UN)
    except OSError:  # removed meanwhile: its run ended
        return False
    return False


def _lock(f) -> None:
    try:
        import fcntl
    except ModuleNotFoundError:
        return
    fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)


def journals(path: Path) -> tuple[list[Path], list[tuple[Path, int]]]:
    """The journals beside ``path``: those of killed runs, and (journal, pid) of runs alive."""
    pattern, dead, alive = _pattern(path), [], []
    for p in sorted(path.parent.glob(f".{path.name}.*{_SUFFIX}")):
        m = pattern.match(p.name)
        if m is None or not p.exists():
            continue
        if _locked(p):
            alive.append((p, int(m.group(1))))
        else:
            dead.append(p)
    return dead, alive


def read_journal(journal: Path) -> tuple[list[dict], str | None]:
    """The rows of a journal up to its last whole record batch, and its stored fingerprints."""
    import pyarrow as pa

    from .fingerprint import METADATA_KEY

    rows: list[dict] = []
    try:
        reader = pa.ipc.open_stream(pa.memory_map(str(journal)))
    except (pa.ArrowInvalid, OSError):  # killed before its schema was whole: no rows
        return rows, None
    meta = reader.schema.metadata or {}
    stored = meta.get(METADATA_KEY.encode(), b"").decode() or None
    while True:
        try:
            batch = reader.read_next_batch()
        except StopIteration:
            break
        except (pa.ArrowInvalid, OSError):  # the batch being written when the run was killed
            break
        rows.extend(batch.to_pylist())
    return rows, stored


def check_journals(path: Path, *, force: bool, resume: bool) -> list[Path]:
    """Refuse before any work where another run writes ``path`` now, or a killed run left rows
    and neither ``--resume`` nor ``--force`` says what to do with them; the killed runs' journals."""
    dead, alive = journals(path)
    if alive:
        journal, pid = alive[0]
        raise InputError(f"{path}: another graspkit run (process {pid}) is writing it now (its journal {journal.name}); "
                         "wait for it, or write another output")
    if dead and not (force or resume):
        n = sum(len(read_journal(j)[0]) for j in dead)
        raise InputError(f"{path}: a run that was killed left {n} finished rows in {dead[0].name}; "
                         "--resume continues from them, --force starts over")
    return dead


class Journal:
    """This run's journal of ``path``: ``write`` a list of row dicts as one record batch."""

    def __init__(self, path: Path, schema):
        import pyarrow as pa

        self.path = path.parent / f".{path.name}.{os.getpid()}{_SUFFIX}"
        self._pa, self.schema = pa, schema
        self._file = open(self.path, "wb")
        _lock(self._file)
        self._writer = pa.ipc.new_stream(self._file, schema)
        self._file.flush()

    def write(self, rows: list[dict]) -> None:
        pa = self._pa
        self._writer.write_batch(pa.RecordBatch.from_pylist(rows, schema=self.schema))
        self._file.flush()  # in the kernel's hands: a killed process's rows stay

    def batches(self):
        """Close the stream and read its batches back (to write the results file)."""
        self._writer.close()
        self._file.close()
        return self._pa.ipc.open_stream(self._pa.memory_map(str(self.path)))

    def remove(self) -> None:
        if not self._file.closed:
            self._writer.close()
            self._file.close()
        self.path.unlink(missing_ok=True)
