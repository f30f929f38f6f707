"""`tmaze report`: the tables and plots of results files, merged, filtered."""

import sys

from tmaze.cli import figure_options
from tmaze.cli.common import declare_paths, make_subparser, use_color, warn
from tmaze.core.errors import TmazeError


def add_report_parser(subparsers) -> None:
    p = make_subparser(
        subparsers,
        "report",
        help="tables and plots of results files (tmaze batch, bench --json)",
        description="Print the tables and plots of `tmaze bench` from results files: the JSON "
        "lines of `tmaze batch` (so a sweep run elsewhere is read here) or the output "
        "of `tmaze bench --json`. Several files are merged (the shards of a sweep): a job "
        "recorded twice (the same job_id) counts once, with a warning. Failed jobs are "
        "counted on stderr, not tabulated. Runs of the paper's experiments end with the "
        '"reproduced?" block of `tmaze bench`.',
        examples="""
  tmaze report results.jsonl
  tmaze report lab1.jsonl lab2.jsonl --no-plot
  tmaze report results.1-of-2.jsonl results.2-of-2.jsonl --where config.heuristic=deadend
  tmaze report results.jsonl --csv > table.csv
""",
    )
    p.add_argument("results", nargs="+", metavar="RESULTS", help="results files")
    p.add_argument("--no-plot", action="store_true", help="tables only")
    data = p.add_mutually_exclusive_group()
    data.add_argument(
        "--json",
        action="store_true",
        help="the aggregated data instead: a JSON object with `cells`, one object per table "
        "cell (experiment, row, size, variant, impl, runs, medians, solved, optimal, ...), "
        "and `reproduced`, the block of the paper's findings",
    )
    data.add_argument("--csv", action="store_true", help="the same data as CSV, one row per cell")
    p.add_argument(
        "--where",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="only the records whose KEY is VALUE (dotted for nested keys: "
        "config.heuristic=deadend, maze.height=21, size=21); repeat to combine",
    )
    figure_options.add_figure_options(p)
    declare_paths(
        p,
        inputs=(("results", "results file"),),
        output_folders=(("figures", "--figures folder"),),
    )
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    from tmaze import batch
    from tmaze.experiments import findings
    from tmaze.records import report
    from tmaze.records.record import dumps, dumps_csv, parse_where, select

    figure_options.check_figure_options(args)
    conditions = [parse_where(text) for text in args.where]
    records, failed, notes = batch.read_report(args.results)
    for note in notes:
        warn(note)
    if conditions:
        records, failed = select(records, conditions), select(failed, conditions)
    for note in report.config_notes(records):
        warn(note)
    if failed:
        first = failed[0]
        warn(
            f"{len(failed)} failed job{'s' * (len(failed) > 1)} not shown (first: "
            f"{first.get('job_id')}: {first.get('error')})"
        )
    if not records:
        which = f" matching {' and '.join(args.where)}" if conditions else ""
        raise TmazeError(f"{', '.join(args.results)}: no finished runs{which} to report")
    figure_options.write_requested_figures(
        args.figures, records, log=args.log_scale, time=args.figures_time
    )
    block = findings.paper_findings(records)
    if args.json:
        data = {"cells": report.table_rows(records), "reproduced": block}
        sys.stdout.write(dumps(data, indent=1) + "\n")
        return 0
    if args.csv:
        sys.stdout.write(dumps_csv(report.table_rows(records)))
        return 0
    text = report.render_tables(records)
    if not args.no_plot:
        plots = report.render_plots(records, color=use_color(sys.stdout), log=args.log_scale)
        if plots:
            text += "\n" + plots
    if block["findings"]:
        unicode = findings.can_encode(sys.stdout, "\u2714\u2718")
        text += "\n" + findings.render_findings(block, unicode)
    sys.stdout.write(text)
    return 0
