"""graspkit animate: each basis vector of a subspace recorded as a motion and force pattern."""

from __future__ import annotations

from ..errors import InputError
from .common import progress, refuse_existing


def add_parser(sub) -> None:
    p = sub.add_parser("animate", help="record each basis vector of a subspace as a motion and force pattern",
                        description="Write a Rerun recording with each basis vector of a subspace as a loop of motion and "
                        "contact forces (like the paper's Fig. 3 plates).")
    p.add_argument("spec", metavar="SPEC.toml")
    p.add_argument("--subspace", required=True, metavar="NAME")
    p.add_argument("--rrd", required=True, metavar="FILE")
    p.add_argument("--force", action="store_true", help="overwrite the recording if it exists")


def run(args) -> int:
    from ..analysis import analyze
    from ..io.recording import Recorder, record_subspace
    from ..scene.grasp import load_grasp

    refuse_existing(args.rrd, args.force)
    grasp = load_grasp(args.spec, progress=progress)
    sub = analyze(grasp.model).decomposition[args.subspace]
    if sub.dim == 0:
        raise InputError(f"subspace {args.subspace!r} is empty (dim 0) for this grasp: nothing to animate")
    with Recorder(args.rrd, force=args.force) as recorder:
        record_subspace(recorder, grasp, sub)
    progress(f"wrote {args.rrd}: {sub.dim} basis vector(s) of {args.subspace}")
    return 0
