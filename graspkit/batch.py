"""Many grasps: one spec, many configurations, analyzed in parallel over local processes.

``CONFIGS.npz`` holds ``qpos``, an array (N, nq) of the MJCF's configurations (e.g. perturbations
of the reference, or a set of grasps). Each row replaces the spec's reference: contacts are
detected there, the preload measured (or taken from the spec when it gives one per contact), and
the whole analysis runs. Per configuration the results hold the contact count, the FGM's shape
and rank, the condition number of Phi_d*, every subspace dimension, and the grasp compliance
(NaN where a configuration has no canonical form); ``error`` says why a configuration failed
(no contact, ...). Written as ``.npz`` or ``.parquet`` (pyarrow).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .errors import GraspkitError, InputError, MatrixFileError

__all__ = ["run_batch", "write_results", "read_configs"]

_STATE: dict = {}


def read_configs(path: str | Path) -> np.ndarray:
    path = Path(path)
    if path.suffix != ".npz" or not path.is_file():
        raise MatrixFileError(f"{path}: expected an .npz file holding qpos (N x nq)")
    try:
        with np.load(path, allow_pickle=False) as data:
            if "qpos" not in data.files:
                raise MatrixFileError(f"{path}: no array 'qpos' (found: {', '.join(data.files) or 'none'})")
            raw = data["qpos"]
            if raw.dtype.kind not in "biuf":
                raise MatrixFileError(f"{path}: qpos has dtype {raw.dtype}; expected real numbers (N x nq)")
            qpos = np.asarray(raw, dtype=float)
    except (ValueError, OSError) as exc:
        raise MatrixFileError(f"{path}: not a readable .npz archive ({exc})") from None
    if qpos.ndim != 2 or qpos.shape[0] == 0:
        raise MatrixFileError(f"{path}: qpos has shape {qpos.shape}; expected (N, nq) with N >= 1")
    return qpos


def _init(spec_path: str) -> None:
    from ._threads import limit_process
    from .scene.mjcf import compile_mjcf
    from .scene.spec import load_spec

    limit_process()  # a worker of graspkit's own: one BLAS thread for its lifetime (no oversubscription)

    spec = load_spec(spec_path)
    _STATE["spec"], _STATE["model"] = spec, compile_mjcf(spec.mjcf)


def _one(args: tuple[int, np.ndarray]) -> dict:
    from .analysis import analyze
    from .scene.grasp import load_grasp

    index, qpos = args
    out: dict = {"index": index, "error": ""}
    try:
        grasp = load_grasp(_STATE["spec"], qpos=qpos, model=_STATE["model"])
        result = analyze(grasp.model)
        dec, cf = result.decomposition, result.canonical
        out.update(contacts=len(grasp.contacts), fgm_rows=result.fgm.shape[0], fgm_cols=result.fgm.shape[1],
                   rank=dec.rank, condition_number=cf.condition_number, solution_space_dim=dec.solution_space_dim,
                   grasp_compliance=cf.grasp_compliance.ravel().tolist(),
                   **{f"dim_{name}": s.dim for name, s in dec.subspaces.items()})
    except GraspkitError as exc:
        out["error"] = str(exc).splitlines()[0]
    return out


def run_batch(spec_path: str | Path, qpos: np.ndarray, *, workers: int | None = None,
              progress: Callable[[str], None] | None = None) -> tuple[list[dict], float]:
    """Analyze every row of ``qpos``; returns (results in input order, grasps per second)."""
    workers = workers or max(1, min(os.cpu_count() or 1, len(qpos)))
    if workers < 1:
        raise InputError(f"workers must be at least 1, got {workers}")
    start, results, last = time.perf_counter(), [], 0.0
    jobs = list(enumerate(qpos))
    with ProcessPoolExecutor(max_workers=workers, initializer=_init, initargs=(str(spec_path),)) as pool:
        for k, res in enumerate(pool.map(_one, jobs, chunksize=max(1, len(jobs) // (8 * workers)))):
            results.append(res)
            now = time.perf_counter()
            if progress is not None and (now - last > 1.0 or k + 1 == len(jobs)):
                rate = (k + 1) / (now - start)
                bar = "#" * int(30 * (k + 1) / len(jobs))
                progress(f"[{bar:30s}] {k + 1}/{len(jobs)} grasps, {rate:.1f} grasps/s")
                last = now
    elapsed = time.perf_counter() - start
    return results, len(jobs) / elapsed


def write_results(path: str | Path, results: list[dict], *, force: bool = False) -> Path:
    path = Path(path)
    if path.suffix not in (".npz", ".parquet"):
        raise InputError(f"{path}: results are written as .npz or .parquet")
    if path.exists() and not force:
        raise InputError(f"{path} exists; refusing to overwrite it (pass --force)")
    keys = sorted({k for r in results for k in r})
    columns = {}
    for key in keys:
        values = [r.get(key) for r in results]
        if key == "error":
            columns[key] = np.array([v or "" for v in values])
        elif key == "grasp_compliance":
            width = max((len(v) for v in values if v), default=0)
            columns[key] = np.array([v if v else [np.nan] * width for v in values], dtype=float)
        else:
            columns[key] = np.array([np.nan if v is None else v for v in values], dtype=float)
    if path.suffix == ".npz":
        np.savez(path, **columns)
    else:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({k: (list(v) if v.ndim > 1 else v) for k, v in columns.items()})
        pq.write_table(table, path)
    return path
