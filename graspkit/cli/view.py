"""graspkit view: a recording opened in Rerun's viewer (native, or a web viewer on 127.0.0.1) that dies with graspkit."""

from __future__ import annotations

import os
import sys

from ..errors import InputError
from .common import progress


def add_parser(sub) -> None:
    p = sub.add_parser("view", help="open a recording in the Rerun viewer")
    p.add_argument("rrd", metavar="FILE.rrd")
    p.add_argument("--web", action="store_true", help="serve a web viewer on 127.0.0.1 instead of a native window")
    p.add_argument("--port", type=int, default=9090, help="web viewer HTTP port (default 9090)")
    p.add_argument("--grpc-port", type=int, default=9876, help="port of the recording server behind it (default 9876)")


def run(args) -> int:
    from pathlib import Path

    path = Path(args.rrd)
    if path.suffix != ".rrd" or not path.is_file():
        raise InputError(f"{path}: no such recording (a .rrd file written by graspkit validate --rrd or animate)")
    with open(path, "rb") as f:
        magic = f.read(4)
    if magic[:3] != b"RRF":  # every Rerun recording file starts with its magic, RRF0..RRF2
        raise InputError(f"{path}: not a Rerun recording (it does not start with Rerun's file magic 'RRF'); "
                         "expected a .rrd file written by graspkit validate --rrd, animate or steer --rrd")
    if not args.web and not os.environ.get("DISPLAY") and sys.platform.startswith("linux"):
        raise InputError("no display for a native viewer here; use --web to serve a web viewer on 127.0.0.1")
    if args.web:
        for option, port in (("--port", args.port), ("--grpc-port", args.grpc_port)):
            _check_port_free(port, option)
        # the page that shows the recording, not the viewer's empty welcome page
        progress(f"serving {path} at {viewer_url(args.port, args.grpc_port)} (Ctrl-C to stop)")
    env = dict(os.environ, RUST_LOG=os.environ.get("RUST_LOG", "warn"))  # the viewer's INFO lines stay out
    return run_viewer(view_command(str(path), web=args.web, port=args.port, grpc_port=args.grpc_port), env)


def view_command(path: str, *, web: bool, port: int = 9090, grpc_port: int = 9876) -> list[str]:
    """The ``rerun`` command that opens ``path``; with ``web``, a web viewer on 127.0.0.1:``port``
    fed by a recording server on 127.0.0.1:``grpc_port``."""
    cmd = [_rerun_binary() or sys.executable, *([] if _rerun_binary() else ["-m", "rerun"]), path]
    if web:
        cmd += ["--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(port), "--port", str(grpc_port)]
    return cmd


def _rerun_binary() -> str | None:
    """The viewer's executable, run directly so that it dies with graspkit (``python -m rerun``
    starts it as a child of its own, which outlives a killed parent); None: through Python."""
    import importlib.util

    spec = importlib.util.find_spec("rerun_cli")
    if os.environ.get("RERUN_CLI_PATH") or spec is None or not spec.origin or not sys.platform.startswith("linux"):
        return os.environ.get("RERUN_CLI_PATH") or None
    exe = os.path.join(os.path.dirname(spec.origin), "rerun")
    return exe if os.access(exe, os.X_OK) else None


def _check_port_free(port: int, option: str) -> None:
    import socket

    if not 0 < port < 65536:
        raise InputError(f"{option} {port}: expected a TCP port (1-65535)")
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            raise InputError(f"port {port} on 127.0.0.1 is in use (another viewer?); choose another with {option}") from None


def viewer_url(port: int, grpc_port: int) -> str:
    """The web viewer's address with the recording server named in it, so that the page opens
    on the recording."""
    return f"http://127.0.0.1:{port}/?url=rerun+http://127.0.0.1:{grpc_port}/proxy"


def run_viewer(command: list[str], env: dict) -> int:
    """Run the viewer in its own session and end it (its whole process group) on every way out:
    Ctrl-C, SIGTERM, SIGHUP, an error; on Linux it also dies with graspkit (SIGKILL included)."""
    import signal
    import subprocess

    from .._process import die_with_parent

    proc = subprocess.Popen(command, env=env, start_new_session=True,
                            preexec_fn=die_with_parent if sys.platform.startswith("linux") else None)

    def stop(signum, frame):
        raise KeyboardInterrupt

    saved = {sig: signal.signal(sig, stop) for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        return proc.wait()
    except KeyboardInterrupt:
        progress("stopped the viewer")
        return 130
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)
        for sig in (signal.SIGTERM, signal.SIGKILL):  # the group: the viewer and what it started
            try:
                os.killpg(proc.pid, sig)
                proc.wait(timeout=5)
                break
            except ProcessLookupError:
                break
            except subprocess.TimeoutExpired:
                continue
