"""The ``graspkit`` command line: a thin face over :mod:`graspkit.analysis`.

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
import json
import os
import sys
from collections.abc import Sequence

from . import __version__
from .algebra.linalg import DEFAULT_RTOL
from .commands import (  # noqa: F401 - view_command, viewer_url re-exported
    choose_gl, cmd_batch, cmd_optimize, cmd_quality, cmd_render, cmd_report, cmd_steer, cmd_view, mujoco_quietly,
    view_command, viewer_url, warn_hand,
)
from .commands import progress as _progress
from .commands import refuse_existing as _refuse_existing
from .errors import GraspkitError, InputError

VECTOR_OPTIONS = ("--dw", "--du", "--dsigma-r", "--deta", "--dq-r", "--dtau", "--dsigma", "--dref", "--amplitudes",
                  "--target-u", "--target-fc", "--target-w", "--target-margin")
#: the second inputs of the actuation chains (graspkit.model.actuation), as analyze options
ACTUATION_INPUTS = ("dsigma_r", "deta", "dq_r", "dtau", "dsigma")


def _vector(text: str) -> list[float]:
    """Numbers separated by commas and/or spaces ("1,0,-0.5", "1 0 -0.5", "1, 0"); an empty entry
    ("1,,0") is refused rather than dropped."""
    import re

    entries = [e.strip() for e in re.split(r"\s*,\s*|\s+", text.strip())] if text.strip() else []
    if not entries or any(e == "" for e in entries):
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas or spaces like 1,0,-0.5; got {text!r}"
                                         + (" (an empty entry)" if entries else ""))
    try:
        values = [float(e) for e in entries]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas or spaces like 1,0,-0.5; got {text!r}") from None
    return values  # non-finite values are refused where the input is named


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="graspkit",
        description="Quasi-static analysis of robotic hands underactuated by soft synergies.",
    )
    parser.add_argument("--version", action="version", version=f"graspkit {__version__}")
    parser.add_argument("--allow-code", action="store_true", help="let specs run code (synergy.function) from outside "
                        "their own folder (also GRASPKIT_ALLOW_CODE=1); accepted anywhere on the line")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    a = sub.add_parser(
        "analyze",
        help="FGM, canonical form and solution-space decomposition of a grasp",
        description="Analyze a grasp given as a spec (.toml beside an MJCF scene) or as a matrix file "
        "(.npz or .mat holding G, J, S, Kc, Kq, Ks and optionally Qj, Uj, Ug, Sigma, Qg; or another actuation "
        "chain's matrices, see graspkit.io.matrixfile).",
    )
    a.add_argument("file", metavar="FILE", help="grasp spec (.toml) or matrix file (.npz, .mat)")
    a.add_argument("--json", action="store_true", help="print a JSON document instead of the report")
    a.add_argument("--dw", type=_vector, metavar="a,b,..", help="external wrench variation (input)")
    a.add_argument("--du", type=_vector, metavar="a,b,..", help="object displacement as input instead of dw")
    a.add_argument("--dsigma-r", type=_vector, metavar="a,b,..", help="synergy reference variation (input)")
    a.add_argument("--deta", type=_vector, metavar="a,b,..", help="synergy force as input instead of dsigma_r")
    a.add_argument("--dq-r", type=_vector, metavar="a,b,..", help="joint reference variation (compliant joints alone)")
    a.add_argument("--dtau", type=_vector, metavar="a,b,..", help="joint torque as input (compliant joints alone)")
    a.add_argument("--dsigma", type=_vector, metavar="a,b,..", help="synergy variation (a chain ending on a hard synergy)")
    a.add_argument("--rtol", type=float, default=DEFAULT_RTOL, help=f"relative rank tolerance (default {DEFAULT_RTOL:g})")
    a.add_argument("--exact", action="store_true", help="exact rational RREF (sympy; small problems)")
    a.add_argument("--method", choices=("lu", "gerome-b"), default="lu", help="how the canonical form is computed")
    a.add_argument("--matrices", action="store_true", help="add G, J, Qj, Uj, Ug and the stiffnesses to --json (specs)")
    a.add_argument("--names", choices=("graspkit", "syngrasp"), default="graspkit",
                   help="array names of a matrix file: graspkit's, or SynGrasp's (Ks = contact, Kz = synergy stiffness)")
    e = sub.add_parser(
        "extract",
        help="extract a spec's grasp model to a matrix file",
        description="Extract G, J, the derivative terms and the stiffnesses of a spec into a matrix file "
        "that 'graspkit analyze' reads.",
    )
    e.add_argument("spec", metavar="SPEC.toml")
    e.add_argument("-o", "--output", required=True, metavar="FILE", help="output matrix file (.npz or .mat)")
    e.add_argument("--force", action="store_true", help="overwrite FILE if it exists")

    v = sub.add_parser(
        "validate",
        help="replay predictions in MuJoCo simulation and compare with eq. (18)",
        description="Replay the quasi-static predictions in MuJoCo and report, per variable, the relative "
        "error and the fitted convergence order (2 for a correct linearization). Without inputs, every unit "
        "direction of the actuation's reference input (dsigma_r for the soft synergy) and of dw is validated.",
    )
    v.add_argument("spec", metavar="SPEC.toml")
    v.add_argument("--dw", type=_vector, metavar="a,b,..", help="a wrench input direction")
    v.add_argument("--dref", "--dsigma-r", dest="dref", type=_vector, metavar="a,b,..",
                   help="a direction of the actuation's reference input (dsigma_r, dq_r or dsigma)")
    v.add_argument("--subspace", metavar="NAME", help="replay every basis vector of a subspace (e.g. kinematic_grasp)")
    v.add_argument("--amplitudes", type=_vector, metavar="a1,a2,..", help="amplitudes (default 0.01,0.003,0.001)")
    v.add_argument("--budget", type=float, default=300.0, metavar="SECONDS",
                   help="wall-clock limit of one replay (default 300)")
    v.add_argument("--mode", choices=("statics", "springs", "contacts", "mujoco"), default=None,
                   help="statics: the exact equilibria of graspkit's contact springs by Newton's method (default; "
                        "milliseconds a replay); springs: the same model simulated to rest; contacts: MuJoCo's own "
                        "contacts (the default for a rolling-contact spec); mujoco: MuJoCo's contacts and the hand as "
                        "MuJoCo simulates the MJCF (its actuators, springs, equalities, limits, gravity)")
    v.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes the simulations' replays run on (default: every core; 1: one after the other)")
    v.add_argument("--rrd", metavar="FILE", help="write a Rerun recording of the replays")
    v.add_argument("--force", action="store_true", help="overwrite the recording if it exists")
    v.add_argument("--json", action="store_true", help="print a JSON document instead of the report")

    an = sub.add_parser("animate", help="record each basis vector of a subspace as a motion and force pattern",
                        description="Write a Rerun recording with each basis vector of a subspace as a loop of motion and "
                        "contact forces (like the paper's Fig. 3 plates).")
    an.add_argument("spec", metavar="SPEC.toml")
    an.add_argument("--subspace", required=True, metavar="NAME")
    an.add_argument("--rrd", required=True, metavar="FILE")
    an.add_argument("--force", action="store_true", help="overwrite the recording if it exists")

    st = sub.add_parser("steer", help="steer the grasp along its equilibrium manifold toward a goal (Sec. 5)",
                        description="Follow the equilibrium manifold (eq. 27) from the reference by predictor-corrector "
                        "continuation toward one goal, checking every contact's friction cone at every point.")
    st.add_argument("spec", metavar="SPEC.toml")
    goal = st.add_mutually_exclusive_group(required=True)
    goal.add_argument("--target-u", type=_vector, metavar="a,b,..",
                      help="move the object by du (its virtual chain: x,y,alpha planar; x,y,z,rx,ry,rz spatial), wrench held")
    goal.add_argument("--target-margin", type=float, metavar="M",
                      help="scale the internal forces until the smallest friction margin is M [N]")
    goal.add_argument("--target-fc", type=_vector, metavar="a,b,..",
                      help="move the contact forces toward this pattern (absolute, in fc order) by internal forces")
    goal.add_argument("--load", type=float, metavar="K",
                      help="load the object up to K times its reference external load w0 (e.g. its weight), holding it")
    goal.add_argument("--target-w", type=_vector, metavar="a,b,..", help="load the object by dw, holding it")
    st.add_argument("--steps", type=int, default=20, help="steps along the path, at least (default 20)")
    st.add_argument("--budget", type=float, default=120.0, help="wall-clock limit for the whole path [s] (default 120)")
    st.add_argument("--json", action="store_true",
                    help="print {reached, stopped, path: [{inputs, u, q, fc, residual, margins, cond}, ..]}")
    st.add_argument("--rrd", metavar="FILE", help="write a Rerun recording of the path (timeline 'step')")
    st.add_argument("--png", metavar="FILE", help="write a filmstrip picture of the path")
    st.add_argument("--force", action="store_true", help="overwrite the recording or picture if it exists")

    op = sub.add_parser("optimize", help="the reference input whose internal forces keep the contacts furthest inside "
                        "their friction cones", description="Contact-force optimization over the controllable internal "
                        "forces: fc = fc0 - W_f dw - R_f y, y the chain's reference input (graspkit.quality.optimization).")
    op.add_argument("file", metavar="FILE", help="grasp spec (.toml) or matrix file (.npz, .mat)")
    op.add_argument("--mu", type=float, help="friction coefficient of every contact (default: a spec's MJCF; required "
                    "for a matrix file)")
    op.add_argument("--fmin", type=float, default=0.0, help="smallest normal force [N] (default 0)")
    op.add_argument("--fmax", type=float, help="largest normal force [N] (default 10 x the largest preload component)")
    op.add_argument("--dw", type=_vector, metavar="a,b,..", help="external wrench variation to hold")
    op.add_argument("--method", choices=("socp", "barrier"), default="socp",
                    help="socp: maximize the smallest friction margin (exact); barrier: SynGrasp's SGVcost")
    op.add_argument("--json", action="store_true", help="print a JSON document instead of the report")
    op.add_argument("--rrd", metavar="FILE", help="write a Rerun recording: friction cones, forces before and after")
    op.add_argument("--png", metavar="FILE", help="write a picture: friction cones, forces before and after")
    op.add_argument("--force", action="store_true", help="overwrite the recording or picture if it exists")
    op.add_argument("--names", choices=("graspkit", "syngrasp"), default="graspkit", help="array names of a matrix file")

    ql = sub.add_parser("quality", help="quality indices, ellipsoids, grasp wrench space and classification",
                        description="The quality measures of a grasp (graspkit.quality): from a spec, or from a matrix "
                        "file's G and J (and S) alone, e.g. a SynGrasp .mat without stiffness.")
    ql.add_argument("file", metavar="FILE", help="grasp spec (.toml) or matrix file (.npz, .mat)")
    ql.add_argument("--mu", type=float, help="friction coefficient for the grasp wrench space (default: a spec's "
                    "MJCF; a matrix file needs it)")
    ql.add_argument("--json", action="store_true", help="print {quality, classification} as JSON")
    ql.add_argument("--names", choices=("graspkit", "syngrasp"), default="graspkit", help="array names of a matrix file")

    vw = sub.add_parser("view", help="open a recording in the Rerun viewer")
    vw.add_argument("rrd", metavar="FILE.rrd")
    vw.add_argument("--web", action="store_true", help="serve a web viewer on 127.0.0.1 instead of a native window")
    vw.add_argument("--port", type=int, default=9090, help="web viewer HTTP port (default 9090)")
    vw.add_argument("--grpc-port", type=int, default=9876, help="port of the recording server behind it (default 9876)")

    r = sub.add_parser("render", help="draw the grasp with contact frames and forces to a PNG")
    r.add_argument("spec", metavar="SPEC.toml")
    r.add_argument("-o", "--output", required=True, metavar="FILE.png")
    r.add_argument("--width", type=int, default=960)
    r.add_argument("--height", type=int, default=720)
    r.add_argument("--force", action="store_true", help="overwrite FILE.png if it exists")

    rp = sub.add_parser("report", help="one self-contained HTML page: pictures, tables, subspaces, validation, quality",
                        description="Write a report a person can send: the grasp's picture, its contacts, the FGM summary "
                        "and subspace dimensions, a strip of pictures per subspace, the validation's convergence plot, the "
                        "quality measures and a steered path, in one HTML file with its images embedded.")
    rp.add_argument("spec", metavar="SPEC.toml")
    rp.add_argument("-o", "--output", required=True, metavar="REPORT.html")
    rp.add_argument("--mode", default="statics", choices=("statics", "springs"),
                    help="the validation's replay (default statics: exact equilibria, milliseconds each)")
    rp.add_argument("--force", action="store_true", help="overwrite REPORT.html if it exists")

    b = sub.add_parser("batch", help="analyze many grasps (specs x configurations) locally or on a Ray cluster",
                       description="Analyze every configuration of every spec of INPUT (a spec with its CONFIGS file, "
                       "a folder of specs with their configurations beside them, or a list file); one row of results "
                       "per grasp, streamed to RESULTS. The README's 'Batches' section has the formats and the columns.")
    b.add_argument("input", metavar="INPUT", help="SPEC.toml, a folder of specs, or a list file (.txt)")
    b.add_argument("configs", metavar="CONFIGS", nargs="?", default=None,
                   help="the spec's configurations (.npz qpos/object_pose, .csv or .parquet by joint name); "
                   "default: its reference alone")
    b.add_argument("-o", "--output", required=True, metavar="RESULTS", help="results file (.parquet or .npz)")
    b.add_argument("--engine", default="local", help="local (a process pool, the default) or ray")
    b.add_argument("--address", default=None, help="a Ray cluster to join (ray start --head); default: Ray starts "
                   "a local one")
    b.add_argument("--workers", type=int, default=None, help="processes or actors (default: the cores)")
    b.add_argument("--quality", action="store_true", help="add the quality indices to every row")
    b.add_argument("--resume", action="store_true", help="continue RESULTS: skip the rows already in it")
    b.add_argument("--force", action="store_true", help="overwrite RESULTS if it exists (start over)")
    b.add_argument("--chunk", type=int, default=None, help="rows per chunk (default: from the measured overhead)")
    b.add_argument("--row-budget", type=float, default=60.0, metavar="SECONDS",
                   help="wall-clock limit of one row (default 60)")

    y = sub.add_parser("symbolic", help="the cFGM blocks in symbolic form (GEROME-B on block symbols)",
                       description="Run GEROME-B (Algorithm 1) on the FGM's block symbols and print every W and R "
                       "block of eq. (19) as an expression in G, J, S and the stiffnesses.")
    y.add_argument("--latex", action="store_true", help="LaTeX instead of plain text")
    y.add_argument("--expand", action="store_true", help="every block written out in full (default: in terms of "
                   "their common sub-expressions, each named once)")
    y.add_argument("--json", action="store_true", help="a JSON document {W: {..}, R: {..}} of sympy strings")
    y.add_argument("--inputs", default=None, help="the input choice (footnote 5), e.g. u,eta (default: w and the "
                   "chain's reference)")
    y.add_argument("--actuation", default=None, metavar="PART,..",
                   help="the actuation chain, e.g. compliant_joints,adaptive_synergy (default: soft_synergy)")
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


def cmd_analyze(args) -> int:
    from .analysis import analyze

    values = {k: getattr(args, k) for k in ("dw", "du", *ACTUATION_INPUTS) if getattr(args, k) is not None}
    options = dict(rtol=args.rtol, exact=args.exact, method=args.method, source=args.file)
    if args.file.lower().endswith(".toml"):
        from .scene.grasp import load_grasp

        grasp = load_grasp(args.file, progress=_progress)
        given = values or dict(grasp.spec.inputs.values)
        inputs = grasp.inputs
        extra = grasp.extra(matrices=args.matrices, check=True)
        warn_hand(args.file, extra["hand_check"])
        result = analyze(grasp.model, inputs=inputs, values=given, extra=extra,
                         quality=True, cones=grasp.friction_cones(), **options)
    else:
        from .io.matrixfile import load_matrix_file

        if args.matrices:
            raise InputError("--matrices is for specs (.toml); a matrix file already holds the matrices")
        model = load_matrix_file(args.file, names=args.names,
                                 warn=lambda m: print(f"graspkit: warning: {m}", file=sys.stderr))
        result = analyze(model, values=values, quality=True, **options)
    print(json.dumps(result.to_dict(), indent=1) if args.json else result.report())
    return 0


def cmd_extract(args) -> int:
    from .io.matrixfile import save_matrix_file
    from .scene.grasp import load_grasp

    _refuse_existing(args.output, args.force)
    grasp = load_grasp(args.spec, progress=_progress)
    path = save_matrix_file(args.output, grasp.model, force=args.force, extra={"normals": grasp.friction_cones().normals})
    print(f"graspkit: wrote {path} ({len(grasp.contacts)} contacts, {len(grasp.joints)} joints)", file=sys.stderr)
    return 0


def cmd_validate(args) -> int:
    from .scene.grasp import load_grasp
    from .sim.parallel import check_workers
    from .sim.validation import DEFAULT_AMPLITUDES, default_mode, input_cases, make_replay, subspace_cases, validate

    _refuse_existing(args.rrd, args.force)
    grasp = load_grasp(args.spec, progress=_progress)
    cases = None
    if args.subspace is not None:
        if args.dw is not None or args.dref is not None:
            raise InputError("give --subspace or an input direction (--dw, --dref), not both")
        cases = subspace_cases(grasp, args.subspace)
    elif args.dw is not None or args.dref is not None:
        cases = input_cases(grasp, dw=args.dw, dref=args.dref, names=("--dw", "--dref"))
    amplitudes = args.amplitudes if args.amplitudes is not None else DEFAULT_AMPLITUDES
    bad = [a for a in amplitudes if not 0 < a <= 1]
    if bad:
        raise InputError(f"--amplitudes {', '.join(f'{a:g}' for a in bad)}: an amplitude scales a unit input direction, "
                         "expected 0 < a <= 1 (small, e.g. 0.01,0.003,0.001: the linearization's regime)")
    if not args.budget > 0:
        raise InputError(f"--budget must be positive seconds, got {args.budget}")
    check_workers(args.workers)
    mode = args.mode or default_mode(grasp)
    replay = make_replay(grasp, mode)
    replay.budget = args.budget
    hooks = {}
    recorder = None
    if args.rrd:
        from .io.recording import Recorder, ValidationRecording

        recorder = Recorder(args.rrd, force=args.force)
        logging = ValidationRecording(recorder, replay)
        hooks = dict(on_case=logging.start_case, on_frame=logging.frame, frame_every=logging.frame_every)
    try:
        result = validate(grasp, mode=mode, cases=cases, amplitudes=amplitudes, progress=_progress, replay=replay,
                          workers=args.workers, **hooks)
        if recorder is not None:
            logging.finish(result)
    except BaseException:  # a failure or Ctrl-C leaves no partial recording behind
        if recorder is not None:
            recorder.abort()
        raise
    if recorder is not None:
        recorder.close()
        _progress(f"wrote {args.rrd}")
    print(json.dumps(result.to_dict(), indent=1) if args.json else result.report())
    if not result.all_settled:
        _progress(f"error: {len(result.failed)} replay(s) did not finish (see above); the first: {result.failed[0]}"
                  if result.failed else "error: some replays did not settle (see 'settled' above)")
        return 1
    for what, found in (("the prediction disagrees with the replay", result.disagreements()),
                        ("the replay cannot confirm the prediction", result.unconfirmed())):
        if found:
            _progress(f"error: {what}: {'; '.join(found[:3])}" + (f" (and {len(found) - 3} more)" if len(found) > 3 else ""))
            return 1
    return 0


def cmd_animate(args) -> int:
    from .analysis import analyze
    from .io.recording import Recorder, record_subspace
    from .scene.grasp import load_grasp

    _refuse_existing(args.rrd, args.force)
    grasp = load_grasp(args.spec, progress=_progress)
    sub = analyze(grasp.model).decomposition[args.subspace]
    if sub.dim == 0:
        raise InputError(f"subspace {args.subspace!r} is empty (dim 0) for this grasp: nothing to animate")
    with Recorder(args.rrd, force=args.force) as recorder:
        record_subspace(recorder, grasp, sub)
    _progress(f"wrote {args.rrd}: {sub.dim} basis vector(s) of {args.subspace}")
    return 0


def cmd_symbolic(args) -> int:
    from .algebra.symbolic import symbolic_gerome_b

    inputs = None if args.inputs is None else tuple(x.strip() for x in args.inputs.split(","))
    parts = None if args.actuation is None else [x.strip() for x in args.actuation.split(",") if x.strip()]
    result = symbolic_gerome_b(inputs=inputs, actuation_parts=parts, progress=_progress)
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


COMMANDS = {"symbolic": cmd_symbolic, "batch": cmd_batch, "extract": cmd_extract, "validate": cmd_validate,
            "animate": cmd_animate, "steer": cmd_steer, "optimize": cmd_optimize,
            "quality": cmd_quality, "view": cmd_view, "render": cmd_render, "report": cmd_report}


def _parse(argv: list[str]) -> argparse.Namespace:
    """Parse; an unknown option is reported with the usage of its own command."""
    parser = _parser()
    if "--allow-code" in argv:  # accepted anywhere on the line: specs may run code from outside their folder
        from .scene.user_code import allow_code

        allow_code()
        argv = [a for a in argv if a != "--allow-code"]
    args, extra = parser.parse_known_args(argv)
    if extra:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        sub.choices[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = _parse(_join_negative_vectors(sys.argv[1:] if argv is None else argv))
    choose_gl(args.command)
    from ._threads import limit_process

    limit_process()  # the command's own process: small dense algebra runs fastest on one BLAS thread
    try:
        if args.command not in ("symbolic", "view"):
            mujoco_quietly()
        if args.command == "analyze":
            if not (0 < args.rtol < 1):
                raise InputError(f"--rtol must be in (0, 1); got {args.rtol}")
            return cmd_analyze(args)
        return COMMANDS[args.command](args)
    except GraspkitError as exc:
        print(f"graspkit: error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        if exc.name != "sympy":
            raise
        print("graspkit: error: this needs sympy (pip install 'graspkit[symbolic]')", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("graspkit: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. piped into head: stop quietly
        sys.stdout = open(os.devnull, "w")
        return 0
    return 2  # pragma: no cover - argparse enforces a command


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
