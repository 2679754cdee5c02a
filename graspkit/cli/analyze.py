"""graspkit analyze: the FGM, its canonical form and the decomposition of a grasp (spec or matrix file)."""

from __future__ import annotations

import json
import sys

from ..algebra.linalg import DEFAULT_RTOL
from ..errors import InputError
from .common import ACTUATION_INPUTS, progress, vector, warn_hand


def add_parser(sub) -> None:
    p = sub.add_parser(
        "analyze",
        help="FGM, canonical form and solution-space decomposition of a grasp",
        description="Analyze a grasp given as a spec (.toml beside an MJCF scene) or as a matrix file "
        "(.npz or .mat holding G, J, S, Kc, Kq, Ks and optionally Qj, Uj, Ug, Sigma, Qg; or another actuation "
        "chain's matrices, see graspkit.io.matrixfile).",
    )
    p.add_argument("file", metavar="FILE", help="grasp spec (.toml) or matrix file (.npz, .mat)")
    p.add_argument("--json", action="store_true", help="print a JSON document instead of the report")
    p.add_argument("--dw", type=vector, metavar="a,b,..", help="external wrench variation (input)")
    p.add_argument("--du", type=vector, metavar="a,b,..", help="object displacement as input instead of dw")
    p.add_argument("--dsigma-r", type=vector, metavar="a,b,..", help="synergy reference variation (input)")
    p.add_argument("--deta", type=vector, metavar="a,b,..", help="synergy force as input instead of dsigma_r")
    p.add_argument("--dq-r", type=vector, metavar="a,b,..", help="joint reference variation (compliant joints alone)")
    p.add_argument("--dtau", type=vector, metavar="a,b,..", help="joint torque as input (compliant joints alone)")
    p.add_argument("--dsigma", type=vector, metavar="a,b,..", help="synergy variation (a chain ending on a hard synergy)")
    p.add_argument("--rtol", type=float, default=DEFAULT_RTOL, help=f"relative rank tolerance (default {DEFAULT_RTOL:g})")
    p.add_argument("--exact", action="store_true", help="exact rational RREF (sympy; small problems)")
    p.add_argument("--method", choices=("lu", "gerome-b"), default="lu", help="how the canonical form is computed")
    p.add_argument("--matrices", action="store_true", help="add G, J, Qj, Uj, Ug and the stiffnesses to --json (specs)")
    p.add_argument("--names", choices=("graspkit", "syngrasp"), default="graspkit",
                   help="array names of a matrix file: graspkit's, or SynGrasp's (Ks = contact, Kz = synergy stiffness)")


def run(args) -> int:
    if not (0 < args.rtol < 1):
        raise InputError(f"--rtol must be in (0, 1); got {args.rtol}")
    from ..analysis import analyze

    values = {k: getattr(args, k) for k in ("dw", "du", *ACTUATION_INPUTS) if getattr(args, k) is not None}
    options = dict(rtol=args.rtol, exact=args.exact, method=args.method, source=args.file)
    if args.file.lower().endswith(".toml"):
        from ..scene.grasp import load_grasp

        grasp = load_grasp(args.file, progress=progress)
        given = values or dict(grasp.spec.inputs.values)
        inputs = grasp.inputs
        extra = grasp.extra(matrices=args.matrices, check=True)
        warn_hand(args.file, extra["hand_check"])
        result = analyze(grasp.model, inputs=inputs, values=given, extra=extra,
                         quality=True, cones=grasp.friction_cones(), **options)
    else:
        from ..io.matrixfile import load_matrix_file

        if args.matrices:
            raise InputError("--matrices is for specs (.toml); a matrix file already holds the matrices")
        model = load_matrix_file(args.file, names=args.names,
                                 warn=lambda m: print(f"graspkit: warning: {m}", file=sys.stderr))
        result = analyze(model, values=values, quality=True, **options)
    print(json.dumps(result.to_dict(), indent=1) if args.json else result.report())
    return 0
