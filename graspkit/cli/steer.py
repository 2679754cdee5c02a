"""graspkit steer: the grasp steered along its equilibrium manifold toward a goal (Sec. 5)."""

from __future__ import annotations

import json

from ..errors import InputError
from .common import progress, refuse_existing, vector


def add_parser(sub) -> None:
    p = sub.add_parser("steer", help="steer the grasp along its equilibrium manifold toward a goal (Sec. 5)",
                        description="Follow the equilibrium manifold (eq. 27) from the reference by predictor-corrector "
                        "continuation toward one goal, checking every contact's friction cone at every point.")
    p.add_argument("spec", metavar="SPEC.toml")
    goal = p.add_mutually_exclusive_group(required=True)
    goal.add_argument("--target-u", type=vector, metavar="a,b,..",
                      help="move the object by du (its virtual chain: x,y,alpha planar; x,y,z,rx,ry,rz spatial), wrench held")
    goal.add_argument("--target-margin", type=float, metavar="M",
                      help="scale the internal forces until the smallest friction margin is M [N]")
    goal.add_argument("--target-fc", type=vector, metavar="a,b,..",
                      help="move the contact forces toward this pattern (absolute, in fc order) by internal forces")
    goal.add_argument("--load", type=float, metavar="K",
                      help="load the object up to K times its reference external load w0 (e.g. its weight), holding it")
    goal.add_argument("--target-w", type=vector, metavar="a,b,..", help="load the object by dw, holding it")
    p.add_argument("--steps", type=int, default=20, help="steps along the path, at least (default 20)")
    p.add_argument("--budget", type=float, default=120.0, help="wall-clock limit for the whole path [s] (default 120)")
    p.add_argument("--json", action="store_true",
                    help="print {reached, stopped, path: [{inputs, u, q, fc, residual, margins, cond}, ..]}")
    p.add_argument("--rrd", metavar="FILE", help="write a Rerun recording of the path (timeline 'step')")
    p.add_argument("--png", metavar="FILE", help="write a filmstrip picture of the path")
    p.add_argument("--force", action="store_true", help="overwrite the recording or picture if it exists")


def run(args) -> int:
    from ..scene.grasp import load_grasp
    from ..sim.manifold import Manifold
    from ..sim.steering import goal_of, steer

    refuse_existing(args.rrd, args.force)
    refuse_existing(args.png, args.force)
    if args.steps < 1 or not args.budget > 0:
        raise InputError(f"--steps must be a positive whole number and --budget a positive time; got {args.steps}, "
                         f"{args.budget}")
    grasp = load_grasp(args.spec, progress=progress)
    manifold = Manifold(grasp)
    goal = goal_of(manifold, target_u=args.target_u, target_margin=args.target_margin, target_fc=args.target_fc,
                   load=args.load, target_w=args.target_w)
    path = steer(manifold, goal, steps=args.steps, budget=args.budget, progress=progress)
    if args.rrd:
        from ..io.recording import Recorder, record_path

        with Recorder(args.rrd, force=args.force) as recorder:
            record_path(recorder, manifold, path)
        progress(f"wrote {args.rrd}")
    if args.png:
        from ..io.render import render_path

        progress(f"wrote {render_path(manifold, path, args.png, force=args.force)}")
    print(json.dumps(path.to_dict(), indent=1) if args.json else path.report())
    return 0 if path.reached else 1
