"""`--figures DIR`, `--figures-time` and `--log-scale`: shared by `tmaze bench` and `report`."""

import os
import sys

from tmaze.cli.common import PROG


def add_figure_options(group) -> None:
    """Add the figure options to an argument group (or parser)."""
    group.add_argument(
        "--figures",
        metavar="DIR",
        default=None,
        help='write each experiment\'s figure into DIR as PNG and SVG (needs "tmaze[plot]": '
        "matplotlib), the paper's numbers drawn beside tmaze's; learning work in moves (the "
        "paper's estimated from its times), which compares across tmaze's 100x speed",
    )
    group.add_argument(
        "--figures-time",
        action="store_true",
        help="plot learning time in seconds in the figures instead of moves",
    )
    group.add_argument(
        "--log-scale",
        action="store_true",
        help="time (and moves) on a log scale, in the terminal plots and the figures",
    )


def check_figure_options(args) -> None:
    """Refuse --figures before any work when matplotlib is missing, and --figures-time without
    --figures (one line, exit 2)."""
    if args.figures_time and args.figures is None:
        from tmaze.core.errors import TmazeError

        raise TmazeError("--figures-time needs --figures DIR (it changes what the figures plot)")
    if args.figures is not None:
        from tmaze.experiments.figures import require_matplotlib

        require_matplotlib()


def write_requested_figures(folder, records, log: bool = False, time: bool = False) -> None:
    """Write the figures of `records` into `folder` (nothing when None) and say which on stderr;
    `time` plots seconds instead of moves."""
    if folder is None or not records:
        return
    from tmaze.experiments.figures import write_figures

    paths = write_figures(records, folder, log=log, measure="time" if time else "moves")
    names = ", ".join(os.path.basename(p) for p in paths) or "none (no size axis)"
    print(f"{PROG}: figures in {folder}: {names}", file=sys.stderr)
