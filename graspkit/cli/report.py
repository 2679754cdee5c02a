"""graspkit report: the analysis, pictures, validation, quality and a steered path in one HTML page."""

from __future__ import annotations

from .common import progress, refuse_existing


def add_parser(sub) -> None:
    p = sub.add_parser("report", help="one self-contained HTML page: pictures, tables, subspaces, validation, quality",
                        description="Write a report a person can send: the grasp's picture, its contacts, the FGM summary "
                        "and subspace dimensions, a strip of pictures per subspace, the validation's convergence plot, the "
                        "quality measures and a steered path, in one HTML file with its images embedded.")
    p.add_argument("spec", metavar="SPEC.toml")
    p.add_argument("-o", "--output", required=True, metavar="REPORT.html")
    p.add_argument("--mode", default="statics", choices=("statics", "springs"),
                    help="the validation's replay (default statics: exact equilibria, milliseconds each)")
    p.add_argument("--force", action="store_true", help="overwrite REPORT.html if it exists")


def run(args) -> int:
    """graspkit report: the analysis, pictures, validation, quality and a steered path in one page."""
    from ..analysis import analyze
    from ..io.render import grasp_image, subspace_strip
    from ..io.report import _require_matplotlib, write_report
    from ..scene.grasp import load_grasp
    from ..sim.manifold import Manifold
    from ..sim.validation import validate

    refuse_existing(args.output, args.force)
    _require_matplotlib()
    grasp = load_grasp(args.spec, progress=progress)
    result = analyze(grasp.model, inputs=grasp.inputs, quality=True, cones=grasp.friction_cones())
    progress("drawing the grasp and the subspaces' basis vectors")
    manifold = Manifold(grasp)
    picture = grasp_image(grasp, width=800, height=600)
    strips = {name: subspace_strip(manifold, sub) for name, sub in result.decomposition.subspaces.items() if sub.dim}
    progress(f"validating ({args.mode} mode)")
    validation = validate(grasp, mode=args.mode, progress=progress)
    path_picture, summary, notes = _report_path(manifold, result, progress)
    out = write_report(args.output, grasp=grasp, result=result, picture=picture, strips=strips, validation=validation,
                       path_picture=path_picture, path_summary=summary, notes=list(grasp.notes) + notes, force=args.force)
    progress(f"wrote {out}")
    return 0


def _report_path(manifold, result, report):
    """The report's steered path: the object moved along the first controllable object motion
    (kinematic grasp displacement) by 5% of the scene or 0.2 rad; for a grasp without one, a load
    along x growing to three times the largest preload (the path stops where a contact slips)."""
    import numpy as np

    from ..io.render import path_image
    from ..sim.steering import LoadPath, ObjectMotion, steer

    kin = result.decomposition.subspaces.get("kinematic_grasp")
    if kin is not None and kin.dim:
        du = np.asarray(kin.vector(0)["u"], dtype=float)
        n = 2 if manifold.grasp.spec.planar else 3
        extent = float(manifold.model.stat.extent)
        scale = min(0.05 * extent / max(float(np.max(np.abs(du[:n]))), 1e-12),
                    0.2 / max(float(np.max(np.abs(du[n:]))), 1e-12))
        goal, what = ObjectMotion(scale * du), "along the first kinematic grasp displacement"
    else:
        load = np.zeros(manifold.w0.size)
        load[0] = 3.0 * max(float(np.max(np.abs(manifold.fc0))), 1e-9)
        goal, what = LoadPath(load), "under a load along x (no kinematic grasp displacement to move the object along)"
    report(f"steering {what}")
    path = steer(manifold, goal, budget=60.0)
    summary = (f"steered {what}: {path.goal} ({path.held}); {'reached' if path.reached else 'not reached'}"
               + (f"; stopped: {path.stopped}" if path.stopped else "") + f"; {len(path.points)} points "
               "(arrows: contact forces, red where a contact is within 1% of its friction cone)")
    return path_image(manifold, path, width=320, height=260), summary, []
