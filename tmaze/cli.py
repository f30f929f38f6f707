"""The `tmaze` command line: argument parsing and exit codes only, thin over the library.

Exit status: 0 success, 2 bad input or usage (`tmaze: error: ...` on stderr, no traceback), 130 on
Ctrl-C. Command modules (and so taichi) are imported lazily inside each `cmd_*` function, so
`tmaze --help` and `tmaze --version` start instantly.

Adding a command: write `add_<cmd>_parser(subparsers)` (which sets `func=cmd_<cmd>`) and
`cmd_<cmd>(args) -> int`, then append the add function to COMMANDS at the bottom of this file.
"""

import argparse
import json
import os
import sys

import tmaze
from tmaze.errors import TmazeError

PROG = "tmaze"


def warn(message: str) -> None:
    """One line `tmaze: warning: ...` on stderr."""
    print(f"{PROG}: warning: {message}", file=sys.stderr)


def make_subparser(subparsers, name: str, help: str, description: str, examples: str):
    """A subcommand parser with a description and an `examples:` epilog, formatted as written."""
    return subparsers.add_parser(
        name, help=help, description=description,
        epilog="examples:\n" + examples.strip("\n"),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


# ----------------------------------------------------------------------------------------------------
# Shared maze arguments


def parse_cell(text: str) -> tuple[int, int]:
    """argparse type for R,C (0-based row and column)."""
    parts = text.replace(" ", "").split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return (int(parts[0]), int(parts[1]))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected R,C (two integers, e.g. 1,1), not {text!r}") from None


def positive_int(text: str) -> int:
    """argparse type for an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, not {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, not {text!r}")
    return value


def add_maze_arguments(parser: argparse.ArgumentParser, required: bool = True) -> None:
    """MAZE (a file), --format, --start-cell, --goal-cell, --max-cells: for every command reading a maze."""
    from tmaze.maze import DEFAULT_MAX_CELLS

    if required:
        parser.add_argument("maze", metavar="MAZE", help="maze file (paper 0/1 format or ASCII art)")
    else:
        parser.add_argument("maze", metavar="MAZE", nargs="?", default=None,
                            help="maze file (paper 0/1 format or ASCII art)")
    g = parser.add_argument_group("maze options")
    g.add_argument("--format", choices=("auto", "paper", "ascii"), default="auto",
                   help="maze file format (default: auto-detect)")
    g.add_argument("--start-cell", type=parse_cell, metavar="R,C", default=None,
                   help="start cell, 0-based row,column (default: S marker, else 1,1)")
    g.add_argument("--goal-cell", type=parse_cell, metavar="R,C", default=None,
                   help="goal cell (default: G/E marker, else H-2,W-2 stepping up-left until free)")
    g.add_argument("--max-cells", type=positive_int, metavar="N", default=DEFAULT_MAX_CELLS,
                   help=f"refuse mazes with more cells (default: {DEFAULT_MAX_CELLS})")


def load_maze(args: argparse.Namespace):
    """The Maze named by add_maze_arguments' options (MazeError on bad input)."""
    from tmaze.maze import load

    return load(args.maze, fmt=None if args.format == "auto" else args.format,
                start=args.start_cell, goal=args.goal_cell, max_cells=args.max_cells)


def maze_size(text: str) -> tuple[int, int]:
    """argparse type for `21` (square) or `21x35` (height x width), each >= 5."""
    parts = text.lower().split("x")
    try:
        if len(parts) not in (1, 2):
            raise ValueError
        h, w = int(parts[0]), int(parts[-1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N or HxW (e.g. 21 or 21x35), not {text!r}") from None
    if h < 5 or w < 5:
        raise argparse.ArgumentTypeError(f"mazes are at least 5x5, not {text!r}")
    return (h, w)


# ----------------------------------------------------------------------------------------------------
# info


def add_info_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "info", help="describe a maze: size, start, goal, shortest path, loops",
        description="Describe a maze file: size, free cells, dead ends, start, goal, the shortest "
                    "path length (BFS), the share of free cells that can reach the goal, and whether "
                    "the maze is perfect (a tree) or has loops. Warns when the start cannot reach "
                    "the goal.",
        examples="""
  tmaze info mazes/maze21.txt
  tmaze info mazes/maze21.txt --json
  tmaze info my.txt --format ascii --goal-cell 5,7
""")
    add_maze_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object (for scripts)")
    p.set_defaults(func=cmd_info)


def maze_info(maze) -> dict:
    """The facts `tmaze info` reports, as JSON-ready values."""
    from tmaze import metrics

    spl = metrics.shortest_path_length(maze)
    return {
        "maze": maze.source,
        "height": maze.height,
        "width": maze.width,
        "cells": maze.height * maze.width,
        "free_cells": maze.free_cells,
        "dead_ends": metrics.dead_ends(maze.grid),
        "start": list(maze.start),
        "goal": list(maze.goal),
        "shortest_path_length": spl,
        "reachable_pct": round(metrics.reachable_pct(maze), 3),
        "perfect": metrics.is_perfect(maze.grid),
        "digest": maze.digest(),
    }


def cmd_info(args) -> int:
    maze = load_maze(args)
    info = maze_info(maze)
    if info["shortest_path_length"] is None:
        warn(f"{maze.source}: the start {tuple(maze.start)} cannot reach the goal {tuple(maze.goal)}")
    if args.json:
        print(json.dumps(info))
        return 0
    spl = info["shortest_path_length"]
    shape = "perfect (a tree: one path between any two cells)" if info["perfect"] else "has loops"
    rows = [
        ("maze", info["maze"]),
        ("size", f"{info['height']} x {info['width']} ({info['cells']} cells)"),
        ("free cells", info["free_cells"]),
        ("dead ends", info["dead_ends"]),
        ("start", "{},{}".format(*info["start"])),
        ("goal", "{},{}".format(*info["goal"])),
        ("shortest path", "none: the start cannot reach the goal" if spl is None else f"{spl} moves"),
        ("reach the goal", f"{info['reachable_pct']:.1f} % of free cells"),
        ("shape", shape),
        ("digest", info["digest"]),
    ]
    for key, value in rows:
        print(f"{key + ':':16}{value}")
    return 0


# ----------------------------------------------------------------------------------------------------
# generate


def add_generate_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "generate", help="generate a maze (recursive backtracker)",
        description="Generate a maze with a recursive backtracker and print it (or write it with -o). "
                    "--kind perfect is the paper's Algorithm 3 (a tree); --kind paper is what the "
                    "paper's code does (the mazes of its figures, with loops). The same size, seed "
                    "and options give the same maze on any machine.",
        examples="""
  tmaze generate 21                        # 21x21 perfect maze on stdout
  tmaze generate 21x35 --seed 7 -o m.txt   # non-square, written atomically
  tmaze generate 41 --kind paper --format ascii
  tmaze generate 31 --braid 0.5 -o braided31.txt
""")
    p.add_argument("size", type=maze_size, metavar="SIZE", help="N (square) or HxW, each >= 5")
    p.add_argument("-o", "--output", metavar="FILE", help="write here (atomically) instead of stdout")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--kind", choices=("perfect", "paper"), default="perfect",
                   help="generator (default: perfect)")
    p.add_argument("--braid", type=float, default=0.0, metavar="P",
                   help="remove this fraction (0..1) of dead ends, making loops (default: 0)")
    p.add_argument("--format", choices=("paper", "ascii"), default="paper",
                   help="output format (default: paper, tab-separated 0/1)")
    p.set_defaults(func=cmd_generate)


def cmd_generate(args) -> int:
    from tmaze.generate import generate
    from tmaze.maze import dumps, save

    h, w = args.size
    maze = generate(h, w, kind=args.kind, seed=args.seed, braid=args.braid)
    if args.output:
        save(maze, args.output, args.format)
    else:
        sys.stdout.write(dumps(maze, args.format))
    return 0


# ----------------------------------------------------------------------------------------------------
# Registration: one add_<cmd>_parser per command, in the order --help lists them.

COMMANDS = [
    add_info_parser,
    add_generate_parser,
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Learn to navigate grid mazes with tabular Q-learning (many agents in Taichi "
                    "kernels on the CPU).",
        epilog="examples:\n"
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


if __name__ == "__main__":
    entry()
