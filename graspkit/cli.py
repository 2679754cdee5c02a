"""The ``graspkit`` command line: a thin face over :mod:`graspkit.analysis`.

    graspkit analyze FILE [--json] [--dw a,b,..] [--dsigma-r a,b,..] [--du ..] [--deta ..]
                          [--rtol R] [--exact] [--method lu|gerome-b] [--matrices]
    graspkit extract SPEC.toml -o FILE.npz [--force]

FILE is a grasp spec (``.toml``, see :mod:`graspkit.spec`) or a matrix file (``.npz`` or
``.mat``, see :mod:`graspkit.matrixfile`).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from . import __version__
from .errors import GraspkitError, InputError
from .linalg import DEFAULT_RTOL

VECTOR_OPTIONS = ("--dw", "--du", "--dsigma-r", "--deta")


def _vector(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.replace(" ", "").split(",") if x != ""]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers like 1,0,-0.5; got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError("expected at least one number")
    return values


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="graspkit",
        description="Quasi-static analysis of robotic hands underactuated by soft synergies.",
    )
    parser.add_argument("--version", action="version", version=f"graspkit {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    a = sub.add_parser(
        "analyze",
        help="FGM, canonical form and solution-space decomposition of a grasp",
        description="Analyze a grasp given as a spec (.toml beside an MJCF scene) or as a matrix file "
        "(.npz or .mat holding G, J, S, Kc, Kq, Ks and optionally Qj, Uj, Ug, Sigma).",
    )
    a.add_argument("file", metavar="FILE", help="grasp spec (.toml) or matrix file (.npz, .mat)")
    a.add_argument("--json", action="store_true", help="print a JSON document instead of the report")
    a.add_argument("--dw", type=_vector, metavar="a,b,..", help="external wrench variation (input)")
    a.add_argument("--du", type=_vector, metavar="a,b,..", help="object displacement as input instead of dw")
    a.add_argument("--dsigma-r", type=_vector, metavar="a,b,..", help="synergy reference variation (input)")
    a.add_argument("--deta", type=_vector, metavar="a,b,..", help="synergy force as input instead of dsigma_r")
    a.add_argument("--rtol", type=float, default=DEFAULT_RTOL, help=f"relative rank tolerance (default {DEFAULT_RTOL:g})")
    a.add_argument("--exact", action="store_true", help="exact rational RREF (sympy; small problems)")
    a.add_argument("--method", choices=("lu", "gerome-b"), default="lu", help="how the canonical form is computed")
    a.add_argument("--matrices", action="store_true", help="add G, J, Qj, Uj, Ug and the stiffnesses to --json (specs)")
    e = sub.add_parser(
        "extract",
        help="extract a spec's grasp model to a matrix file",
        description="Extract G, J, the derivative terms and the stiffnesses of a spec into a matrix file "
        "that 'graspkit analyze' reads.",
    )
    e.add_argument("spec", metavar="SPEC.toml")
    e.add_argument("-o", "--output", required=True, metavar="FILE", help="output matrix file (.npz or .mat)")
    e.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    return parser


def _join_negative_vectors(argv: Sequence[str]) -> list[str]:
    """Let ``--dw -1,0,0`` through: argparse would take ``-1,0,0`` for an option."""
    out, it = [], iter(argv)
    for token in it:
        if token in VECTOR_OPTIONS:
            nxt = next(it, None)
            out.append(token if nxt is None else f"{token}={nxt}")
        else:
            out.append(token)
    return out


def _progress(message: str) -> None:
    print(f"graspkit: {message}", file=sys.stderr)


def cmd_analyze(args) -> int:
    from .analysis import analyze

    values = {k: getattr(args, k) for k in ("dw", "du", "dsigma_r", "deta") if getattr(args, k) is not None}
    options = dict(rtol=args.rtol, exact=args.exact, method=args.method, source=args.file)
    if args.file.lower().endswith(".toml"):
        from .grasp import load_grasp

        grasp = load_grasp(args.file, progress=_progress)
        given = values or dict(grasp.spec.inputs.values)
        inputs = grasp.spec.inputs.inputs
        result = analyze(grasp.model, inputs=inputs, values=given, extra=grasp.extra(matrices=args.matrices), **options)
    else:
        from .matrixfile import load_matrix_file

        if args.matrices:
            raise InputError("--matrices is for specs (.toml); a matrix file already holds the matrices")
        model = load_matrix_file(args.file, warn=lambda m: print(f"graspkit: warning: {m}", file=sys.stderr))
        result = analyze(model, values=values, **options)
    print(json.dumps(result.to_dict(), indent=1) if args.json else result.report())
    return 0


def cmd_extract(args) -> int:
    from .grasp import load_grasp
    from .matrixfile import save_matrix_file

    grasp = load_grasp(args.spec, progress=_progress)
    path = save_matrix_file(args.output, grasp.model, force=args.force)
    print(f"graspkit: wrote {path} ({len(grasp.contacts)} contacts, {len(grasp.joints)} joints)", file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(_join_negative_vectors(sys.argv[1:] if argv is None else argv))
    try:
        if args.command == "analyze":
            if not (0 < args.rtol < 1):
                raise InputError(f"--rtol must be in (0, 1); got {args.rtol}")
            return cmd_analyze(args)
        if args.command == "extract":
            return cmd_extract(args)
    except GraspkitError as exc:
        print(f"graspkit: error: {exc}", file=sys.stderr)
        return 2
    return 2  # pragma: no cover - argparse enforces a command


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
