"""graspkit validate: the predictions replayed (statics, springs, MuJoCo's contacts or its whole hand) and compared."""

from __future__ import annotations

import json

from ..errors import InputError
from .common import progress, refuse_existing, vector


def add_parser(sub) -> None:
    p = sub.add_parser(
        "validate",
        help="replay predictions in MuJoCo simulation and compare with eq. (18)",
        description="Replay the quasi-static predictions in MuJoCo and report, per variable, the relative "
        "error and the fitted convergence order (2 for a correct linearization). Without inputs, every unit "
        "direction of the actuation's reference input (dsigma_r for the soft synergy) and of dw is validated.",
    )
    p.add_argument("spec", metavar="SPEC.toml")
    p.add_argument("--dw", type=vector, metavar="a,b,..", help="a wrench input direction")
    p.add_argument("--dref", "--dsigma-r", dest="dref", type=vector, metavar="a,b,..",
                   help="a direction of the actuation's reference input (dsigma_r, dq_r or dsigma)")
    p.add_argument("--subspace", metavar="NAME", help="replay every basis vector of a subspace (e.g. kinematic_grasp)")
    p.add_argument("--amplitudes", type=vector, metavar="a1,a2,..", help="amplitudes (default 0.01,0.003,0.001)")
    p.add_argument("--budget", type=float, default=300.0, metavar="SECONDS",
                   help="wall-clock limit of one replay (default 300)")
    p.add_argument("--mode", choices=("statics", "springs", "contacts", "mujoco"), default=None,
                   help="statics: the exact equilibria of graspkit's contact springs by Newton's method (default; "
                        "milliseconds a replay); springs: the same model simulated to rest; contacts: MuJoCo's own "
                        "contacts (the default for a rolling-contact spec); mujoco: MuJoCo's contacts and the hand as "
                        "MuJoCo simulates the MJCF (its actuators, springs, equalities, limits, gravity)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes the simulations' replays run on (default: every core; 1: one after the other)")
    p.add_argument("--rrd", metavar="FILE", help="write a Rerun recording of the replays")
    p.add_argument("--force", action="store_true", help="overwrite the recording if it exists")
    p.add_argument("--json", action="store_true", help="print a JSON document instead of the report")


def run(args) -> int:
    from ..scene.grasp import load_grasp
    from ..sim.parallel import check_workers
    from ..sim.validation import DEFAULT_AMPLITUDES, default_mode, input_cases, make_replay, subspace_cases, validate

    refuse_existing(args.rrd, args.force)
    grasp = load_grasp(args.spec, progress=progress)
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
        from ..io.recording import Recorder, ValidationRecording

        recorder = Recorder(args.rrd, force=args.force)
        logging = ValidationRecording(recorder, replay)
        hooks = dict(on_case=logging.start_case, on_frame=logging.frame, frame_every=logging.frame_every)
    try:
        result = validate(grasp, mode=mode, cases=cases, amplitudes=amplitudes, progress=progress, replay=replay,
                          workers=args.workers, **hooks)
        if recorder is not None:
            logging.finish(result)
    except BaseException:  # a failure or Ctrl-C leaves no partial recording behind
        if recorder is not None:
            recorder.abort()
        raise
    if recorder is not None:
        recorder.close()
        progress(f"wrote {args.rrd}")
    print(json.dumps(result.to_dict(), indent=1) if args.json else result.report())
    if not result.all_settled:
        progress(f"error: {len(result.failed)} replay(s) did not finish (see above); the first: {result.failed[0]}"
                  if result.failed else "error: some replays did not settle (see 'settled' above)")
        return 1
    for what, found in (("the prediction disagrees with the replay", result.disagreements()),
                        ("the replay cannot confirm the prediction", result.unconfirmed())):
        if found:
            progress(f"error: {what}: {'; '.join(found[:3])}" + (f" (and {len(found) - 3} more)" if len(found) > 3 else ""))
            return 1
    return 0
