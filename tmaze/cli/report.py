"""`tmaze report`: the tables and plots of results files."""

import sys

from tmaze.cli.common import make_subparser, warn
from tmaze.errors import TmazeError


def add_report_parser(subparsers) -> None:
    p = make_subparser(
        subparsers,
        "report",
        help="tables and plots of results files (tmaze batch, bench --json)",
        description="Print the tables and plots of `tmaze bench` from results files: the JSON "
        "lines of `tmaze batch` (so a sweep run elsewhere is read here) or the output "
        "of `tmaze bench --json`. Failed jobs are counted on stderr, not tabulated.",
        examples="""
  tmaze report results.jsonl
  tmaze report lab1.jsonl lab2.jsonl --no-plot
""",
    )
    p.add_argument("results", nargs="+", metavar="RESULTS", help="results files")
    p.add_argument("--no-plot", action="store_true", help="tables only")
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    from tmaze import batch, report

    records, failed, notes = batch.read_report(args.results)
    for note in notes:
        warn(note)
    if failed:
        first = failed[0]
        warn(
            f"{len(failed)} failed job{'s' * (len(failed) > 1)} not shown (first: "
            f"{first.get('job_id')}: {first.get('error')})"
        )
    if not records:
        raise TmazeError(f"{', '.join(args.results)}: no finished runs to report")
    text = report.render_tables(records)
    if not args.no_plot:
        plots = report.render_plots(records, color=sys.stdout.isatty())
        if plots:
            text += "\n" + plots
    sys.stdout.write(text)
    return 0
