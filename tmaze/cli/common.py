"""What the commands share: maze and learning options, their argparse types, small helpers."""

import argparse
import sys

from tmaze.errors import TmazeError

PROG = "tmaze"


def warn(message: str) -> None:
    """One line `tmaze: warning: ...` on stderr."""
    print(f"{PROG}: warning: {message}", file=sys.stderr)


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
    """MAZE, --format, --start-cell, --goal-cell, --max-cells: for every command reading a maze."""
    from tmaze.maze import DEFAULT_MAX_CELLS

    if required:
        parser.add_argument(
            "maze", metavar="MAZE", help="maze file (paper 0/1 format or ASCII art)"
        )
    else:
        parser.add_argument(
            "maze",
            metavar="MAZE",
            nargs="?",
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
    g.add_argument(
        "--max-cells",
        type=positive_int,
        metavar="N",
        default=DEFAULT_MAX_CELLS,
        help=f"refuse mazes with more cells (default: {DEFAULT_MAX_CELLS})",
    )


def load_maze(args: argparse.Namespace):
    """The Maze named by add_maze_arguments' options (MazeError on bad input)."""
    from tmaze.maze import load

    return load(
        args.maze,
        fmt=None if args.format == "auto" else args.format,
        start=args.start_cell,
        goal=args.goal_cell,
        max_cells=args.max_cells,
    )


def add_learn_arguments(parser: argparse.ArgumentParser) -> None:
    """Every LearnConfig option; unset ones keep the preset's (or the paper's Table I) value."""
    from tmaze.learn import HEURISTICS, PRESETS, REPLAYS, STARTS, TIE_BREAKS, UNTILS, LearnConfig

    d = LearnConfig()
    g = parser.add_argument_group("learning options (defaults: the paper's Table I)")
    g.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default=None,
        help="table1: 10000 episodes, 100000 max moves, decay 0.0005; table2: 5000, "
        "50000, 0.001 (other options override it)",
    )
    g.add_argument(
        "--heuristic",
        choices=HEURISTICS,
        default=None,
        help=f"greedy stops once Q(start) > 0; deadend prunes dead ends (default: {d.heuristic})",
    )
    g.add_argument(
        "--start",
        choices=STARTS,
        default=None,
        help=f"episode start: the start cell, or a random free cell (default: {d.start})",
    )
    g.add_argument(
        "--episodes", type=int, default=None, help=f"episode budget (default: {d.episodes})"
    )
    g.add_argument(
        "--max-moves",
        type=int,
        default=None,
        help=f"moves after which an episode gives up (default: {d.max_moves})",
    )
    g.add_argument("--gamma", type=float, default=None, help=f"discount (default: {d.gamma})")
    g.add_argument(
        "--eps-max", type=float, default=None, help=f"epsilon at episode 0 (default: {d.eps_max})"
    )
    g.add_argument(
        "--eps-min", type=float, default=None, help=f"epsilon floor (default: {d.eps_min})"
    )
    g.add_argument(
        "--decay",
        type=float,
        default=None,
        help="epsilon = eps_min + (eps_max - eps_min) * exp(-decay * episode) "
        f"(default: {d.decay})",
    )
    g.add_argument(
        "--alpha",
        type=float,
        default=None,
        help="learning rate; 1 = the paper's eq. 2, learned exactly (default: 1)",
    )
    g.add_argument(
        "--reward", type=float, default=None, help=f"reward at the goal (default: {d.reward:g})"
    )
    g.add_argument(
        "--agents",
        type=positive_int,
        default=None,
        help=f"agents learning in parallel over one Q table (default: {d.agents})",
    )
    g.add_argument("--threads", type=int, default=None, help="CPU threads (default: all cores)")
    g.add_argument("--seed", type=int, default=None, help=f"random seed (default: {d.seed})")
    g.add_argument(
        "--tie-break",
        choices=TIE_BREAKS,
        default=None,
        help="among equal Q values: random, or first as the paper's code (default: random)",
    )
    g.add_argument(
        "--until",
        choices=UNTILS,
        default=None,
        help="stop when the greedy path exists (solved), is shortest (optimal), or "
        "every cell reaches the goal (covered); without --episodes the budget is "
        "then unlimited (default: budget only)",
    )
    g.add_argument(
        "--time-limit",
        type=nonneg_float,
        default=None,
        metavar="SECONDS",
        help="stop after this much learning time (default: none)",
    )
    g.add_argument(
        "--replay",
        nargs="?",
        const="respawn",
        choices=REPLAYS,
        default=None,
        help="on reaching a cell with a value, replay the agent's recent moves backwards "
        "(exact; for big mazes) and start a new episode (respawn, the default of "
        "the bare flag), or keep walking (trail)",
    )
    g.add_argument(
        "--trail-length",
        type=positive_int,
        default=None,
        help=f"moves an agent remembers for --replay (default: {d.trail_length})",
    )


def config_from_args(args: argparse.Namespace):
    """The LearnConfig of add_learn_arguments' options (TmazeError on an impossible combination)."""
    from tmaze.learn import UNBOUNDED_EPISODES, make_config

    episodes = args.episodes
    if episodes is None and args.until not in (None, "budget"):
        episodes = UNBOUNDED_EPISODES  # --until without --episodes: the stop rule alone decides
    return make_config(
        args.preset,
        heuristic=args.heuristic,
        start=args.start,
        episodes=episodes,
        max_moves=args.max_moves,
        gamma=args.gamma,
        eps_max=args.eps_max,
        eps_min=args.eps_min,
        decay=args.decay,
        alpha=args.alpha,
        reward=args.reward,
        agents=args.agents,
        threads=args.threads,
        seed=args.seed,
        tie_break=args.tie_break,
        until=args.until,
        time_limit_s=args.time_limit,
        replay=args.replay,
        trail_length=args.trail_length,
    )


def require_reachable_goal(maze, config) -> None:
    """A fixed start that cannot reach the goal can learn nothing: refuse it (TmazeError)."""
    from tmaze import metrics

    if config.start == "fixed" and metrics.shortest_path_length(maze) is None:
        raise TmazeError(f"{maze.source}: the start {maze.start} cannot reach the goal {maze.goal}")
