"""What graspkit's child processes share: they die with the process that started them."""

from __future__ import annotations

import os
import signal
import sys

__all__ = ["die_with_parent"]


def die_with_parent(sig: int = signal.SIGTERM) -> None:
    """In a child process (a pool worker, the viewer): on Linux, ask the kernel to send ``sig``
    when the parent dies, SIGKILL included (prctl PR_SET_PDEATHSIG), and end now if the parent is
    already gone; elsewhere nothing."""
    if not sys.platform.startswith("linux"):
        return
    parent = os.getppid()
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(sig))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before the request: nothing will tell us
        os.kill(os.getpid(), sig)
