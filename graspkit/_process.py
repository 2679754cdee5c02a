"""What graspkit's child processes share: they die with the process that started them.

Run as a script (``python _process.py PID``) it is a reaper: it watches PID's process tree and,
when PID dies (SIGKILL included), kills what of that tree is left. Ray's local cluster needs it:
its raylet and GCS die with the driver, but the agents the raylet started outlive them."""

from __future__ import annotations

import os
import signal
import sys

__all__ = ["die_with_parent", "start_reaper"]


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


def start_reaper():
    """A reaper of this process' tree (Linux; elsewhere None): a small process that dies with
    this one and, when it does, kills every process this one started, grandchildren included,
    that is still alive. ``terminate()`` it after a clean shutdown."""
    if not sys.platform.startswith("linux"):
        return None
    import subprocess

    return subprocess.Popen([sys.executable, "-I", os.path.abspath(__file__), str(os.getpid())],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _stat(pid: int) -> tuple[int, int] | None:
    """(parent pid, start time) of a process, None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
    except OSError:
        return None
    return int(fields[1]), int(fields[19])  # ppid; starttime in clock ticks since boot


def _reap(root: int, period: float = 0.2) -> None:
    import time

    seen: dict[int, int] = {}  # pid -> start time, every descendant of root seen alive

    def kill_all(*_):
        for pid, start in seen.items():
            st = _stat(pid)
            if st is not None and st[1] == start:  # the same process, not a reused pid
                try:
                    os.kill(pid, signal.SIGKILL)
                except OSError:
                    pass
        os._exit(0)

    signal.signal(signal.SIGTERM, lambda *_: os._exit(0))  # terminate(): the parent cleaned up itself
    signal.signal(signal.SIGUSR1, kill_all)
    die_with_parent(signal.SIGUSR1)
    me = os.getpid()
    while True:
        procs = {}
        for name in os.listdir("/proc"):
            if name.isdigit() and int(name) != me and (st := _stat(int(name))) is not None:
                procs[int(name)] = st
        tree, grew = {root}, True
        while grew:
            new = {pid for pid, (ppid, _) in procs.items() if ppid in tree and pid not in tree}
            tree |= new
            grew = bool(new)
        for pid in tree - {root}:
            seen.setdefault(pid, procs[pid][1])
        if _stat(root) is None:
            kill_all()
        time.sleep(period)


if __name__ == "__main__":
    _reap(int(sys.argv[1]))
