"""Running a batch: check every input, hand chunks to an engine, stream the rows to the output.

Chunk size: the engine's round trip for an empty call is measured first; the first chunks hold
one row each, and once row times are known every chunk holds enough rows that the round trip
costs at most 2% of its work, which keeps the whole cost of a chunk under 10% (never so many that
the last chunks leave workers idle; ``chunk`` fixes it instead). Workers start and import the
analysis before the clock starts (``BatchReport.startup``). Faults: a chunk whose worker died is run again alone; alone, a chunk of
several rows is split into single rows, and a single row that kills its worker is recorded as
failed. Ctrl-C (or SIGTERM) stops the work at the next wait and writes every finished row.
"""

from __future__ import annotations

import contextlib
import math
import signal
import statistics
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._progress import Step
from ..errors import InputError
from .dataset import Entry, SpecRows, entries, load_rows
from .engines import WorkerLost, make_engine
from .fingerprint import encode, fingerprints
from .output import ResultWriter, check_output, read_kept
from .worker import ROW_BUDGET, Chunk

#: the longest --row-budget: a day (a budget is a bound, not a wish)
MAX_ROW_BUDGET = 86400.0

__all__ = ["run_batch", "BatchReport"]

#: the bare round trip may cost at most this share of a chunk's work: a chunk's real cost (pickling,
#: the engine's scheduling, its daemons' CPU) is a few round trips, and this keeps it under 10%
OVERHEAD_SHARE = 0.02


@dataclass
class BatchReport:
    """What a batch did. ``rows`` holds the results when no output file was given."""

    engine: str
    workers: int
    total: int
    done: int = 0
    failed: int = 0
    skipped: int = 0  # already in the output (--resume)
    interrupted: bool = False
    elapsed: float = 0.0
    overhead: float = 0.0  # round trip of an empty call [s]
    startup: float = 0.0  # the engine's start and its workers' imports [s] (not in elapsed)
    chunk_rows: list[int] = field(default_factory=list)
    row_seconds: float = float("nan")  # median analysis time of a row
    lost: int = 0  # chunks whose worker died
    output: Path | None = None
    rows: list[dict] = field(default_factory=list, repr=False)

    @property
    def rate(self) -> float:
        return self.done / self.elapsed if self.elapsed > 0 else 0.0

    def summary(self) -> str:
        k = statistics.median(self.chunk_rows) if self.chunk_rows else 0
        share = self.overhead / (k * self.row_seconds) if k and self.row_seconds > 0 else float("nan")
        return (f"{self.engine} engine, {self.workers} worker(s) started in {self.startup:.1f} s: chunks of {k:g} rows (median), "
                f"round trip {self.overhead * 1e3:.2f} ms per chunk = {share:.1%} of its work"
                + (f"; {self.lost} chunk(s) lost with their worker and run again" if self.lost else ""))


class _Rows:
    """The rows still to do, handed out in chunks of any size."""

    def __init__(self, specs: list[SpecRows], done: set):
        self.todo = deque()
        for s in specs:
            keep = [i for i in range(len(s.qpos)) if (s.entry.key, i) not in done]
            if keep:
                self.todo.append((s.entry, keep, s.qpos))
        self.left = sum(len(k) for _, k, _ in self.todo)

    def take(self, n: int) -> Chunk | None:
        if not self.todo:
            return None
        entry, keep, qpos = self.todo[0]
        head, rest = keep[:n], keep[n:]
        if rest:
            self.todo[0] = (entry, rest, qpos)
        else:
            self.todo.popleft()
        self.left -= len(head)
        return Chunk(entry.key, str(entry.spec), tuple(head), qpos[head])


def prepare(source, configs=None, progress=None) -> list[SpecRows]:
    """Every spec of the input and its rows, checked before any work."""
    if isinstance(configs, np.ndarray):
        spec = Path(source)
        rows = np.asarray(configs, dtype=float)
        if rows.ndim != 2 or rows.shape[0] == 0:
            raise InputError(f"configurations have shape {rows.shape}; expected (N, nq) with N >= 1")
        return [SpecRows(Entry(spec.name, spec, None), rows)]
    return [load_rows(e, progress) for e in entries(source, configs)]


def run_batch(source, configs=None, *, output: str | Path | None = None, engine: str = "local",
              workers: int | None = None, address: str | None = None, quality: bool = False,
              resume: bool = False, force: bool = False, chunk: int | None = None,
              row_budget: float = ROW_BUDGET, progress: Callable[[str], None] | None = None) -> BatchReport:
    """Analyze every configuration of ``source`` (a spec with ``configs``: a file or an (N, nq)
    array; a folder of specs; a list file; see :mod:`graspkit.batch.dataset`). With ``output``
    the rows stream to that file; without, they are returned in the report."""
    if chunk is not None and chunk < 1:
        raise InputError(f"--chunk must be at least 1, got {chunk}")
    if not 0 < row_budget <= MAX_ROW_BUDGET:
        raise InputError(f"--row-budget {row_budget:g}: expected positive seconds, at most {MAX_ROW_BUDGET:g} (a day)")
    path, stale = check_output(output, force=force, resume=resume) if output is not None else (None, [])
    specs = prepare(source, configs, progress)
    prints = fingerprints(specs) if path is not None else None
    keep = read_kept(path, quality, prints, stale) if (path is not None and resume) else []
    done = {(r["spec"], r["config"]) for r in keep}
    todo = _Rows(specs, done)
    report = BatchReport(engine, 0, todo.left + len(done), skipped=len(done), output=path)
    begin = time.perf_counter()
    eng = make_engine(engine, workers, quality=quality, budget=row_budget, address=address)
    report.workers = eng.workers
    writer = ResultWriter(path, quality=quality, keep=keep, fingerprint=encode(prints), stale=stale) if path is not None else None
    sink = writer.add if writer is not None else report.rows.extend
    start = time.perf_counter()
    try:
        with _stop_on_signals() as stop:
            report.overhead = eng.ping()
            start = time.perf_counter()
            report.startup = start - begin
            _schedule(eng, todo, sink, report, chunk, progress, start, stop)
    except KeyboardInterrupt:
        report.interrupted = True
        report.elapsed = time.perf_counter() - start
        eng.close(cancel=True)
    else:
        eng.close()
    finally:
        if writer is not None:
            writer.close()
    return report


@contextlib.contextmanager
def _stop_on_signals():
    """Ctrl-C and SIGTERM set an event that the scheduling loop looks at between waits: an
    interrupt raised anywhere else (inside the pool's locks) could leave the pool hung."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    saved = {sig: signal.signal(sig, lambda signum, frame: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)
    if stop.is_set():  # a signal during the ping, or after the last wait
        raise KeyboardInterrupt


def _schedule(eng, todo: _Rows, sink, report: BatchReport, fixed: int | None, progress, start: float,
              stop: threading.Event | None = None) -> None:
    inflight: dict = {}  # handle -> (chunk, ran alone)
    suspects: deque[Chunk] = deque()
    times: deque[float] = deque(maxlen=256)
    last = 0.0

    def record(rows):
        sink(rows)
        report.done += len(rows)
        report.failed += sum(1 for r in rows if r["error"])
        times.extend(r["seconds"] for r in rows if not r["error"])

    while todo.left or inflight or suspects:
        if stop is not None and stop.is_set():
            raise KeyboardInterrupt  # here, outside every lock of the engine
        if suspects:  # after a lost worker: one chunk at a time, so that a loss names its chunk
            if not inflight:
                c = suspects.popleft()
                inflight[eng.submit(c)] = (c, True)
        else:
            while todo.left and len(inflight) < eng.slots:
                c = todo.take(_size(fixed, times, report.overhead, todo.left, eng.workers))
                report.chunk_rows.append(len(c.configs))
                inflight[eng.submit(c)] = (c, False)
        for h in eng.wait(list(inflight), timeout=0.5):
            c, alone = inflight.pop(h)
            try:
                record(eng.result(h))
            except WorkerLost as exc:
                report.lost += 1
                if not alone:
                    suspects.append(c)
                elif len(c.configs) > 1:
                    suspects.extend(Chunk(c.key, c.spec, (i,), c.qpos[k : k + 1]) for k, i in enumerate(c.configs))
                else:
                    record([{"spec": c.key, "config": c.configs[0], "seconds": float("nan"), "worker": "",
                             "error": f"{exc}: this row killed its worker when run alone"}])
        now = time.perf_counter()
        if progress is not None and (now - last > 1.0 or not (todo.left or inflight or suspects)):
            progress(Step(_bar(report, now - start), report.done, report.total - report.skipped,
                          f"rows ({report.failed} failed)"))
            last = now
    report.elapsed = time.perf_counter() - start
    if times:
        report.row_seconds = statistics.median(times)


def _size(fixed: int | None, times, overhead: float, left: int, workers: int) -> int:
    if fixed is not None:
        return fixed
    if not times:
        return 1  # the first rows measure a row's time
    t = max(statistics.median(times), 1e-6)
    need = math.ceil(overhead / (OVERHEAD_SHARE * t))
    balance = max(1, left // (2 * workers))  # the last chunks still spread over the workers
    return int(max(1, min(need, balance, 4096)))


def _bar(r: BatchReport, elapsed: float) -> str:
    todo = r.total - r.skipped
    frac = r.done / todo if todo else 1.0
    rate = r.done / elapsed if elapsed > 0 else 0.0
    eta = (todo - r.done) / rate if rate > 0 else float("inf")
    bar = "#" * int(30 * frac)
    return (f"[{bar:30s}] {r.done}/{todo} rows ({r.failed} failed), {rate:.1f} grasps/s, "
            + (f"ETA {eta:.0f} s" if math.isfinite(eta) else "ETA -"))
