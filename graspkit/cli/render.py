"""graspkit render: the grasp drawn with its contact frames and forces to a PNG."""

from __future__ import annotations

from ..errors import InputError
from .common import MAX_PIXELS, progress, refuse_existing


def add_parser(sub) -> None:
    p = sub.add_parser("render", help="draw the grasp with contact frames and forces to a PNG")
    p.add_argument("spec", metavar="SPEC.toml")
    p.add_argument("-o", "--output", required=True, metavar="FILE.png")
    p.add_argument("--width", type=int, default=960)
    p.add_argument("--height", type=int, default=720)
    p.add_argument("--force", action="store_true", help="overwrite FILE.png if it exists")


def run(args) -> int:
    from ..io.render import render_grasp
    from ..scene.grasp import load_grasp

    refuse_existing(args.output, args.force)
    for name, value in (("--width", args.width), ("--height", args.height)):
        if not 16 <= value <= MAX_PIXELS:
            raise InputError(f"{name} {value}: a picture is 16 to {MAX_PIXELS} pixels wide and high")
    grasp = load_grasp(args.spec, progress=progress)
    path = render_grasp(grasp, args.output, width=args.width, height=args.height, force=args.force)
    progress(f"wrote {path}")
    return 0
