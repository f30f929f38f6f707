"""`tmaze bench`: the paper's experiments, timed."""

import sys
import time

from tmaze.cli.common import (
    add_learn_arguments,
    declare_paths,
    learn_overrides,
    make_subparser,
    positive_int,
    use_color,
)
from tmaze.cli.figure_options import (
    add_figure_options,
    check_figure_options,
    write_requested_figures,
)
from tmaze.core.errors import TmazeError


def add_bench_parser(subparsers) -> None:
    p = make_subparser(
        subparsers,
        "bench",
        help="reproduce the paper's Figures 3 and 4 and time them",
        description="Run the paper's experiments as the paper did (one agent per run, "
        "first-index ties, Table I / II; --agents N for many): `heuristics` (Figure 3: fixed "
        "start, the four heuristics) and `init` (Figure 4: fixed vs varied start, coverage), "
        "on square mazes of the paper's generator, a seed per size and repeat, or --mazes "
        "DIR. Prints a table per experiment (median time ±half range, coverage, episodes, "
        'moves/s, solved/optimal), terminal plots and a "reproduced?" block: each of the '
        "paper's findings, ticked or crossed, with its numbers. Progress on stderr. Ctrl-C, "
        "SIGTERM, SIGHUP keep the finished runs, their files and table: exit 130, 143, 129. "
        "--heuristic and --start apply where the experiment does not vary them.",
        examples="""
  tmaze bench                                   # both figures at the paper's sizes, 5 repeats
  tmaze bench --experiment init --sizes 10:55:5
  tmaze bench --sizes 10:55 --json runs.jsonl --csv runs.csv
  tmaze bench --experiment heuristics --sizes 7,17,27 --repeats 1 --reference
  tmaze bench --agents 8 --figures figs/        # many agents per run; figures in moves
  tmaze bench --figures figs/ --figures-time --log-scale   # the figures in seconds
  tmaze bench --sizes 10:55 --print-spec > sizes.toml && tmaze batch sizes.toml --hosts lab1,lab2
""",
    )
    p.add_argument(
        "--experiment",
        choices=("heuristics", "init", "all", "scale"),
        default="all",
        help="which figure to reproduce; all = heuristics and init (default); scale "
        "(not the paper): seconds to full coverage of big perfect mazes, with and "
        "without replay",
    )
    p.add_argument(
        "--sizes",
        metavar="SIZES",
        default=None,
        help="A:B (every size), A:B:STEP or a list 7,11,21 (default: the paper's, "
        "7:77:10 for heuristics and 10:55:5 for init)",
    )
    p.add_argument(
        "--repeats",
        type=positive_int,
        default=5,
        help="runs per size and variant, each on its own maze (default: 5, as the paper)",
    )
    p.add_argument(
        "--mazes",
        metavar="DIR",
        default=None,
        help="learn the maze files of DIR instead of generated mazes (rows = files)",
    )
    p.add_argument(
        "--kind",
        choices=("paper", "perfect"),
        default=None,
        help="generator of the mazes (default: paper, what made the paper's figures; "
        "perfect for scale)",
    )
    p.add_argument(
        "--same-maze",
        action="store_true",
        help="learn one maze per size --repeats times, as the paper did (default: a "
        "maze per size and repeat)",
    )
    add_learn_arguments(p)
    _add_output_options(p.add_argument_group("output"))
    _set_bench_defaults(p)


def _add_output_options(o) -> None:
    o.add_argument(
        "--json",
        metavar="FILE",
        default=None,
        help="write one versioned record per run (JSON array; JSON Lines if FILE ends in .jsonl)",
    )
    o.add_argument("--csv", metavar="FILE", default=None, help="write one CSV row per run")
    o.add_argument(
        "--reference",
        action="store_true",
        help="also run every maze and seed through the plain Python + numpy reference "
        "(tmaze.experiments.numpy_reference) and print the speedup per row",
    )
    o.add_argument(
        "--reference-cap",
        type=positive_int,
        metavar="MOVES",
        default=2_000_000,
        help="stop a reference run after this many moves; capped rows are marked "
        "(default: 2000000)",
    )
    o.add_argument("--no-plot", dest="plot", action="store_false", help="tables only")
    add_figure_options(o)
    o.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    o.add_argument(
        "--print-spec",
        action="store_true",
        help="print these runs as a sweep spec (TOML) on stdout and run nothing: `tmaze batch "
        "SPEC` runs the same jobs into the same records, resumable, sharded or on --hosts",
    )


def _set_bench_defaults(p) -> None:
    """The files bench reads and writes (checked before it runs), and its function."""
    p.set_defaults(func=cmd_bench)
    declare_paths(
        p,
        input_folders=(("mazes", "maze file"),),
        outputs=(("json", "--json file"), ("csv", "--csv file")),
        output_folders=(("figures", "--figures folder"),),
    )


def cmd_bench(args) -> int:
    from tmaze.experiments import paper as bench

    experiments = bench.PAPER_EXPERIMENTS if args.experiment == "all" else (args.experiment,)
    sizes = bench.parse_sizes(args.sizes) if args.sizes is not None else None
    if args.mazes is not None and sizes is not None:
        raise TmazeError("--sizes and --mazes exclude each other (the files have their sizes)")
    check_figure_options(args)
    overrides = learn_overrides(args)
    if args.print_spec:
        return print_spec(args, overrides)
    return run_bench(
        experiments,
        sizes=sizes,
        repeats=args.repeats,
        seed=args.seed or 0,
        preset=args.preset,
        overrides=overrides,
        mazes_dir=args.mazes,
        kind=args.kind,
        json_path=args.json,
        csv_path=args.csv,
        reference_cap=args.reference_cap if args.reference else None,
        plot=args.plot,
        figures_dir=args.figures,
        figures_time=args.figures_time,
        log_scale=args.log_scale,
        quiet=args.quiet,
        same_maze=args.same_maze,
    )


def print_spec(args, overrides) -> int:
    """`--print-spec`: the spec of these runs (tmaze.batch.builtin), checked by parsing it."""
    import os

    from tmaze.batch import builtin

    text = builtin.spec_text(
        args.experiment,
        sizes=args.sizes,
        repeats=args.repeats,
        seed=args.seed or 0,
        kind=args.kind,
        same_maze=args.same_maze or None,
        maze_folder=os.path.abspath(args.mazes) if args.mazes else None,
        preset=args.preset,
        overrides=overrides,
    )
    sys.stdout.write(text)
    sys.stdout.flush()
    return 0


def run_bench(
    experiments,
    json_path=None,
    csv_path=None,
    plot=True,
    figures_dir=None,
    figures_time=False,
    log_scale=False,
    quiet=False,
    out=None,
    **plan_args,
) -> int:
    """Plan, sweep with progress on stderr, write the records and figures, print tables, plots
    and the "reproduced?" block of the paper's findings. Returns the exit status (130 after a
    Ctrl-C, 143 after SIGTERM, 129 after SIGHUP, with the finished runs kept and written).
    `plan_args` are tmaze.experiments.paper.plan's, plus `run_job` and `reference_cap` for
    tmaze.batch.experiment_runs.run_specs."""
    from tmaze.batch import experiment_runs
    from tmaze.batch.runner import SweepProgress
    from tmaze.core.progress import ProgressLine
    from tmaze.experiments import findings
    from tmaze.experiments import paper as bench
    from tmaze.records import record as rec
    from tmaze.records import report

    out = out or sys.stdout
    run_job = plan_args.pop("run_job", None)
    reference_cap = plan_args.pop("reference_cap", None)
    specs = bench.plan(experiments, **plan_args)
    t0 = time.monotonic()
    records, summary = experiment_runs.run_specs(
        specs,
        progress=SweepProgress(ProgressLine("bench", quiet=quiet)),
        reference_cap=reference_cap,
        run_job=run_job,
    )
    wall_s = time.monotonic() - t0
    if json_path:
        rec.write_records(json_path, records)
    if csv_path:
        rec.write_csv(csv_path, records)
    write_requested_figures(figures_dir, records, log=log_scale, time=figures_time)
    text = report.render_tables(records)
    if plot and records:
        text += "\n" + report.render_plots(records, color=use_color(out), log=log_scale)
    block = findings.paper_findings(records)
    if block["findings"]:
        text += "\n" + findings.render_findings(block, findings.can_encode(out, "\u2714\u2718"))
    out.write(text)
    status = _status(records, summary.total, wall_s, summary.compile_time_s)
    if summary.signum:
        how = {143: "terminated", 129: "hung up"}.get(summary.exit_status, "interrupted")
        print(f"tmaze: {how}: kept {status}", file=sys.stderr)
        return summary.exit_status
    out.write(status + "\n")
    out.flush()
    return 0


def _status(records, planned: int, wall_s: float, compile_s: float | None = None) -> str:
    tm = [r for r in records if r.get("impl") == "tmaze"]
    status = f"{len(tm)} of {planned} runs in {wall_s:.1f} s"
    if tm and compile_s is not None:  # packed: runs shared the threads, compiled once
        moves = sum(r["moves"] for r in tm)
        status += f" ({moves / wall_s / 1e6:.1f} M moves/s); compile {compile_s:.2f} s once"
    elif tm:
        status += (
            f"; learning {sum(r['learning_time_s'] for r in tm):.3f} s, compile and set-up "
            f"{sum(r['compile_time_s'] for r in tm):.2f} s"
        )
    return status
