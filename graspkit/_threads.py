"""One BLAS thread for graspkit's small dense linear algebra.

Multithreaded BLAS is slower on matrices of a few hundred entries, and in a process pool it
oversubscribes the cores. :func:`one_blas_thread` limits BLAS to one thread for the duration of
a graspkit call and restores the caller's setting afterwards (threadpoolctl); a batch worker, a
process of graspkit's own, limits itself for its lifetime (:func:`limit_process`).
"""

from __future__ import annotations

import contextlib
from functools import lru_cache

__all__ = ["one_blas_thread", "limit_process", "blas_threads"]


@lru_cache(maxsize=1)
def _controller():
    try:
        from threadpoolctl import ThreadpoolController
    except ModuleNotFoundError:  # pragma: no cover - a dependency; degrade to the caller's setting
        return None
    return ThreadpoolController()


_process_limited = False  # set by limit_process: the whole process runs on one BLAS thread


@contextlib.contextmanager
def one_blas_thread():
    """BLAS limited to one thread inside the block, the previous limits restored after it
    (nothing to do in a process that :func:`limit_process` limited for its lifetime)."""
    controller = None if _process_limited else _controller()
    if controller is None:
        yield
        return
    with controller.limit(limits=1, user_api="blas"):
        yield


def limit_process() -> None:
    """One BLAS thread for the rest of this process (graspkit's own workers)."""
    global _process_limited
    controller = _controller()
    if controller is not None:
        controller.limit(limits=1, user_api="blas")
        _process_limited = True


def blas_threads() -> list[dict]:
    """The loaded BLAS libraries and their thread counts, as threadpoolctl reports them."""
    controller = _controller()
    if controller is None:  # pragma: no cover
        return []
    return [{"library": i["internal_api"], "num_threads": i["num_threads"], "layer": i.get("threading_layer")}
            for i in controller.info() if i["user_api"] == "blas"]
