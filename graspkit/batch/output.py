"""Batch results: one row per grasp, streamed to Parquet as chunks finish, or kept for ``.npz``.

The columns (:func:`schema`):

| column | type | meaning |
|---|---|---|
| ``spec`` | string | the spec, by its path relative to the batch input |
| ``config`` | int64 | the row's index in the spec's configurations |
| ``contacts`` | int32 | contacts detected |
| ``fgm_rows``, ``fgm_cols``, ``rank`` | int32 | the FGM's shape and rank |
| ``condition_number`` | float64 | cond(Phi_d*) of the canonical form |
| ``solution_space_dim`` | int32 | dimension of the FGM's null space |
| ``dim_<subspace>`` | int32 | each subspace of Sec. 4 (internal, pure_squeeze, ...) |
| ``grasp_compliance`` | list<float64> | the grasp compliance matrix, row-major (#w x #w) |
| ``quality_*``, ``gws_*``, ``force_closure``, ``class_*`` | float64 / bool | with ``--quality``: SynGrasp's indices, the grasp wrench space, SoftGrasp's classes |
| ``error`` | string | why the row failed; empty when it did not |
| ``seconds`` | float64 | the row's analysis time in its worker |
| ``worker`` | string | host:pid of the worker that analyzed it |

A failed row has nulls (NaN in ``.npz``) in every result column. Parquet rows are in the order
they finished; ``(spec, config)`` identifies a row. Nothing is written to the output path until
the run ends (or is interrupted): the rows go to the run's journal beside it
(:mod:`graspkit.batch.journal`), from which the results file is written then; a resumed run copies
the rows it keeps first. A run killed outright leaves its journal, whose rows ``--resume`` keeps.
"""

from __future__ import annotations

import time
from dataclasses import fields
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.atomic import atomic_path, check_writable
from .fingerprint import check_resumable
from .journal import Journal, check_journals, read_journal

__all__ = ["schema_columns", "ResultWriter", "read_done", "read_kept", "OUTPUT_SUFFIXES"]

OUTPUT_SUFFIXES = (".parquet", ".npz")


def schema_columns(quality: bool) -> list[tuple[str, str]]:
    """(name, type) of every column, in order; types are pyarrow's names."""
    from ..algebra.decomposition import TASKS
    from ..quality.classification import CLASSES
    from ..quality.indices import QualityIndices

    cols = [("spec", "string"), ("config", "int64"), ("contacts", "int32"), ("fgm_rows", "int32"),
            ("fgm_cols", "int32"), ("rank", "int32"), ("condition_number", "float64"), ("solution_space_dim", "int32")]
    cols += [(f"dim_{s}", "int32") for s in TASKS]
    cols += [("grasp_compliance", "list<float64>")]
    if quality:
        cols += [(f"quality_{f.name}", "float64") for f in fields(QualityIndices)]
        cols += [("gws_epsilon", "float64"), ("gws_volume", "float64"), ("force_closure", "bool")]
        cols += [(f"class_{c}", "bool") for c in CLASSES]
    return cols + [("error", "string"), ("seconds", "float64"), ("worker", "string")]


def _arrow_schema(quality: bool):
    import pyarrow as pa

    kinds = {"string": pa.string(), "int64": pa.int64(), "int32": pa.int32(), "float64": pa.float64(),
             "bool": pa.bool_(), "list<float64>": pa.list_(pa.float64())}
    return pa.schema([(name, kinds[t]) for name, t in schema_columns(quality)])


def check_output(path: str | Path, *, force: bool, resume: bool) -> tuple[Path, list[Path]]:
    """Refuse a results path before any work: its suffix, its folder, an existing file, another
    run writing it, a killed run's rows without --resume or --force. The path and the killed runs'
    journals."""
    path = Path(path)
    if path.suffix not in OUTPUT_SUFFIXES:
        raise InputError(f"{path}: results are written as {' or '.join(OUTPUT_SUFFIXES)}; got {path.suffix or 'no suffix'!r}")
    check_writable(path)
    if force and resume:
        raise InputError("--force and --resume contradict each other: --force starts over, --resume keeps the rows")
    if path.exists() and not (force or resume):
        raise InputError(f"{path} exists; refusing to overwrite it (--resume continues it, --force starts over)")
    if path.suffix == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ModuleNotFoundError:
            raise InputError(f"{path}: writing Parquet needs pyarrow (pip install pyarrow), or write .npz") from None
    return path, check_journals(path, force=force, resume=resume)


def read_done(path: Path, quality: bool, prints: dict[str, str] | None = None) -> list[dict]:
    """The rows of an earlier run's results (for ``--resume``), checked against this run's columns
    and, with ``prints``, its fingerprints (:mod:`graspkit.batch.fingerprint`)."""
    import zipfile

    from .fingerprint import METADATA_KEY

    if not path.exists():
        return []
    names = [n for n, _ in schema_columns(quality)]
    stored = None
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(path)
        except Exception as exc:
            raise InputError(f"{path}: cannot resume: not a readable Parquet file ({str(exc).splitlines()[0]})") from None
        found = table.column_names
        meta = table.schema.metadata or {}
        stored = meta.get(METADATA_KEY.encode(), b"").decode() or None
        rows = table.to_pylist() if found == names and _typed(table.schema) else None
    else:
        try:
            with np.load(path, allow_pickle=False) as data:
                found = list(data.files)
                cols = {k: data[k] for k in found}
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
            raise InputError(f"{path}: cannot resume: not a readable .npz archive ({exc})") from None
        if METADATA_KEY in cols:
            stored = str(cols.pop(METADATA_KEY))
            found.remove(METADATA_KEY)
        rows = None
        if sorted(found) == sorted(names) and cols["config"].dtype.kind in "fiu" and cols["spec"].dtype.kind == "U":
            rows = [{k: _from_npz(k, cols[k][i]) for k in names} for i in range(len(cols["config"]))]
    if rows is None:
        raise InputError(f"{path}: cannot resume: its columns differ from this run's (written with{'out' if quality else ''} "
                         "--quality, or by another graspkit); use another output or --force")
    if prints is not None:
        check_resumable(path, stored, prints, rows)
    return rows


def read_kept(path: Path, quality: bool, prints: dict[str, str], journals: list[Path]) -> list[dict]:
    """The rows ``--resume`` keeps: the results file's and those in killed runs' ``journals``
    (each checked like the file), one per (spec, config)."""
    names = [n for n, _ in schema_columns(quality)]
    kept = {(r["spec"], r["config"]): r for r in read_done(path, quality, prints)}
    for journal in journals:
        rows, stored = read_journal(journal)
        if not rows:  # killed before its first group of rows
            continue
        if list(rows[0]) != names:
            raise InputError(f"{journal}: cannot resume: the killed run's columns differ from this run's (written "
                             f"with{'out' if quality else ''} --quality); use another output or --force")
        check_resumable(journal, stored, prints, rows)
        kept.update(((r["spec"], r["config"]), r) for r in rows)
    return list(kept.values())


def _typed(schema) -> bool:
    """The columns have this graspkit's types (a string config column is not a result file's)."""
    import pyarrow as pa

    return pa.types.is_integer(schema.field("config").type) and pa.types.is_string(schema.field("spec").type)


def _from_npz(key: str, value):
    if key in ("spec", "error", "worker"):
        return str(value)
    if key == "grasp_compliance":
        return None if np.all(np.isnan(value)) else [float(x) for x in value]
    return None if np.isnan(value) else value.item()


class ResultWriter:
    """Rows in, a results file out. The rows go to this run's :class:`~graspkit.batch.journal.Journal`
    in groups (every ``group_rows`` rows or ``group_seconds``); ``close`` writes the results file
    from it (Parquet row groups, or ``.npz``), puts it in place and removes the journal. The
    journals of killed runs (``stale``) are removed once the kept rows are in this run's."""

    def __init__(self, path: Path, *, quality: bool, keep: list[dict] = (), group_rows: int = 1024,
                 group_seconds: float = 10.0, fingerprint: str | None = None, stale: list[Path] = ()):
        self.path, self.quality, self.fingerprint = Path(path), quality, fingerprint
        self.names = [n for n, _ in schema_columns(quality)]
        self.rows: list[dict] = []
        self.count = 0
        self.group_rows, self.group_seconds = group_rows, group_seconds
        check_writable(self.path)
        schema = _arrow_schema(quality)
        if fingerprint is not None:
            from .fingerprint import METADATA_KEY

            schema = schema.with_metadata({METADATA_KEY: fingerprint})
        self._journal = Journal(self.path, schema)
        self._last = time.monotonic()
        self.add(list(keep))
        self.flush()
        for journal in stale:  # their rows are in this run's journal now (--resume), or dropped (--force)
            journal.unlink(missing_ok=True)

    def add(self, rows: list[dict]) -> None:
        self.rows.extend({k: r.get(k) for k in self.names} for r in rows)
        self.count += len(rows)
        if len(self.rows) >= self.group_rows or time.monotonic() - self._last > self.group_seconds:
            self.flush()

    def flush(self) -> None:
        if self.rows:
            self._journal.write(self.rows)
        self.rows, self._last = [], time.monotonic()

    def close(self) -> Path:
        """Write the results file from the journal and put it at its path (also after an
        interruption: what is done stays). Should that fail, the journal stays for ``--resume``."""
        self.flush()
        with atomic_path(self.path) as tmp:
            batches = self._journal.batches()
            if self.path.suffix == ".parquet":
                import pyarrow.parquet as pq

                with pq.ParquetWriter(tmp, batches.schema) as out:
                    for batch in batches:
                        out.write_batch(batch)
            else:
                _write_npz(tmp, batches.read_all().to_pylist(), self.names, self.fingerprint)
        self._journal.remove()
        return self.path


def _write_npz(path: Path, rows: list[dict], names: list[str], fingerprint: str | None = None) -> None:
    rows = sorted(rows, key=lambda r: (r["spec"], r["config"]))
    cols = {}
    for key in names:
        values = [r.get(key) for r in rows]
        if key in ("spec", "error", "worker"):
            cols[key] = np.array([v or "" for v in values], dtype=str)
        elif key == "grasp_compliance":
            width = max((len(v) for v in values if v), default=0)
            cols[key] = np.array([list(v or []) + [np.nan] * (width - len(v or [])) for v in values],
                                 dtype=float).reshape(len(rows), width)  # padded to the widest (planar 9, spatial 36)
        else:
            cols[key] = np.array([np.nan if v is None else v for v in values], dtype=float)
    if fingerprint is not None:
        from .fingerprint import METADATA_KEY

        cols[METADATA_KEY] = np.array(fingerprint)
    with open(path, "wb") as f:
        np.savez(f, **cols)
