"""Wall-clock budgets for code that may not return (a user's function, a batch row).

``wall_budget(seconds)`` raises :class:`BudgetExceeded` in the block when the time is up, by
SIGALRM; it nests (an inner budget never extends an outer one, and the outer one resumes with
what is left). Only the main thread gets signals: elsewhere the block runs unbudgeted.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time

__all__ = ["BudgetExceeded", "wall_budget"]


class BudgetExceeded(Exception):
    """The block ran out of its wall-clock budget."""


def _raise(signum, frame):
    raise BudgetExceeded


@contextlib.contextmanager
def wall_budget(seconds: float):
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "setitimer"):
        yield
        return
    outer_left, _ = signal.getitimer(signal.ITIMER_REAL)
    previous = signal.signal(signal.SIGALRM, _raise)
    start = time.monotonic()
    own = seconds if not outer_left else min(seconds, outer_left)
    signal.setitimer(signal.ITIMER_REAL, max(own, 1e-3))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        if outer_left:  # the outer budget goes on with what is left of it (at least a moment)
            signal.setitimer(signal.ITIMER_REAL, max(outer_left - (time.monotonic() - start), 1e-3))
