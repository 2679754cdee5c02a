"""What every command shares: progress lines, the refusal to overwrite, the GL choice, MuJoCo's warnings, vector options."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from .._progress import Step
from ..errors import InputError


MAX_PIXELS = 8192  # offscreen framebuffers larger than this fail on common GL drivers


#: MuJoCo's warnings in a command (kept out of MUJOCO_LOG.TXT in the user's folder)
MUJOCO_WARNINGS: list[str] = []


VECTOR_OPTIONS = ("--dw", "--du", "--dsigma-r", "--deta", "--dq-r", "--dtau", "--dsigma", "--dref", "--amplitudes",
                  "--target-u", "--target-fc", "--target-w", "--target-margin")


#: the second inputs of the actuation chains (graspkit.model.actuation), as analyze options
ACTUATION_INPUTS = ("dsigma_r", "deta", "dq_r", "dtau", "dsigma")


class Progress:
    """Progress on stderr. On a terminal a :class:`~graspkit._progress.Step` (work that counts) is
    one bar redrawn in place: done of total, the rate and the time left by this clock, the unit at
    hand; every other message, and every message where stderr is not a terminal (a log, a pipe), is
    one plain line, printed once. ``quiet`` (``--json``): no progress at all."""

    def __init__(self) -> None:
        self.quiet, self._open, self._since = False, False, {}

    def __call__(self, message: str) -> None:
        if self.quiet:
            return
        stream = sys.stderr
        if isinstance(message, Step) and message.total > 0 and getattr(stream, "isatty", lambda: False)():
            self._draw(message, stream)
            return
        self.end_line(stream)
        print(f"graspkit: {message}", file=stream)

    def end_line(self, stream=None) -> None:
        if self._open:
            (stream or sys.stderr).write("\n")
            self._open = False

    def _draw(self, step: Step, stream) -> None:
        import shutil
        import time

        now = time.perf_counter()
        start = self._since.get(step.total)
        if start is None or step.done < start[2]:  # new work (or the same size again after an interruption)
            start = (now, step.done, step.done)
        self._since[step.total] = (start[0], start[1], step.done)
        done_here, elapsed = step.done - start[1], now - start[0]
        rate = done_here / elapsed if elapsed > 0 and done_here > 0 else 0.0
        left = f"{(step.total - step.done) / rate:.0f} s left" if rate > 0 else "time left -"
        bar = "#" * int(24 * step.done / step.total)
        line = f"graspkit: [{bar:24s}] {step.done}/{step.total}  {rate:.3g}/s, {left}  {step.label}"
        width = shutil.get_terminal_size((100, 20)).columns
        stream.write("\r\033[K" + line[: width - 1])
        stream.flush()
        self._open = True
        if step.done >= step.total:
            self.end_line(stream)
            self._since.pop(step.total, None)


#: the progress every command reports through (quiet under --json)
progress = Progress()


def warn_hand(path, check: dict) -> None:
    """One warning line on stderr when a spec's model of the hand is not MuJoCo's (its hand check)."""
    if not check["agrees"]:
        print(f"graspkit: warning: {path}: graspkit's model of the hand is not the hand MuJoCo simulates (max relative "
              f"difference {check['max_relative_difference']:.2g}; see 'hand model vs MuJoCo's forces' in the report)",
              file=sys.stderr)


def refuse_existing(path, force: bool) -> None:
    """Before any slow work: a file the user has is never overwritten without --force, and the
    output's folder exists and can be written to."""
    from pathlib import Path

    from ..io.atomic import check_writable

    if not path:
        return
    if Path(path).exists() and not Path(path).is_dir() and not force:
        raise InputError(f"{path} exists; refusing to overwrite it (pass --force)")
    check_writable(path)


#: the commands that may draw with MuJoCo's offscreen renderer (io.render): only they set up EGL
RENDERING = ("render", "report", "steer", "optimize")


def choose_gl(command: str) -> None:
    """MUJOCO_GL for ``command``, when the user has not set it (MuJoCo reads it on import):
    ``disable`` where nothing renders (no glfw or EGL to import: 40-130 ms), else ``egl`` without
    a display."""
    if "MUJOCO_GL" in os.environ:
        return
    if command not in RENDERING:
        os.environ["MUJOCO_GL"] = "disable"
    elif not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"


def mujoco_quietly() -> None:
    """MuJoCo imported with a clear error for a bad MUJOCO_GL, its warnings kept out of the user's
    folder (MuJoCo writes MUJOCO_LOG.TXT into the working directory otherwise): graspkit reports
    what they mean (a diverged replay, ...) itself; the last ones are in graspkit.cli.common.MUJOCO_WARNINGS."""
    try:
        import mujoco
    except RuntimeError as exc:
        if "MUJOCO_GL" in str(exc):
            raise InputError(f"MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} is not a MuJoCo rendering backend; expected "
                             "egl, osmesa or glfw, or leave it unset") from None
        raise
    mujoco.set_mju_user_warning(lambda text: MUJOCO_WARNINGS.append(str(text).strip()))


def vector(text: str) -> list[float]:
    """Numbers separated by commas and/or spaces ("1,0,-0.5", "1 0 -0.5", "1, 0"); an empty entry
    ("1,,0") is refused rather than dropped."""
    import re

    entries = [e.strip() for e in re.split(r"\s*,\s*|\s+", text.strip())] if text.strip() else []
    if not entries or any(e == "" for e in entries):
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas or spaces like 1,0,-0.5; got {text!r}"
                                         + (" (an empty entry)" if entries else ""))
    try:
        values = [float(e) for e in entries]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas or spaces like 1,0,-0.5; got {text!r}") from None
    return values  # non-finite values are refused where the input is named


def join_negative_vectors(argv: Sequence[str]) -> list[str]:
    """Let ``--dw -1,0,0`` through: argparse would take ``-1,0,0`` for an option."""
    out, it = [], iter(argv)
    for token in it:
        if token in VECTOR_OPTIONS:
            nxt = next(it, None)
            out.append(token if nxt is None else f"{token}={nxt}")
        else:
            out.append(token)
    return out
