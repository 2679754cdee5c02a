"""graspkit extract: a spec's grasp model written to a matrix file."""

from __future__ import annotations

import sys

from .common import progress, refuse_existing


def add_parser(sub) -> None:
    p = sub.add_parser(
        "extract",
        help="extract a spec's grasp model to a matrix file",
        description="Extract G, J, the derivative terms and the stiffnesses of a spec into a matrix file "
        "that 'graspkit analyze' reads.",
    )
    p.add_argument("spec", metavar="SPEC.toml")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="output matrix file (.npz or .mat)")
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")


def run(args) -> int:
    from ..io.matrixfile import save_matrix_file
    from ..scene.grasp import load_grasp

    refuse_existing(args.output, args.force)
    grasp = load_grasp(args.spec, progress=progress)
    path = save_matrix_file(args.output, grasp.model, force=args.force, extra={"normals": grasp.friction_cones().normals})
    print(f"graspkit: wrote {path} ({len(grasp.contacts)} contacts, {len(grasp.joints)} joints)", file=sys.stderr)
    return 0
