"""`tmaze batch`: run a sweep spec unattended, resumable and safe to interrupt."""

import sys

from tmaze.cli.common import make_subparser, positive_int


def add_batch_parser(subparsers) -> None:
    p = make_subparser(
        subparsers,
        "batch",
        help="run a sweep spec unattended: resumable, safe to interrupt",
        description="Run every job of a sweep spec (TOML, or JSON when named *.json): mazes x the "
        "cross product of the [config] lists x repeats. Each finished job appends one "
        "JSON line to the results file, fsynced, so a crash loses at most the "
        "running jobs; running the same command again skips the jobs already "
        "recorded. Progress goes to stderr (a bar on a terminal, plain lines in a "
        "log), nothing to stdout. "
        "SIGINT, SIGTERM and SIGHUP stop after writing what finished (exit 130, 143, "
        "129); exit 1 when some job failed, 0 when all succeeded.",
        examples="""
  tmaze batch bench/sweep-example.toml --dry-run
  tmaze batch sweep.toml -o results.jsonl
  nohup tmaze batch sweep.toml --workers 2 > batch.log 2>&1 &
  ssh lab 'tmaze batch sweep.toml -o results.jsonl' && scp lab:results.jsonl .
  tmaze report results.jsonl
  tmaze batch sweep.toml --scheduler tcp://10.0.0.5:8786
""",
    )
    p.add_argument("spec", metavar="SPEC", help="sweep spec file (TOML; JSON when named *.json)")
    p.add_argument(
        "-o",
        "--output",
        metavar="FILE",
        help="results file, JSON lines (default: the spec's `output`, relative to the "
        "spec's folder, else SPEC with .jsonl)",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="list the jobs on stdout (job_id, todo/done/failed, maze, values, seed); run nothing",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="skip the jobs already recorded (what re-running always does; for scripts "
        "that want to say so)",
    )
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="run the jobs recorded as failed again (their failed lines are removed)",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        metavar="N",
        help="run N jobs at once in local processes, each with cores/N Taichi "
        "threads unless the spec sets threads (default: 1, in this process)",
    )
    where.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="send the jobs to a running Dask distributed scheduler (needs "
        "tmaze[cluster]); the results are written here",
    )
    p.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="no progress lines (failures and the summary still go to stderr)",
    )
    p.set_defaults(func=cmd_batch)


def cmd_batch(args) -> int:
    import signal

    from tmaze import batch

    spec = batch.load_spec(args.spec, output=args.output)
    if args.dry_run:
        records, _ = batch.read_results(spec.output)
        sys.stdout.write("".join(line + "\n" for line in batch.list_jobs(spec, records)))
        todo = len(batch.pending_jobs(spec.jobs, records))
        print(
            f"tmaze batch: {len(spec.jobs)} jobs, {len(spec.jobs) - todo} already in "
            f"{spec.output}, {todo} to run",
            file=sys.stderr,
        )
        return 0
    summary = batch.run_sweep(
        spec,
        workers=args.workers,
        scheduler=args.scheduler,
        retry_failed=args.retry_failed,
        reporter=batch.Reporter(0, quiet=args.quiet),
    )
    text = (
        f"{summary.ran} jobs run, {summary.skipped} already recorded, {summary.failed} "
        f"failed, of {summary.total}; results in {spec.output}"
    )
    if summary.signum:
        text = (
            f"stopped by {signal.Signals(summary.signum).name}: {text}; run the same command "
            "again to resume"
        )
    try:
        print(f"tmaze batch: {text}", file=sys.stderr)
    except OSError:  # stderr's reader (an SSH session) is gone; the results file says it all
        pass
    return summary.exit_status
