"""Independent replays run in parallel, one process per core.

A validation's replays (every case at every amplitude) do not depend on each other: each
worker process is a fork of the caller holding its own copy of the replay (MuJoCo model, data
and, in contacts and mujoco mode, its own baseline runs) and runs the inputs it is handed. The
results come back in the inputs' order, with what the workers' replays noted on the way (a
replay run again at a finer step, the resolution its baseline set). Workers ignore Ctrl-C (the
caller stops them) and end with the caller's pool; where processes cannot be forked the
replays run one after the other.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Sequence

import numpy as np

from .._threads import one_blas_thread
from .._process import die_with_parent
from .._progress import Step
from ..errors import InputError, SimulationError

__all__ = ["run_replays", "available_cores", "check_workers"]

_REPLAY = None  # the worker's copy of the replay (set by the fork)


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def check_workers(workers: int | None) -> None:
    """Refuse a worker count outside 1 .. 4 x the cores (None: every core)."""
    if workers is not None and not 1 <= workers <= 4 * available_cores():
        raise InputError(f"--workers {workers}: expected a whole number from 1 to {4 * available_cores()} "
                         f"(this machine has {available_cores()} cores)")


def run_replays(replay, inputs: Sequence[tuple[np.ndarray, np.ndarray]], *, workers: int | None = None,
                labels: Sequence[str] | None = None, progress: Callable[[str], None] | None = None) -> list:
    """``replay.run(dw=, dref=)`` for every (dw, dref) of ``inputs``, on ``workers`` processes
    (default: every core; 1 runs them here). Returns the :class:`~graspkit.sim.settle.Replay`
    results in order, a :class:`~graspkit.errors.SimulationError` in place of a replay that did
    not finish; the workers' notes and resolution are merged into ``replay``."""
    n = len(inputs)
    workers = min(available_cores() if workers is None else int(workers), n)
    labels = list(labels) if labels is not None else [f"replay {k + 1}" for k in range(n)]
    if workers <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        out = []
        for k, (dw, dref) in enumerate(inputs):
            if progress is not None:
                progress(Step(f"[{k + 1}/{n}] {labels[k]}", k, n, labels[k]))
            try:
                out.append(replay.run(dw=dw, dref=dref, progress=progress))
            except SimulationError as exc:
                out.append(exc)
        return out
    prepare = getattr(replay, "prepare", None)
    if prepare is not None:  # what every run shares (contacts mode's baseline), once, before the fork
        prepare(progress)
    if progress is not None:
        progress(f"{n} replays on {workers} processes")
    global _REPLAY
    _REPLAY = replay
    results: list = [None] * n
    start = time.perf_counter()
    try:
        with multiprocessing.get_context("fork").Pool(workers, initializer=_ignore_interrupts) as pool:
            for done, (k, result, notes, resolution) in enumerate(
                    pool.imap_unordered(_run, [(k, dw, dref) for k, (dw, dref) in enumerate(inputs)]), 1):
                results[k] = result
                _merge(replay, notes, resolution)
                if progress is not None:
                    elapsed = time.perf_counter() - start
                    progress(Step(f"[{done}/{n}] {labels[k]} done ({elapsed:.0f} s, about {elapsed / done * (n - done):.0f} s "
                                  "left)", done, n, f"{labels[k]} done"))
    finally:
        _REPLAY = None
    return results


def _ignore_interrupts() -> None:
    die_with_parent()  # a driver killed outright (SIGKILL) takes its workers along
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run(job):
    k, dw, dref = job
    with one_blas_thread():
        try:
            result = _REPLAY.run(dw=dw, dref=dref)
        except SimulationError as exc:  # the caller reports it beside the others
            result = exc
    return k, result, list(getattr(_REPLAY, "notes", ())), dict(getattr(_REPLAY, "resolution", {}) or {})


def _merge(replay, notes: list, resolution: dict) -> None:
    own = getattr(replay, "notes", None)
    if own is not None:
        own.extend(n for n in notes if n not in own)
    if resolution and hasattr(replay, "resolution"):
        for key, value in resolution.items():
            replay.resolution[key] = max(replay.resolution.get(key, 0.0), value)
