"""The `tmaze` command line: argument parsing and exit codes only, thin over the library.

Exit status: 0 success, 2 bad input or usage (`tmaze: error: ...` on stderr, no traceback), 130 on
Ctrl-C. Each command lives in a module of this package; the library modules behind a command (and so
taichi) are imported lazily inside its `cmd_*` function, so `tmaze --help` starts instantly.

Adding a command: write `add_<cmd>_parser(subparsers)` (which sets `func=cmd_<cmd>`) and
`cmd_<cmd>(args) -> int` in a module here, then append the add function to COMMANDS.
"""

import argparse
import os
import sys

import tmaze
from tmaze.cli.batch import add_batch_parser
from tmaze.cli.bench import add_bench_parser
from tmaze.cli.common import PROG
from tmaze.cli.maze_commands import add_generate_parser, add_info_parser, add_solve_parser
from tmaze.cli.report import add_report_parser
from tmaze.cli.train import add_train_parser
from tmaze.cli.tui import add_tui_parser
from tmaze.errors import TmazeError

# One add_<cmd>_parser per command, in the order --help lists them.
COMMANDS = [
    add_info_parser,
    add_generate_parser,
    add_train_parser,
    add_solve_parser,
    add_tui_parser,
    add_bench_parser,
    add_batch_parser,
    add_report_parser,
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Learn to navigate grid mazes with tabular Q-learning (many agents in Taichi "
        "kernels on the CPU).",
        epilog="examples:\n"
        "  tmaze tui mazes/maze55.txt                     # watch agents learn, live\n"
        "  tmaze train mazes/maze41.txt --json            # learn headless, one JSON result\n"
        "  tmaze bench                                    # the paper's Figures 3 and 4\n"
        "  tmaze batch sweep.toml -o results.jsonl        # a resumable sweep\n"
        "  tmaze info mazes/maze21.txt\n"
        "  tmaze generate 21x35 --seed 3 -o mazes/mine.txt\n"
        "\nRun `tmaze COMMAND --help` for a command's options.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {tmaze.__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for add in COMMANDS:
        add(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (argparse usage errors exit 2 through SystemExit)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except TmazeError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # `tmaze generate 1001 | head`: the reader went away; not an error worth a traceback.
        # Point stdout at /dev/null so the interpreter's final flush does not fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


def entry() -> None:
    """The console script."""
    sys.exit(main())
