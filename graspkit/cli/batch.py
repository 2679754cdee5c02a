"""graspkit batch: many grasps (specs x configurations) analyzed on a process pool or a Ray cluster."""

from __future__ import annotations

from .common import progress


def add_parser(sub) -> None:
    p = sub.add_parser("batch", help="analyze many grasps (specs x configurations) locally or on a Ray cluster",
                       description="Analyze every configuration of every spec of INPUT (a spec with its CONFIGS file, "
                       "a folder of specs with their configurations beside them, or a list file); one row of results "
                       "per grasp, streamed to RESULTS. docs/guides/batches.md has the formats and the columns.")
    p.add_argument("input", metavar="INPUT", help="SPEC.toml, a folder of specs, or a list file (.txt)")
    p.add_argument("configs", metavar="CONFIGS", nargs="?", default=None,
                   help="the spec's configurations (.npz qpos/object_pose, .csv or .parquet by joint name); "
                   "default: its reference alone")
    p.add_argument("-o", "--output", required=True, metavar="RESULTS", help="results file (.parquet or .npz)")
    p.add_argument("--engine", default="local", help="local (a process pool, the default) or ray")
    p.add_argument("--address", default=None, help="a Ray cluster to join (ray start --head); default: Ray starts "
                   "a local one")
    p.add_argument("--workers", type=int, default=None, help="processes or actors (default: the cores)")
    p.add_argument("--quality", action="store_true", help="add the quality indices to every row")
    p.add_argument("--resume", action="store_true", help="continue RESULTS: skip the rows already in it")
    p.add_argument("--force", action="store_true", help="overwrite RESULTS if it exists (start over)")
    p.add_argument("--chunk", type=int, default=None, help="rows per chunk (default: from the measured overhead)")
    p.add_argument("--row-budget", type=float, default=60.0, metavar="SECONDS",
                   help="wall-clock limit of one row (default 60)")


def run(args) -> int:
    from ..batch import run_batch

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
