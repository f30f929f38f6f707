"""What the commands share: maze and learning options, their argparse types, small helpers."""

import argparse
import math
import os
import sys
from dataclasses import dataclass

from tmaze.core.errors import TmazeError

PROG = "tmaze"


def warn(message: str) -> None:
    """One line `tmaze: warning: ...` on stderr."""
    from tmaze.cli.safe_streams import one_line

    print(f"{PROG}: warning: {one_line(message)}", file=sys.stderr)


def use_color(stream, choice: str = "auto") -> bool:
    """Whether to write ANSI colours to `stream`: as `choice` says ("always", "never"), and on
    "auto" when it is a terminal and NO_COLOR is not set (present is enough, as
    tui.terminal.colour_level reads it)."""
    if choice != "auto":
        return choice == "always"
    return "NO_COLOR" not in os.environ and stream.isatty()


def make_subparser(subparsers, name: str, help: str, description: str, examples: str):
    """A subcommand parser with a description and an `examples:` epilog, formatted as written."""
    return subparsers.add_parser(
        name,
        help=help,
        description=description,
        epilog="examples:\n" + examples.strip("\n"),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def parse_cell(text: str) -> tuple[int, int]:
    """argparse type for R,C (0-based row and column)."""
    parts = text.replace(" ", "").split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return (int(parts[0]), int(parts[1]))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected R,C (two integers, e.g. 1,1), not {text!r}"
        ) from None


def positive_int(text: str) -> int:
    """argparse type for an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, not {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, not {text!r}")
    return value


def nonneg_float(text: str) -> float:
    """argparse type for a number >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not {text!r}") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, not {text!r}")
    return value


def seed_int(text: str) -> int:
    """argparse type for a seed: an integer 0 .. 2**64-1 (what the generators take)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, not {text!r}") from None
    if not 0 <= value < 2**64:
        raise argparse.ArgumentTypeError(f"expected a seed in 0 .. 2**64-1, not {text!r}")
    return value


def maze_size(text: str) -> tuple[int, int]:
    """argparse type for `21` (square) or `21x35` (height x width), each >= 5."""
    parts = text.lower().split("x")
    try:
        if len(parts) not in (1, 2):
            raise ValueError
        h, w = int(parts[0]), int(parts[-1])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected N or HxW (e.g. 21 or 21x35), not {text!r}"
        ) from None
    if h < 5 or w < 5:
        raise argparse.ArgumentTypeError(f"mazes are at least 5x5, not {text!r}")
    return (h, w)


def add_maze_arguments(parser: argparse.ArgumentParser, required: bool = True) -> None:
    """MAZE, --format, --start-cell, --goal-cell, --max-cells: for every command reading a maze.
    required=False: MAZE may be left out (None)."""
    parser.add_argument(
        "maze",
        metavar="MAZE",
        nargs=None if required else "?",
        default=None,
        help="maze file (paper 0/1 format or ASCII art)",
    )
    g = parser.add_argument_group("maze options")
    g.add_argument(
        "--format",
        choices=("auto", "paper", "ascii"),
        default="auto",
        help="maze file format (default: auto-detect)",
    )
    g.add_argument(
        "--start-cell",
        type=parse_cell,
        metavar="R,C",
        default=None,
        help="start cell, 0-based row,column (default: S marker, else 1,1)",
    )
    g.add_argument(
        "--goal-cell",
        type=parse_cell,
        metavar="R,C",
        default=None,
        help="goal cell (default: G/E marker, else H-2,W-2 stepping up-left until free)",
    )
    add_max_cells_argument(g, "mazes")


def add_max_cells_argument(group, refused: str) -> None:
    """--max-cells, the one bound on a maze's cells for loading and generating; `refused` says
    what it refuses ("mazes", "to generate mazes")."""
    from tmaze.core.maze import DEFAULT_MAX_CELLS

    group.add_argument(
        "--max-cells",
        type=positive_int,
        metavar="N",
        default=DEFAULT_MAX_CELLS,
        help=f"refuse {refused} with more cells (default: {DEFAULT_MAX_CELLS})",
    )


def add_kind_argument(group, what: str, default: str = "perfect") -> None:
    """--kind, the generator of the mazes a command makes (tmaze.core.generate.KINDS); `what`
    begins its help, which ends with the default."""
    from tmaze.core.generate import KINDS

    group.add_argument(
        "--kind", choices=KINDS, default=default, help=f"{what} (default: {default})"
    )


def load_maze(args: argparse.Namespace):
    """The Maze named by add_maze_arguments' options (MazeError on bad input)."""
    from tmaze.core.maze import load

    return load(
        args.maze,
        fmt=None if args.format == "auto" else args.format,
        start=args.start_cell,
        goal=args.goal_cell,
        max_cells=args.max_cells,
    )


def finite_float(text: str) -> float:
    """argparse type for a finite number (no nan, no inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, not {text!r}")
    return value


def integer(text: str) -> int:
    """argparse type for an integer (its range is checked with the rest of the config)."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, not {text!r}") from None


# What the CLI adds to a generated learning option: other spellings, a metavar, a bare-flag value.
FLAG_EXTRAS = {
    "time_limit_s": dict(aliases=("--time-limit",), metavar="SECONDS"),
    "replay": dict(nargs="?", const="respawn", note="A bare --replay means respawn."),
}


def add_learn_arguments(parser: argparse.ArgumentParser) -> None:
    """One option per LearnConfig field (`max_moves` -> `--max-moves`), its help the field's
    docstring; unset ones keep the preset's (or the paper's Table I) value."""
    from dataclasses import fields

    from tmaze.core.config import CHOICES, PRESETS, LearnConfig, field_docs

    defaults, docs = LearnConfig(), field_docs()
    g = parser.add_argument_group("learning options (defaults: the paper's Table I)")
    g.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default=None,
        help="table1: 10000 episodes, 100000 max moves, decay 0.0005; table2: 5000, "
        "50000, 0.001 (other options override it)",
    )
    for f in fields(LearnConfig):
        extras = dict(FLAG_EXTRAS.get(f.name, {}))
        aliases, note = extras.pop("aliases", ()), extras.pop("note", None)
        text = " ".join(filter(None, [docs.get(f.name, ""), note]))
        text += f" (default: {getattr(defaults, f.name)})"
        kwargs = dict(default=None, dest=f.name, help=text.replace("%", "%%"), **extras)
        if f.name in CHOICES:
            kwargs["choices"] = CHOICES[f.name]
        else:
            kwargs["type"] = {int: integer, float: finite_float}.get(f.type, f.type)
            kwargs.setdefault("metavar", "N" if f.type is int else "X")
        g.add_argument(option_name(f.name), *aliases, **kwargs)


def option_name(field: str) -> str:
    """The CLI flag of a LearnConfig field: `max_moves` -> `--max-moves`."""
    return "--" + field.replace("_", "-")


def learn_overrides(args: argparse.Namespace) -> dict:
    """{field: value} of add_learn_arguments' options (None where not given)."""
    from tmaze.core.config import config_fields

    return {name: getattr(args, name) for name in config_fields()}


def config_from_args(args: argparse.Namespace):
    """The LearnConfig of add_learn_arguments' options (TmazeError on an impossible combination)."""
    from tmaze.core.config import UNBOUNDED_EPISODES, make_config

    overrides = learn_overrides(args)
    if overrides["episodes"] is None and args.until not in (None, "budget"):
        overrides["episodes"] = UNBOUNDED_EPISODES  # the stop rule alone decides
    return make_config(args.preset, **overrides)


def require_learnable(maze, config) -> None:
    """Refuse (TmazeError) a run that cannot work: it would not fit in memory, or a fixed start
    cannot reach the goal (it would learn nothing)."""
    from tmaze.core import metrics
    from tmaze.core.config import check_memory

    check_memory(config, maze.height * maze.width)
    if config.start == "fixed" and metrics.shortest_path_length(maze) is None:
        raise TmazeError(f"{maze.source}: the start {maze.start} cannot reach the goal {maze.goal}")


# ------------------------------------------------------------------------------------------------
# The files a command reads and writes, checked in one place before the command runs


@dataclass(frozen=True)
class PathRoles:
    """The options of a command that name files, by argparse dest, each with what it is."""

    inputs: tuple = ()
    """(dest, what): files read (a dest may hold a list, as report's RESULTS)."""
    input_folders: tuple = ()
    """(dest, what): folders whose files are read (bench --mazes)."""
    outputs: tuple = ()
    """(dest, what): files written (replaced atomically)."""
    output_folders: tuple = ()
    """(dest, what): folders written into (--figures)."""


FIGURE_SUFFIXES = (".png", ".svg")
"""What a figures folder may receive (the file names depend on the records' experiments)."""


def declare_paths(parser, **roles) -> None:
    """Declare which options of `parser` name files (PathRoles' fields); main() checks them with
    check_paths before the command runs."""
    parser.set_defaults(path_roles=PathRoles(**roles))


def check_paths(args: argparse.Namespace) -> None:
    """Refuse, before any work: an output that cannot be written (tmaze.core.io.check_output and
    check_output_folder), an output that is one of the command's inputs (by path, symlink or hard
    link), and two outputs that are one file."""
    import os

    from tmaze.core import io

    roles = getattr(args, "path_roles", None)
    if roles is None:
        return

    def given(dest):
        value = getattr(args, dest, None)
        return [] if value is None else value if isinstance(value, list) else [value]

    inputs = [(what, p) for dest, what in roles.inputs for p in given(dest)]
    for dest, what in roles.input_folders:
        for folder in given(dest):
            try:
                names = sorted(n for n in os.listdir(folder) if not n.startswith("."))
            except OSError:  # not a folder, or unreadable: the command says which
                names = []
            inputs += [(what, os.path.join(folder, n)) for n in names]
    outputs = []
    for dest, what in roles.outputs:
        for path in given(dest):
            io.check_output(path, what)
            outputs.append((what, path))
    for dest, what in roles.output_folders:
        for folder in given(dest):
            real = io.check_output_folder(folder, what)
            for in_what, path in inputs:
                inside = os.path.dirname(io.real_target(path)) == real
                if inside and path.lower().endswith(FIGURE_SUFFIXES):
                    raise TmazeError(
                        f"{folder}: the {what} would receive figures over the {in_what} {path}, "
                        "an input of this command; give another folder"
                    )
    io.check_distinct(inputs, outputs)
