"""`tmaze batch`: run a sweep spec unattended, resumable and safe to interrupt."""

import argparse
import os
import sys

from tmaze.cli.common import declare_paths, make_subparser, positive_int
from tmaze.core.errors import TmazeError


def workers_count(text: str) -> int:
    """argparse type for --workers: an integer 1..MAX_WORKERS (tmaze.core.limits)."""
    from tmaze.core.limits import MAX_WORKERS

    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= MAX_WORKERS:
        raise argparse.ArgumentTypeError(f"expected an integer 1..{MAX_WORKERS}, not {text!r}")
    return value


def retries_count(text: str) -> int:
    """argparse type for --retries: an integer 0..100."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 100:
        raise argparse.ArgumentTypeError(f"expected an integer 0..100, not {text!r}")
    return value


def add_batch_parser(subparsers) -> None:
    p = make_subparser(
        subparsers,
        "batch",
        help="run a sweep spec unattended: resumable, safe to interrupt",
        description="Run every job of a sweep spec (TOML, or JSON when named *.json): mazes x the "
        "cross product of the [config] lists x repeats, or the runs of a built-in experiment "
        '(`experiment = "heuristics"`: `tmaze bench --print-spec` writes one). Each finished '
        "job appends one JSON line to the results file, fsynced, so a crash loses at most the "
        "running jobs; running the same command again skips the jobs already recorded. "
        "Progress goes to stderr (a bar on a terminal, plain lines in a log), nothing to "
        "stdout. SIGINT, SIGTERM and SIGHUP stop after writing what finished (exit 130, 143, "
        "129; a SIGHUP ignored by nohup stays ignored); exit 1 when some job failed, 0 when "
        "all succeeded. --detach runs it in a session of its own and returns at once.",
        examples="""
  tmaze batch bench/sweep-example.toml --dry-run
  tmaze batch sweep.toml -o results.jsonl
  ssh lab 'cd tmaze && .venv/bin/tmaze batch sweep.toml --detach'
  ssh lab 'cd tmaze && .venv/bin/tmaze batch sweep.toml --status'
  tmaze batch sweep.toml --shard 2/3 --retries 1
  tmaze report results.jsonl
  tmaze batch sweep.toml --hosts lab1,lab2,alice@lab3:2222
  tmaze batch sweep.toml --hosts-file hosts.txt --detach
  tmaze batch sweep.toml --scheduler tcp://10.0.0.5:8786
  tmaze bench --sizes 10:55 --print-spec > sizes.toml && tmaze batch sizes.toml --workers 2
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
    _add_run_options(p)
    declare_paths(p, inputs=(("spec", "sweep spec"),))
    p.set_defaults(func=cmd_batch)


def _add_run_options(p) -> None:
    """Where and how the jobs run, and the other modes (status, detach)."""
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=workers_count,
        default=1,
        metavar="N",
        help="run N jobs at once in local processes, each with cores/N Taichi "
        "threads unless the spec sets threads (default: 1, in this process)",
    )
    p.add_argument(
        "--threads",
        type=positive_int,
        metavar="N",
        help="threads of the packed engine, which runs every local job without a time limit "
        "(default: all cores; records are the same for any N)",
    )
    where.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="send the jobs to a running Dask distributed scheduler (needs "
        "tmaze[cluster]); the results are written here",
    )
    where.add_argument(
        "--hosts",
        metavar="HOST[,HOST...]",
        help="run the jobs on these hosts over SSH ([user@]host[:port] or ~/.ssh/config "
        "aliases; needs tmaze[cluster] here and there): a Dask cluster with TLS is started for "
        "the sweep, one worker process per host, and torn down after it; the results are "
        "written here (default: the spec's hosts = [...])",
    )
    where.add_argument(
        "--hosts-file",
        metavar="FILE",
        help="as --hosts, one host a line, with :N at the end for N worker processes there",
    )
    p.add_argument(
        "--remote-python",
        metavar="PATH",
        help="with --hosts: the Python that has tmaze on the hosts (default: this one's path "
        "where it exists there, else python3)",
    )
    p.add_argument(
        "--scheduler-host",
        metavar="HOST",
        help="with --hosts: run the Dask scheduler on HOST over SSH (default: in this process)",
    )
    p.add_argument(
        "--retries",
        type=retries_count,
        default=0,
        metavar="N",
        help="run a failed job up to N more times before recording it as failed (default: 0)",
    )
    p.add_argument(
        "--shard",
        metavar="K/N",
        help="run only the K-th of N disjoint parts of the jobs (split by job_id, the same on "
        "every host); the results go to STEM.K-of-N.jsonl unless -o is given; merge the "
        "parts with `tmaze report a.jsonl b.jsonl ...`",
    )
    p.add_argument(
        "--status",
        action="store_true",
        help="print where the sweep stands (jobs, done, failed, to do; while it runs: the "
        "running jobs, the writer's pid and host, the time left); run nothing",
    )
    p.add_argument("--json", action="store_true", help="with --status: one JSON object on stdout")
    p.add_argument(
        "--detach",
        action="store_true",
        help="start the sweep in a session of its own (it survives a closed terminal or SSH "
        "connection) with its log in STEM.log and its pid in STEM.pid, and return at once",
    )
    p.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="no progress lines (failures and the summary still go to stderr)",
    )


def _load(args):
    from dataclasses import replace

    from tmaze import batch

    if args.scheduler is not None:  # `--scheduler ''` is a mistake, not "no scheduler"
        from tmaze.batch.executors import check_scheduler

        check_scheduler(args.scheduler)  # before anything is planned or written
    if args.threads is not None:
        from tmaze.engine.runtime import check_threads

        check_threads(args.threads)  # else every job fails on it, each recorded as failed
    if args.json and not args.status:
        raise TmazeError("--json goes with --status")
    spec = batch.load_spec(args.spec, output=args.output)
    if args.shard is not None:  # `--shard ''` is a mistake, not "no shard"
        k, n = batch.parse_shard(args.shard)
        spec = batch.shard(spec, k, n)
        if not args.output:
            stem, ext = os.path.splitext(spec.output)
            spec = replace(spec, output=f"{stem}.{k}-of-{n}{ext or '.jsonl'}")
    _refuse_overwriting_inputs(args, spec)
    return spec


def _refuse_overwriting_inputs(args, spec) -> None:
    """The results file (and with --detach its log and pidfile) may be neither the spec nor one
    of its maze files: a resume repairs the results file in place."""
    from tmaze.batch.detach import log_and_pid_paths
    from tmaze.core.io import check_distinct, check_output

    inputs = [("sweep spec", args.spec)]
    inputs += [
        ("maze file", p) for p in sorted({j.maze.source for j in spec.jobs}) if os.path.isfile(p)
    ]
    outputs = [("results file", spec.output)]
    if args.detach:
        log, pid = log_and_pid_paths(spec.output)
        check_output(log, "log")  # a FIFO there would block the start
        check_output(pid, "pidfile")
        outputs += [("log", log), ("pidfile", pid)]
    check_distinct(inputs, outputs)


def _child_argv(args, spec) -> list[str]:
    """The same sweep, for the detached child: absolute paths, no --detach."""
    argv = [os.path.abspath(args.spec), "-o", os.path.abspath(spec.output)]
    if args.shard is not None:
        argv += ["--shard", args.shard]
    if args.scheduler:
        argv += ["--scheduler", args.scheduler]
    elif args.hosts:
        argv += ["--hosts", args.hosts]
    elif args.hosts_file:
        argv += ["--hosts-file", os.path.abspath(args.hosts_file)]
    elif args.workers > 1:
        argv += ["--workers", str(args.workers)]
    if args.retries:
        argv += ["--retries", str(args.retries)]
    if args.threads:
        argv += ["--threads", str(args.threads)]
    if args.remote_python:
        argv += ["--remote-python", args.remote_python]
    if args.scheduler_host:
        argv += ["--scheduler-host", args.scheduler_host]
    if args.retry_failed:
        argv.append("--retry-failed")
    return argv + (["--quiet"] if args.quiet else [])


def _hosts_plan(args, spec):
    """Where the sweep runs over SSH (a tmaze.batch.ssh_cluster.Plan), or None."""
    from tmaze.batch.hosts import parse_host, parse_hosts, read_hosts_file

    hosts = None
    if args.hosts is not None:
        hosts = parse_hosts(args.hosts)
    elif args.hosts_file is not None:
        hosts = read_hosts_file(args.hosts_file)
    elif spec.hosts and not args.scheduler and args.workers == 1:
        hosts = list(spec.hosts)
    if hosts is None:
        if args.remote_python or args.scheduler_host:
            raise TmazeError(
                "--remote-python and --scheduler-host go with --hosts, --hosts-file or the "
                "spec's hosts"
            )
        return None
    from tmaze.batch import ssh_cluster

    ssh_cluster.require_asyncssh()  # before anything is planned or written
    scheduler_host = None
    if args.scheduler_host:
        scheduler_host = parse_host(args.scheduler_host, "--scheduler-host")
    return ssh_cluster.Plan(hosts, args.remote_python, scheduler_host)


def _dry_run(spec) -> int:
    from tmaze import batch

    records = batch.read_results(spec.output)
    sys.stdout.write("".join(line + "\n" for line in batch.list_jobs(spec, records)))
    todo = len(batch.pending_jobs(spec.jobs, records))
    say(f"{len(spec.jobs)} jobs, {len(spec.jobs) - todo} already in {spec.output}, {todo} to run")
    return 0


def _status_command(args) -> str:
    """`tmaze batch SPEC [-o FILE] [--shard K/N] --status`: the status of this very sweep."""
    import shlex

    words = ["tmaze", "batch", args.spec]
    if args.output is not None:
        words += ["-o", args.output]
    if args.shard is not None:
        words += ["--shard", args.shard]
    return shlex.join(words + ["--status"])


def _detach(args, spec) -> int:
    from tmaze import batch
    from tmaze.batch import detach
    from tmaze.batch.results import ResultsFile

    batch.read_results(spec.output)  # someone's file: refused here, not in the log
    with ResultsFile(spec.output) as results:
        results.take_lock()  # a sweep already writing it: refused here too
        # the child inherits the lock: no second sweep can start in between
        pid, log, pidfile = detach.start(
            _child_argv(args, spec), spec.output, results.lock_fileno()
        )
    say(
        f"started pid {pid} in the background; log {log}, pid in {pidfile}; "
        f"see `{_status_command(args)}`"
    )
    return 0


def say(text: str) -> None:
    """`tmaze batch: text` on stderr; nothing (and no failure at exit) when nobody reads it."""
    from tmaze.core.progress import silence

    try:
        print(f"tmaze batch: {text}", file=sys.stderr, flush=True)
    except (OSError, ValueError):  # stderr's reader (an SSH session) is gone
        silence(sys.stderr)


def cmd_batch(args) -> int:
    import signal

    from tmaze import batch
    from tmaze.batch import detach

    handover = detach.Handover.from_environment()  # set in a detached sweep only
    if handover is not None and not handover.wait_for_go():
        return 1  # the starting command could not write the pidfile; it says why
    spec = _load(args)
    if args.dry_run:
        return _dry_run(spec)
    if args.status:
        from tmaze.records.record import (
            dumps,  # here: records pulls in the learner, every command paid it
        )

        status = batch.sweep_status(spec)
        sys.stdout.write(dumps(status) + "\n" if args.json else batch.format_status(status))
        return 0
    plan = _hosts_plan(args, spec)
    if args.detach:
        return _detach(args, spec)
    with detach.pidfile_of_this_process():
        summary = batch.run_sweep(
            spec,
            workers=args.workers,
            scheduler=args.scheduler,
            retry_failed=args.retry_failed,
            retries=args.retries,
            threads=args.threads or 0,
            progress=batch.SweepProgress(quiet=args.quiet),
            inherited_lock=handover.lock_fd if handover else None,
            on_open=handover.ready if handover else None,
            hosts=plan,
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
    say(text)
    return summary.exit_status
