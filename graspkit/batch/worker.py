"""What a batch worker does: analyze chunks of rows, one result row per grasp, whatever happens.

An :class:`Analyzer` lives as long as its worker process (a local pool process or a Ray actor).
It loads each spec once and compiles its analysis model once (a
:class:`~graspkit.scene.template.SceneTemplate`), then moves the object in place for every row.
Any exception in a row becomes that row's ``error``; a row gets ``budget`` seconds of wall clock
(where the worker runs in its main thread, which the alarm signal needs).
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass

import numpy as np

from .._budget import BudgetExceeded, wall_budget
from ..errors import GraspkitError

__all__ = ["Analyzer", "Chunk", "ROW_BUDGET", "result_columns"]

#: wall-clock seconds one row may take by default (a Shadow-hand row takes ~10 ms)
ROW_BUDGET = 60.0


@dataclass(frozen=True)
class Chunk:
    """Rows of one spec to analyze together: ``configs`` are the row indices in its configurations."""

    key: str
    spec: str
    configs: tuple[int, ...]
    qpos: np.ndarray  # (len(configs), nq)


class Analyzer:
    """A worker's state: one template per spec; ``analyze`` turns a chunk into result rows."""

    def __init__(self, quality: bool = False, budget: float = ROW_BUDGET):
        from .._threads import limit_process

        limit_process()  # one BLAS thread for the worker's lifetime (no oversubscription)
        self.quality, self.budget = quality, float(budget)
        self._specs: dict[str, tuple] = {}
        self.name = f"{socket.gethostname()}:{os.getpid()}"

    def ping(self) -> str:
        """The worker's name; the first call also imports the analysis (a worker's start-up)."""
        from .. import analysis  # noqa: F401
        from ..scene import grasp, template  # noqa: F401

        return self.name

    def analyze(self, chunk: Chunk) -> list[dict]:
        try:
            spec, template = self._template(chunk.spec)
        except Exception as exc:  # the spec fails in this worker: every row says why
            return [self._row_of(chunk.key, i, _message(exc), 0.0) for i in chunk.configs]
        return [self._row(spec, template, chunk.key, i, q) for i, q in zip(chunk.configs, chunk.qpos)]

    def _template(self, path: str):
        if path not in self._specs:
            from ..scene.spec import load_spec
            from ..scene.template import SceneTemplate

            spec = load_spec(path)
            self._specs[path] = (spec, SceneTemplate.build(spec))
        return self._specs[path]

    def _row_of(self, key, index, error, seconds) -> dict:
        """A result row's identity, its error (empty: none) and time; results are added to it."""
        return {"spec": key, "config": int(index), "error": error, "seconds": seconds, "worker": self.name}

    def _row(self, spec, template, key: str, index: int, qpos: np.ndarray) -> dict:
        from ..analysis import analyze
        from ..scene.grasp import load_grasp

        start = time.perf_counter()
        try:
            with wall_budget(self.budget):
                grasp = load_grasp(spec, qpos=qpos, template=template)
                result = analyze(grasp.model, quality=self.quality,
                                 cones=grasp.friction_cones() if self.quality else None)
        except BudgetExceeded:
            return self._row_of(key, index, f"took longer than the row budget of {self.budget:g} s (--row-budget)",
                                time.perf_counter() - start)
        except Exception as exc:
            return self._row_of(key, index, _message(exc), time.perf_counter() - start)
        out = self._row_of(key, index, "", time.perf_counter() - start)
        out.update(result_columns(grasp, result))
        return out


def result_columns(grasp, result) -> dict:
    """The result row of one analysis (the schema of :mod:`graspkit.batch.output`)."""
    dec, cf = result.decomposition, result.canonical
    out = dict(contacts=len(grasp.contacts), fgm_rows=result.fgm.shape[0], fgm_cols=result.fgm.shape[1],
               rank=dec.rank, condition_number=float(cf.condition_number), solution_space_dim=dec.solution_space_dim,
               grasp_compliance=[float(x) for x in np.ravel(cf.grasp_compliance)],
               **{f"dim_{name}": s.dim for name, s in dec.subspaces.items()})
    q = result.quality
    if q is not None:
        if q.indices is not None:
            out.update({f"quality_{k}": float(v) for k, v in q.indices.to_dict().items()})
        if q.gws is not None:
            out.update(gws_epsilon=float(q.gws.epsilon), gws_volume=float(q.gws.volume),
                       force_closure=bool(q.gws.force_closure))
        out.update({f"class_{k}": v for k, v in q.classification.flags().items()})
    return out


def _message(exc: BaseException) -> str:
    if isinstance(exc, GraspkitError):
        return str(exc).splitlines()[0]
    text = (str(exc).splitlines() or [""])[0]
    return f"{type(exc).__name__}: {text} (not a graspkit error: a fault in graspkit or in the spec's code)"
