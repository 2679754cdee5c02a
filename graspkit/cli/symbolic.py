"""graspkit symbolic: the cFGM blocks of eq. (19) in symbolic form (GEROME-B on block symbols)."""

from __future__ import annotations

import json

from .common import progress


def add_parser(sub) -> None:
    p = sub.add_parser("symbolic", help="the cFGM blocks in symbolic form (GEROME-B on block symbols)",
                       description="Run GEROME-B (Algorithm 1) on the FGM's block symbols and print every W and R "
                       "block of eq. (19) as an expression in G, J, S and the stiffnesses.")
    p.add_argument("--latex", action="store_true", help="LaTeX instead of plain text")
    p.add_argument("--expand", action="store_true", help="every block written out in full (default: in terms of "
                   "their common sub-expressions, each named once)")
    p.add_argument("--json", action="store_true", help="a JSON document {W: {..}, R: {..}} of sympy strings")
    p.add_argument("--inputs", default=None, help="the input choice (footnote 5), e.g. u,eta (default: w and the "
                   "chain's reference)")
    p.add_argument("--actuation", default=None, metavar="PART,..",
                   help="the actuation chain, e.g. compliant_joints,adaptive_synergy (default: soft_synergy)")


def run(args) -> int:
    from ..algebra.symbolic import symbolic_gerome_b

    inputs = None if args.inputs is None else tuple(x.strip() for x in args.inputs.split(","))
    parts = None if args.actuation is None else [x.strip() for x in args.actuation.split(",") if x.strip()]
    result = symbolic_gerome_b(inputs=inputs, actuation_parts=parts, progress=progress)
    inputs = result.inputs
    latex = args.latex and not args.json
    if args.json:  # machine-readable: every block in full, and the shared form beside it
        print(json.dumps(dict(result.text(), shared=result.shared()), indent=1))
        return 0
    print(f"cFGM of eq. (19) for {' -> '.join(result.actuation)}, inputs d{inputs[0]}, d{inputs[1]} (GEROME-B pivots: "
          + ", ".join(f"{e}/{v}" for e, v in result.pivots) + ")")
    text = result.text(latex=latex) if args.expand else result.shared(latex=latex)
    if not args.expand:
        print("common sub-expressions (each named once; --expand writes every block out in full):")
        for name, expr in text["define"].items():
            print(f"  {name} = {expr}")
    for key in ("W", "R"):
        for x, expr in text[key].items():
            print(f"{key}_{x} = {expr}")
    if inputs[0] == "w":  # in the same form as the blocks above
        import sympy

        cg = result.grasp_compliance if args.expand else (-result.shared_expressions()[1]["u"]).doit()
        print(f"C_g = -W_u = {sympy.latex(cg) if args.latex else sympy.sstr(cg)}")
    return 0
