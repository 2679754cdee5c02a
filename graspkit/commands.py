"""The bodies of the heavier ``graspkit`` commands (batch, view, steer, optimize, quality), and the
helpers every command shares: a thin face over :mod:`graspkit.batch`, :mod:`graspkit.sim.steering`
and :mod:`graspkit.quality`."""

from __future__ import annotations

import dataclasses
import json
import os
import sys

from .errors import InputError

MAX_PIXELS = 8192  # offscreen framebuffers larger than this fail on common GL drivers
#: MuJoCo's warnings in a command (kept out of MUJOCO_LOG.TXT in the user's folder)
MUJOCO_WARNINGS: list[str] = []

__all__ = ["choose_gl", "progress", "refuse_existing", "mujoco_quietly", "cmd_render", "cmd_report", "run_viewer", "cmd_view", "view_command", "viewer_url", "cmd_batch",
           "cmd_steer", "cmd_optimize", "optimum_report", "cmd_quality"]


def progress(message: str) -> None:
    print(f"graspkit: {message}", file=sys.stderr)


def warn_hand(path, check: dict) -> None:
    """One warning line on stderr when a spec's model of the hand is not MuJoCo's (its hand check)."""
    if not check["agrees"]:
        print(f"graspkit: warning: {path}: graspkit's model of the hand is not the hand MuJoCo simulates (max relative "
              f"difference {check['max_relative_difference']:.2g}; see 'hand model vs MuJoCo's forces' in the report)",
              file=sys.stderr)


def refuse_existing(path, force: bool) -> None:
    """Before any slow work: a file the user has is never overwritten without --force, and the
    output's folder exists and can be written to."""
    from pathlib import Path

    from .io.atomic import check_writable

    if not path:
        return
    if Path(path).exists() and not Path(path).is_dir() and not force:
        raise InputError(f"{path} exists; refusing to overwrite it (pass --force)")
    check_writable(path)


def cmd_batch(args) -> int:
    from .batch import run_batch

    report = run_batch(args.input, args.configs, output=args.output, engine=args.engine, workers=args.workers,
                       address=args.address, quality=args.quality, resume=args.resume, force=args.force,
                       chunk=args.chunk, row_budget=args.row_budget, progress=progress)  # Ctrl-C, SIGTERM: rows kept
    progress(report.summary())
    kept = f" ({report.skipped} from the earlier run kept)" if report.skipped else ""
    if report.interrupted:
        progress(f"interrupted: wrote {args.output} with the {report.done} rows finished{kept}; "
                 f"{report.total - report.skipped - report.done} left (--resume continues)")
        return 130
    progress(f"wrote {args.output}: {report.done} rows ({report.failed} failed){kept}, {report.rate:.1f} grasps/s")
    if report.done and report.failed == report.done:
        progress("error: every row failed (the 'error' column says why)")
        return 1
    return 0


def view_command(path: str, *, web: bool, port: int = 9090, grpc_port: int = 9876) -> list[str]:
    """The ``rerun`` command that opens ``path``; with ``web``, a web viewer on 127.0.0.1:``port``
    fed by a recording server on 127.0.0.1:``grpc_port``."""
    cmd = [_rerun_binary() or sys.executable, *([] if _rerun_binary() else ["-m", "rerun"]), path]
    if web:
        cmd += ["--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(port), "--port", str(grpc_port)]
    return cmd


def _rerun_binary() -> str | None:
    """The viewer's executable, run directly so that it dies with graspkit (``python -m rerun``
    starts it as a child of its own, which outlives a killed parent); None: through Python."""
    import importlib.util

    spec = importlib.util.find_spec("rerun_cli")
    if os.environ.get("RERUN_CLI_PATH") or spec is None or not spec.origin or not sys.platform.startswith("linux"):
        return os.environ.get("RERUN_CLI_PATH") or None
    exe = os.path.join(os.path.dirname(spec.origin), "rerun")
    return exe if os.access(exe, os.X_OK) else None


#: the commands that may draw with MuJoCo's offscreen renderer (io.render): only they set up EGL
RENDERING = ("render", "report", "steer", "optimize")


def choose_gl(command: str) -> None:
    """MUJOCO_GL for ``command``, when the user has not set it (MuJoCo reads it on import):
    ``disable`` where nothing renders (no glfw or EGL to import: 40-130 ms), else ``egl`` without
    a display."""
    if "MUJOCO_GL" in os.environ:
        return
    if command not in RENDERING:
        os.environ["MUJOCO_GL"] = "disable"
    elif not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"


def mujoco_quietly() -> None:
    """MuJoCo imported with a clear error for a bad MUJOCO_GL, its warnings kept out of the user's
    folder (MuJoCo writes MUJOCO_LOG.TXT into the working directory otherwise): graspkit reports
    what they mean (a diverged replay, ...) itself; the last ones are in graspkit.commands.MUJOCO_WARNINGS."""
    try:
        import mujoco
    except RuntimeError as exc:
        if "MUJOCO_GL" in str(exc):
            raise InputError(f"MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} is not a MuJoCo rendering backend; expected "
                             "egl, osmesa or glfw, or leave it unset") from None
        raise
    mujoco.set_mju_user_warning(lambda text: MUJOCO_WARNINGS.append(str(text).strip()))



def cmd_render(args) -> int:
    from .io.render import render_grasp
    from .scene.grasp import load_grasp

    refuse_existing(args.output, args.force)
    for name, value in (("--width", args.width), ("--height", args.height)):
        if not 16 <= value <= MAX_PIXELS:
            raise InputError(f"{name} {value}: a picture is 16 to {MAX_PIXELS} pixels wide and high")
    grasp = load_grasp(args.spec, progress=progress)
    path = render_grasp(grasp, args.output, width=args.width, height=args.height, force=args.force)
    progress(f"wrote {path}")
    return 0


def cmd_report(args) -> int:
    """graspkit report: the analysis, pictures, validation, quality and a steered path in one page."""
    from .analysis import analyze
    from .io.render import grasp_image, subspace_strip
    from .io.report import _require_matplotlib, write_report
    from .scene.grasp import load_grasp
    from .sim.manifold import Manifold
    from .sim.validation import validate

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

    from .io.render import path_image
    from .sim.steering import LoadPath, ObjectMotion, steer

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


def cmd_view(args) -> int:
    from pathlib import Path

    path = Path(args.rrd)
    if path.suffix != ".rrd" or not path.is_file():
        raise InputError(f"{path}: no such recording (a .rrd file written by graspkit validate --rrd or animate)")
    with open(path, "rb") as f:
        magic = f.read(4)
    if magic[:3] != b"RRF":  # every Rerun recording file starts with its magic, RRF0..RRF2
        raise InputError(f"{path}: not a Rerun recording (it does not start with Rerun's file magic 'RRF'); "
                         "expected a .rrd file written by graspkit validate --rrd, animate or steer --rrd")
    if not args.web and not os.environ.get("DISPLAY") and sys.platform.startswith("linux"):
        raise InputError("no display for a native viewer here; use --web to serve a web viewer on 127.0.0.1")
    if args.web:
        for option, port in (("--port", args.port), ("--grpc-port", args.grpc_port)):
            _check_port_free(port, option)
        # the page that shows the recording, not the viewer's empty welcome page
        progress(f"serving {path} at {viewer_url(args.port, args.grpc_port)} (Ctrl-C to stop)")
    env = dict(os.environ, RUST_LOG=os.environ.get("RUST_LOG", "warn"))  # the viewer's INFO lines stay out
    return run_viewer(view_command(str(path), web=args.web, port=args.port, grpc_port=args.grpc_port), env)


def _check_port_free(port: int, option: str) -> None:
    import socket

    if not 0 < port < 65536:
        raise InputError(f"{option} {port}: expected a TCP port (1-65535)")
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            raise InputError(f"port {port} on 127.0.0.1 is in use (another viewer?); choose another with {option}") from None


def viewer_url(port: int, grpc_port: int) -> str:
    """The web viewer's address with the recording server named in it, so that the page opens
    on the recording."""
    return f"http://127.0.0.1:{port}/?url=rerun+http://127.0.0.1:{grpc_port}/proxy"


def run_viewer(command: list[str], env: dict) -> int:
    """Run the viewer in its own session and end it (its whole process group) on every way out:
    Ctrl-C, SIGTERM, SIGHUP, an error; on Linux it also dies with graspkit (SIGKILL included)."""
    import signal
    import subprocess

    from ._process import die_with_parent

    proc = subprocess.Popen(command, env=env, start_new_session=True,
                            preexec_fn=die_with_parent if sys.platform.startswith("linux") else None)

    def stop(signum, frame):
        raise KeyboardInterrupt

    saved = {sig: signal.signal(sig, stop) for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        return proc.wait()
    except KeyboardInterrupt:
        progress("stopped the viewer")
        return 130
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)
        for sig in (signal.SIGTERM, signal.SIGKILL):  # the group: the viewer and what it started
            try:
                os.killpg(proc.pid, sig)
                proc.wait(timeout=5)
                break
            except ProcessLookupError:
                break
            except subprocess.TimeoutExpired:
                continue


def cmd_steer(args) -> int:
    from .scene.grasp import load_grasp
    from .sim.manifold import Manifold
    from .sim.steering import goal_of, steer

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
        from .io.recording import Recorder, record_path

        with Recorder(args.rrd, force=args.force) as recorder:
            record_path(recorder, manifold, path)
        progress(f"wrote {args.rrd}")
    if args.png:
        from .io.render import render_path

        progress(f"wrote {render_path(manifold, path, args.png, force=args.force)}")
    print(json.dumps(path.to_dict(), indent=1) if args.json else path.report())
    return 0 if path.reached else 1


def cmd_optimize(args) -> int:
    import numpy as np

    from .algebra.canonical import canonical_form
    from .algebra.fgm import assemble_fgm
    from .model.friction import cones_for
    from .quality.optimization import optimize_forces

    for out in (args.rrd, args.png):
        refuse_existing(out, args.force)
    grasp = None
    if args.file.endswith(".toml"):
        from .scene.grasp import load_grasp

        grasp = load_grasp(args.file, progress=progress)
        model, fc0 = grasp.model, grasp.fc
        cones = grasp.friction_cones()
        if args.mu is not None:
            cones = dataclasses.replace(cones, mu=np.full(cones.mu.size, args.mu))
    else:
        from .io.matrixfile import contact_normals, load_matrix_file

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
        from .io.recording import Recorder, record_forces

        with Recorder(args.rrd, force=args.force) as recorder:
            record_forces(recorder, grasp, cones, result)
        progress(f"wrote {args.rrd}")
    if grasp is not None and args.png:
        from .io.render import render_forces

        progress(f"wrote {render_forces(grasp, cones, result, args.png, force=args.force)}")
    if args.json:
        print(json.dumps(dict(result.to_dict(), reference_input=reference), indent=1))
    else:
        print(optimum_report(result, reference, dw))
    return 0 if result.feasible else 1


def _input_limits(grasp, cf, dw):
    """The hand's ranges as limits on the optimization's reference input, or None."""
    from .quality.optimization import InputLimits
    from .scene.ranges import range_rows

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


def cmd_quality(args) -> int:
    """The quality measures alone: from a spec, or from a matrix file's G and J (and S), no
    stiffness needed; a file with the whole model gets the ellipsoids too."""
    import numpy as np

    from .errors import MatrixFileError
    from .model.friction import cones_for
    from .quality.classification import classify
    from .quality.indices import quality_indices
    from .quality.summary import GraspQuality
    from .quality.wrench_space import wrench_space

    if args.file.endswith(".toml"):
        from .analysis import analyze
        from .scene.grasp import load_grasp

        grasp = load_grasp(args.file, progress=progress)
        cones = grasp.friction_cones()
        if args.mu is not None:
            cones = dataclasses.replace(cones, mu=np.full(cones.mu.size, args.mu))
        quality = analyze(grasp.model, quality=True, cones=cones).quality
    else:
        from .io.matrixfile import contact_normals, kinematic_arrays, load_matrix_file

        arrays = kinematic_arrays(args.file, names=args.names)
        G, J = arrays["G"], arrays["J"]
        sizes = [int(c) for c in arrays["contact_sizes"]]
        cones, extra = None, []
        if args.mu is not None:
            cones = cones_for(G.shape[0], sizes, args.mu)
            normals = contact_normals(args.file, len(sizes))
            if normals is not None:
                cones = dataclasses.replace(cones, normals=normals)
            else:
                extra.append("no array 'normals' in the file: each contact's normal is taken as its first fc component "
                             "(graspkit's contact frames); give normals for other frames, or the cones are wrong")
        sg = np.linalg.svd(G, compute_uv=False)
        if sg.size < G.shape[0] or sg[-1] <= 1e-12 * sg[0]:  # some object motion no contact sees: no closure
            notes = [f"G is not of full row rank ({sg.size and int(np.sum(sg > 1e-12 * sg[0]))} of {G.shape[0]}): some "
                     "object motion no contact resists, so no force closure, and SynGrasp's indices on G^+ are "
                     "undefined (not computed)"] + extra
            gws = None if cones is None else wrench_space(G, cones)
            quality = GraspQuality(None, None, {}, gws, classify(G, J), tuple(notes))
            return _print_quality(args, quality)
        try:  # the whole model: every measure
            from .analysis import analyze

            quality = analyze(load_matrix_file(args.file, names=args.names), quality=True, cones=cones).quality
        except MatrixFileError:  # G and J only: the kinematic measures
            notes = ["the file holds no stiffness: the ellipsoids are not computed"]
            if cones is None:
                notes.append("the grasp wrench space needs friction coefficients: give --mu")
            quality = GraspQuality(quality_indices(G, J), quality_indices(G, J @ arrays["S"]) if "S" in arrays else None,
                                   {}, wrench_space(G, cones) if cones is not None else None, classify(G, J),
                                   tuple(notes + extra))
        else:
            quality = dataclasses.replace(quality, notes=quality.notes + tuple(extra))
    return _print_quality(args, quality)


def _print_quality(args, quality) -> int:
    if args.json:
        print(json.dumps({"quality": quality.to_dict(), "classification": quality.classification.to_dict()}, indent=1))
    else:
        print("\n".join(quality.report_lines()))
    return 0
