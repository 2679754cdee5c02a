"""The parser of every command and ``main``: one clear line per error (exit 2), Ctrl-C 130.

    graspkit analyze FILE [--json] [--dw a,b,..] [--dsigma-r a,b,..] [--du ..] [--deta ..]
                          [--dq-r ..] [--dtau ..] [--dsigma ..]
                          [--rtol R] [--exact] [--method lu|gerome-b] [--matrices]
    graspkit extract SPEC.toml -o FILE.npz [--force]
    graspkit validate SPEC.toml [--dref ..] [--dw ..] [--subspace NAME] [--amplitudes a1,a2,..]
                                [--mode statics|springs|contacts|mujoco] [--workers N] [--budget S]
                                [--rrd FILE] [--force] [--json]
    graspkit animate SPEC.toml --subspace NAME --rrd FILE [--force]
    graspkit steer SPEC.toml (--target-u ..|--target-margin M|--target-fc ..|--load K|--target-w ..)
                             [--steps N] [--budget S] [--json] [--rrd FILE] [--png FILE] [--force]
    graspkit optimize FILE [--mu M] [--fmin F] [--fmax F] [--dw ..] [--method socp|barrier] [--json]
                           [--rrd FILE] [--png FILE] [--force] [--names graspkit|syngrasp]
    graspkit quality FILE [--mu M] [--json] [--names graspkit|syngrasp]
    graspkit view FILE.rrd [--web] [--port P]
    graspkit render SPEC.toml -o FILE.png [--width W] [--height H] [--force]
    graspkit batch SPEC.toml CONFIGS.npz -o RESULTS.npz|.parquet [--workers N] [--force]
    graspkit symbolic [--latex] [--json] [--expand] [--inputs w,sigma_r] [--actuation part,part,..]

FILE is a grasp spec (``.toml``, see :mod:`graspkit.scene.spec`) or a matrix file (``.npz`` or
``.mat``, see :mod:`graspkit.io.matrixfile`).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import GraspkitError
from . import (analyze, animate, batch, extract, optimize, quality, render, report, steer, symbolic, validate,
               view)
from .common import choose_gl, join_negative_vectors, mujoco_quietly, progress

#: every command by name: its module, which has ``add_parser(sub)`` and ``run(args)``
COMMANDS = {m.__name__.rsplit(".", 1)[1]: m for m in (analyze, extract, validate, animate, steer, optimize, quality,
                                                       view, render, report, batch, symbolic)}


def parser() -> argparse.ArgumentParser:
    """The whole command line's parser (the docs' command reference is generated from it)."""
    p = argparse.ArgumentParser(prog="graspkit",
                                description="Quasi-static analysis of robotic hands underactuated by soft synergies.")
    p.add_argument("--version", action="version", version=f"graspkit {__version__}")
    p.add_argument("--allow-code", action="store_true", help="let specs run code (synergy.function) from outside "
                   "their own folder (also GRASPKIT_ALLOW_CODE=1); accepted anywhere on the line")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS.values():
        module.add_parser(sub)
    return p


def _parse(argv: list[str]) -> argparse.Namespace:
    """Parse; an unknown option is reported with the usage of its own command."""
    whole = parser()
    if "--allow-code" in argv:  # accepted anywhere on the line: specs may run code from outside their folder
        from ..scene.user_code import allow_code

        allow_code()
        argv = [a for a in argv if a != "--allow-code"]
    args, extra = whole.parse_known_args(argv)
    if extra:
        sub = next(a for a in whole._actions if isinstance(a, argparse._SubParsersAction))
        sub.choices[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = _parse(join_negative_vectors(sys.argv[1:] if argv is None else argv))
    choose_gl(args.command)
    progress.quiet = bool(getattr(args, "json", False))  # a JSON document alone: no progress lines
    from .._threads import limit_process

    limit_process()  # the command's own process: small dense algebra runs fastest on one BLAS thread
    try:
        if args.command not in ("symbolic", "view"):
            mujoco_quietly()
        return COMMANDS[args.command].run(args)
    except GraspkitError as exc:
        progress.end_line()
        print(f"graspkit: error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        if exc.name != "sympy":
            raise
        print("graspkit: error: this needs sympy (pip install 'graspkit[symbolic]')", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        progress.end_line()
        print("graspkit: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. piped into head: stop quietly
        sys.stdout = open(os.devnull, "w")
        return 0
