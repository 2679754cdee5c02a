"""graspkit optimize: the reference input whose internal forces keep the contacts furthest inside their cones."""

from __future__ import annotations

import dataclasses
import json

from ..errors import InputError
from .common import progress, refuse_existing, vector


def add_parser(sub) -> None:
    p = sub.add_parser("optimize", help="the reference input whose internal forces keep the contacts furthest inside "
                        "their friction cones", description="Contact-force optimization over the controllable internal "
                        "forces: fc = fc0 - W_f dw - R_f y, y the chain's reference input (graspkit.quality.optimization).")
    p.add_argument("file", metavar="FILE", help="grasp spec (.toml) or matrix file (.npz, .mat)")
    p.add_argument("--mu", type=float, help="friction coefficient of every contact (default: a spec's MJCF; required "
                    "for a matrix file)")
    p.add_argument("--fmin", type=float, default=0.0, help="smallest normal force [N] (default 0)")
    p.add_argument("--fmax", type=float, help="largest normal force [N] (default 10 x the largest preload component)")
    p.add_argument("--dw", type=vector, metavar="a,b,..", help="external wrench variation to hold")
    p.add_argument("--method", choices=("socp", "barrier"), default="socp",
                    help="socp: maximize the smallest friction margin (exact); barrier: SynGrasp's SGVcost")
    p.add_argument("--json", action="store_true", help="print a JSON document instead of the report")
    p.add_argument("--rrd", metavar="FILE", help="write a Rerun recording: friction cones, forces before and after")
    p.add_argument("--png", metavar="FILE", help="write a picture: friction cones, forces before and after")
    p.add_argument("--force", action="store_true", help="overwrite the recording or picture if it exists")
    p.add_argument("--names", choices=("graspkit", "syngrasp"), default="graspkit", help="array names of a matrix file")


def run(args) -> int:
    import numpy as np

    from ..algebra.canonical import canonical_form
    from ..algebra.fgm import assemble_fgm
    from ..model.friction import cones_for
    from ..quality.optimization import optimize_forces

    for out in (args.rrd, args.png):
        refuse_existing(out, args.force)
    grasp = None
    if args.file.endswith(".toml"):
        from ..scene.grasp import load_grasp

        grasp = load_grasp(args.file, progress=progress)
        model, fc0 = grasp.model, grasp.fc
        cones = grasp.friction_cones()
        if args.mu is not None:
            cones = dataclasses.replace(cones, mu=np.full(cones.mu.size, args.mu))
    else:
        from ..io.matrixfile import contact_normals, load_matrix_file

        if args.rrd or args.png:
            raise InputError("--rrd and --png draw the scene: they need a spec (.toml), not a matrix file")
        if args.mu is None:
            raise InputError(f"{args.file}: a matrix file has no friction coefficients; give --mu")
        model = load_matrix_file(args.file, names=args.names, warn=progress)
        fc0 = np.zeros(model.sizes["fc"])  # a matrix file keeps no preload
        cones = cones_for(model.sizes["w"], model.contact_sizes, args.mu)
        normals = contact_normals(args.file, model.n_contacts)
        if normals is None:
            progress(f"{args.file}: no array 'normals'; each contact's normal is taken as its first component")
        else:
            cones = dataclasses.replace(cones, normals=normals)
    cf = canonical_form(assemble_fgm(model))
    dw = np.zeros(model.sizes["w"]) if args.dw is None else np.asarray(args.dw, float)
    if dw.size != model.sizes["w"]:
        raise InputError(f"--dw has {dw.size} entries; expected #w = {model.sizes['w']}")
    if not np.all(np.isfinite(dw)):
        raise InputError(f"--dw {','.join(f'{x:g}' for x in dw)}: expected finite numbers (the load on the object)")
    base = fc0 - cf.W["fc"] @ dw
    scale = max(float(np.abs(fc0).max()) if fc0.size else 0.0, float(np.abs(dw).max()), 0.0) or 1.0
    fmax = args.fmax if args.fmax is not None else 10.0 * scale
    limits = None if grasp is None else _input_limits(grasp, cf, dw)
    result = optimize_forces(base, -cf.R["fc"], cones, fmin=args.fmin, fmax=fmax, method=args.method, limits=limits)
    reference = model.actuation.reference
    if grasp is not None and args.rrd:
        from ..io.recording import Recorder, record_forces

        with Recorder(args.rrd, force=args.force) as recorder:
            record_forces(recorder, grasp, cones, result)
        progress(f"wrote {args.rrd}")
    if grasp is not None and args.png:
        from ..io.render import render_forces

        progress(f"wrote {render_forces(grasp, cones, result, args.png, force=args.force)}")
    if args.json:
        print(json.dumps(dict(result.to_dict(), reference_input=reference), indent=1))
    else:
        print(optimum_report(result, reference, dw))
    return 0 if result.feasible else 1


def _input_limits(grasp, cf, dw):
    """The hand's ranges as limits on the optimization's reference input, or None."""
    from ..quality.optimization import InputLimits
    from ..scene.ranges import range_rows

    notes: list[str] = []
    rows = range_rows(grasp, cf, dw, notes)
    for n in notes:
        progress(n)
    return None if rows is None else InputLimits(*rows)


def optimum_report(result, reference: str, dw) -> str:
    import numpy as np

    lines = [f"contact-force optimization ({result.method}) over d{reference}, dw = {np.round(dw, 6).tolist()}, "
             f"normal forces in [{result.fmin:g}, {result.fmax:g}] N",
             f"  d{reference} = {np.array2string(result.y, precision=6)}",
             "  contact  margin before  margin after  normal force [N]"]
    for i, (a, b, n) in enumerate(zip(result.margins_before, result.margins, result.normal_forces)):
        lines.append(f"  {i:7d}  {a:13.6g}  {b:12.6g}  {n:16.6g}")
    lines.append("  feasible: every contact inside its cone" if result.feasible else f"  NOT FEASIBLE: {result.note}")
    if result.feasible and result.note:
        lines.append(f"  note: {result.note}")
    if result.kkt_residual is not None:
        lines.append(f"  KKT residual {result.kkt_residual:.1e}")
    if result.cost is not None:
        lines.append(f"  SGVcost {result.cost:.6g}")
    return "\n".join(lines)
