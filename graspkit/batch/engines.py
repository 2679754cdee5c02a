"""Where batch chunks run: a local process pool (the default, no server) or a Ray cluster.

Both give the scheduler (:mod:`graspkit.batch.run`) the same small interface: ``submit`` a
chunk, ``wait`` for some to finish, take a ``result`` (which raises :class:`WorkerLost` when the
worker died under it: killed, out of memory), ``ping`` for the round trip of an empty call, and
``close``. Each worker is an :class:`~graspkit.batch.worker.Analyzer` that compiles each spec's
analysis model once.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import os
import signal
import statistics
import sys
import tempfile
import time
from concurrent.futures.process import BrokenProcessPool

from .._process import die_with_parent, start_reaper
from ..errors import InputError
from ..sim.parallel import check_workers
from .worker import Analyzer, Chunk

__all__ = ["LocalEngine", "RayEngine", "WorkerLost", "ENGINES", "make_engine"]

ENGINES = ("local", "ray")
_WORKER: dict = {}


class WorkerLost(Exception):
    """The worker running a chunk died before it answered."""


def _init(quality: bool, budget: float) -> None:
    die_with_parent()  # a driver killed outright (SIGKILL) takes its workers along
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's to handle: it keeps the rows
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the driver's handler, inherited through fork: a worker ends
    _WORKER["analyzer"] = Analyzer(quality, budget)


def _analyze(chunk: Chunk | None):
    return _WORKER["analyzer"].ping() if chunk is None else _WORKER["analyzer"].analyze(chunk)


class LocalEngine:
    """``workers`` processes on this machine (``concurrent.futures``); a dead worker breaks the
    pool, which is started anew (the scheduler re-runs what was lost)."""

    name = "local"

    def __init__(self, workers: int, *, quality: bool, budget: float):
        self.workers, self._args = workers, (quality, budget)
        self.slots = 2 * workers  # chunks in flight: a worker never waits for the driver
        self._pool = self._start()

    def _start(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(max_workers=self.workers, initializer=_init, initargs=self._args)

    def submit(self, chunk: Chunk):
        return self._pool.submit(_analyze, chunk)

    def wait(self, handles, timeout: float) -> list:
        return list(cf.wait(handles, timeout=timeout, return_when=cf.FIRST_COMPLETED).done)

    def result(self, handle) -> list[dict]:
        try:
            return handle.result()
        except BrokenProcessPool as exc:
            self._restart()
            raise WorkerLost(f"a worker process died ({exc})") from None

    def _restart(self) -> None:
        if getattr(self._pool, "_broken", False):
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._start()

    def ping(self, times: int = 5) -> float:
        for f in [self.submit(None) for _ in range(self.workers)]:
            f.result()  # the workers start (not counted)
        rounds = []
        for _ in range(times):
            t = time.perf_counter()
            self.submit(None).result()
            rounds.append(time.perf_counter() - t)
        return statistics.median(rounds)

    def close(self, *, cancel: bool = False) -> None:
        workers = list((getattr(self._pool, "_processes", None) or {}).values())
        if cancel:  # Ctrl-C: what is in flight is dropped, its workers killed now (the pool then sees them gone)
            for p in workers:
                p.kill()
            for p in workers:
                p.join(timeout=5)
        self._pool.shutdown(wait=not cancel, cancel_futures=cancel)


class RayEngine:
    """One :class:`Analyzer` actor per worker on a Ray cluster: ``address`` joins a running one
    (``ray start --head``), else Ray starts a local one for this run. A dead actor is replaced.
    The specs and MJCF files must be readable at the same paths on every node."""

    name = "ray"

    def __init__(self, workers: int | None, *, quality: bool, budget: float, address: str | None = None):
        try:
            import ray
        except ModuleNotFoundError:
            raise InputError("--engine ray needs Ray (pip install 'graspkit[cluster]')") from None
        self.ray = ray
        if address is not None and address != "auto":
            _reachable(address)
        self._owns = not ray.is_initialized()  # a caller's own ray.init is left running at close
        # a cluster of this run's own dies with it, SIGKILL included (Ray's agents would outlive it)
        self._reaper = start_reaper() if self._owns and address is None else None
        try:
            with _quiet_stderr():  # Ray's C++ INFO lines (e.g. a new auth token) stay out of graspkit's output
                env = {k: v for k, v in os.environ.items() if k in ("GRASPKIT_ALLOW_CODE", "MUJOCO_GL")}
                # no --address: a cluster of this run's own, never one Ray finds on the machine (another
                # user's or environment's, or RAY_ADDRESS)
                ray.init(address="local" if address is None else address,
                         num_cpus=workers if address is None else None, include_dashboard=False,
                         logging_level=logging.WARNING, log_to_driver=False, ignore_reinit_error=True,
                         runtime_env={"env_vars": env} if env else None)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            self._stop_reaper()
            raise InputError(f"--address {address}: could not join a Ray cluster there ({str(exc).splitlines()[0]}); "
                             "start one with 'ray start --head'") from None
        cpus = int(ray.cluster_resources().get("CPU", 1))
        if workers is not None and workers > 4 * cpus:
            if self._owns:
                ray.shutdown()
            self._stop_reaper()
            raise InputError(f"--workers {workers}: the Ray cluster at {address} has {cpus} CPUs; expected a whole "
                             f"number from 1 to {4 * cpus}")
        self.workers = workers or cpus
        self._cls = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(Analyzer)
        self._args = (quality, budget)
        self._actors = [self._cls.remote(*self._args) for _ in range(self.workers)]
        self._load = {a: 0 for a in self._actors}
        self._owner: dict = {}
        self.slots = 2 * self.workers

    def submit(self, chunk: Chunk):
        actor = min(self._actors, key=self._load.__getitem__)
        ref = actor.analyze.remote(chunk)
        self._owner[ref] = actor
        self._load[actor] += 1
        return ref

    def wait(self, handles, timeout: float) -> list:
        ready, _ = self.ray.wait(list(handles), num_returns=1, timeout=timeout)
        if ready:
            ready, _ = self.ray.wait(list(handles), num_returns=len(handles), timeout=0)
        return ready

    def result(self, handle) -> list[dict]:
        actor = self._owner.pop(handle)
        if actor in self._load:  # not when it died and was replaced under another of its chunks
            self._load[actor] -= 1
        try:
            return self.ray.get(handle)
        except self.ray.exceptions.RayActorError as exc:
            self._replace(actor)
            raise WorkerLost(f"a Ray actor died ({str(exc).splitlines()[0]})") from None

    def _replace(self, actor) -> None:
        if actor in self._load:
            i = self._actors.index(actor)
            del self._load[actor]
            self.ray.kill(actor)
            self._actors[i] = self._cls.remote(*self._args)
            self._load[self._actors[i]] = 0

    def ping(self, times: int = 5) -> float:
        self.ray.get([a.ping.remote() for a in self._actors])  # the actors start (not counted)
        rounds = []
        for _ in range(times):
            t = time.perf_counter()
            self.ray.get(self._actors[0].ping.remote())
            rounds.append(time.perf_counter() - t)
        return statistics.median(rounds)

    def close(self, *, cancel: bool = False) -> None:
        """Stop the actors (with ``cancel``, what they are running is dropped) and leave the cluster."""
        for actor in self._actors:
            self.ray.kill(actor)
        if self._owns:
            self.ray.shutdown()
        self._stop_reaper()

    def _stop_reaper(self) -> None:
        if self._reaper is not None:
            self._reaper.terminate()
            self._reaper.wait()
            self._reaper = None


def _reachable(address: str, timeout: float = 5.0) -> None:
    """A quick look at HOST:PORT before Ray, which retries an unreachable address for minutes and
    waits without end (Ctrl-C ignored) on a port where something else listens. Ray's head speaks
    gRPC, so it answers HTTP/2's connection preface with a SETTINGS frame; anything else is refused."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise InputError(f"--address {address!r}: expected HOST:PORT of a Ray cluster's head (e.g. 127.0.0.1:6379), or auto")
    hint = "start a cluster with 'ray start --head' and give the address it prints"
    try:
        with socket.create_connection((host, int(port)), timeout=timeout) as sock:
            sock.settimeout(timeout)
            sock.sendall(_HTTP2_PREFACE + _HTTP2_EMPTY_SETTINGS)
            head = sock.recv(9)
    except socket.timeout:
        raise InputError(f"--address {address}: something listens there but does not answer as a Ray head "
                         f"within {timeout:g} s; {hint}") from None
    except OSError as exc:
        raise InputError(f"--address {address}: nothing answers there ({exc.strerror or exc}); {hint}") from None
    if len(head) < 9 or head[3] != 0x04:  # an HTTP/2 frame header of type SETTINGS
        raise InputError(f"--address {address}: what answers there is not a Ray head (it does not speak gRPC); {hint}")


_HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n"
_HTTP2_EMPTY_SETTINGS = b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"  # length 0, type 4, no flags, stream 0


@contextlib.contextmanager
def _quiet_stderr():
    """File descriptor 2 into a temporary file for the block; what it caught is shown if the block fails."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            yield
        except BaseException:
            os.dup2(saved, 2)
            caught.seek(0)
            sys.stderr.write(caught.read().decode(errors="replace"))
            raise
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def make_engine(name: str, workers: int | None, *, quality: bool, budget: float, address: str | None = None):
    if name not in ENGINES:
        raise InputError(f"--engine {name!r} is unknown; expected one of {', '.join(ENGINES)}")
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    if name == "local" or address is None:  # processes on this machine: at most 4 per core
        check_workers(workers)
    if name == "local":
        if address is not None:
            raise InputError("--address is for --engine ray (the local engine runs on this machine)")
        return LocalEngine(workers or max(1, os.cpu_count() or 1), quality=quality, budget=budget)
    return RayEngine(workers, quality=quality, budget=budget, address=address)
