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

    dist = metrics.bfs_distances(maze.grid, maze.goal)  # once: the slow part on a big maze
    spl = metrics.shortest_path_length(maze, dist)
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
        "reachable_pct": metrics.reachable_pct(maze, dist),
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
# Learning options (shared by train, tui, bench)


def nonneg_float(text: str) -> float:
    """argparse type for a number >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not {text!r}") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, not {text!r}")
    return value


def add_learn_arguments(parser: argparse.ArgumentParser) -> None:
    """Every LearnConfig option; unset ones keep the preset's (or the paper's Table I) value."""
    from tmaze.learn import HEURISTICS, PRESETS, REPLAYS, STARTS, TIE_BREAKS, UNTILS, LearnConfig

    d = LearnConfig()
    g = parser.add_argument_group("learning options (defaults: the paper's Table I)")
    g.add_argument("--preset", choices=tuple(PRESETS), default=None,
                   help="table1: 10000 episodes, 100000 max moves, decay 0.0005; table2: 5000, "
                        "50000, 0.001 (other options override it)")
    g.add_argument("--heuristic", choices=HEURISTICS, default=None,
                   help=f"greedy stops once Q(start) > 0; deadend prunes dead ends (default: {d.heuristic})")
    g.add_argument("--start", choices=STARTS, default=None,
                   help=f"episode start: the start cell, or a random free cell (default: {d.start})")
    g.add_argument("--episodes", type=int, default=None, help=f"episode budget (default: {d.episodes})")
    g.add_argument("--max-moves", type=int, default=None,
                   help=f"moves after which an episode gives up (default: {d.max_moves})")
    g.add_argument("--gamma", type=float, default=None, help=f"discount (default: {d.gamma})")
    g.add_argument("--eps-max", type=float, default=None, help=f"epsilon at episode 0 (default: {d.eps_max})")
    g.add_argument("--eps-min", type=float, default=None, help=f"epsilon floor (default: {d.eps_min})")
    g.add_argument("--decay", type=float, default=None,
                   help=f"epsilon = eps_min + (eps_max - eps_min) * exp(-decay * episode) (default: {d.decay})")
    g.add_argument("--alpha", type=float, default=None,
                   help="learning rate; 1 = the paper's eq. 2, learned exactly (default: 1)")
    g.add_argument("--reward", type=float, default=None, help=f"reward at the goal (default: {d.reward:g})")
    g.add_argument("--agents", type=positive_int, default=None,
                   help=f"agents learning in parallel over one Q table (default: {d.agents})")
    g.add_argument("--threads", type=int, default=None, help="CPU threads (default: all cores)")
    g.add_argument("--seed", type=int, default=None, help=f"random seed (default: {d.seed})")
    g.add_argument("--tie-break", choices=TIE_BREAKS, default=None,
                   help="among equal Q values: random, or first as the paper's code (default: random)")
    g.add_argument("--until", choices=UNTILS, default=None,
                   help="stop when the greedy path exists (solved), is shortest (optimal), or "
                        "every cell reaches the goal (covered); without --episodes the budget is "
                        "then unlimited (default: budget only)")
    g.add_argument("--time-limit", type=nonneg_float, default=None, metavar="SECONDS",
                   help="stop after this much learning time (default: none)")
    g.add_argument("--replay", nargs="?", const="respawn", choices=REPLAYS, default=None,
                   help="on reaching a cell with a value, replay the agent's recent moves backwards "
                        "(exact; for big mazes) and start a new episode (respawn, the default of "
                        "the bare flag), or keep walking (trail)")
    g.add_argument("--trail-length", type=positive_int, default=None,
                   help=f"moves an agent remembers for --replay (default: {d.trail_length})")


def config_from_args(args: argparse.Namespace):
    """The LearnConfig of add_learn_arguments' options (TmazeError on an impossible combination)."""
    from tmaze.learn import UNBOUNDED_EPISODES, make_config

    episodes = args.episodes
    if episodes is None and args.until not in (None, "budget"):
        episodes = UNBOUNDED_EPISODES  # --until without --episodes: the stop rule alone decides
    return make_config(
        args.preset, heuristic=args.heuristic, start=args.start, episodes=episodes,
        max_moves=args.max_moves, gamma=args.gamma, eps_max=args.eps_max, eps_min=args.eps_min,
        decay=args.decay, alpha=args.alpha, reward=args.reward, agents=args.agents,
        threads=args.threads, seed=args.seed, tie_break=args.tie_break, until=args.until,
        time_limit_s=args.time_limit, replay=args.replay, trail_length=args.trail_length)


# ----------------------------------------------------------------------------------------------------
# train


def add_train_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "train", help="learn a maze headless; summary or --json result",
        description="Learn a maze with tabular Q-learning: many agents step in parallel Taichi "
                    "kernels over one shared Q table. Prints a summary (or one JSON object with "
                    "--json), progress on stderr (a bar on a terminal, plain lines in a log). "
                    "Ctrl-C stops cleanly, reports the partial result and exits 130.",
        examples="""
  tmaze train mazes/maze21.txt
  tmaze train mazes/maze55.txt --heuristic greedy-deadend --json
  tmaze train mazes/maze41.txt --preset table2 --start varied --until covered
  tmaze train big.txt --start varied --heuristic deadend --replay --until covered
  tmaze train mazes/maze21.txt --save policy.npz && tmaze solve mazes/maze21.txt --policy policy.npz
""")
    add_maze_arguments(p)
    add_learn_arguments(p)
    o = p.add_argument_group("output")
    o.add_argument("--json", action="store_true",
                   help="print one JSON object on stdout (DESIGN's result names) and nothing else")
    o.add_argument("--save", metavar="FILE", help="save the learned policy (.npz) for `tmaze solve`")
    o.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_train)


def cmd_train(args) -> int:
    import signal

    from tmaze import policy as policies
    from tmaze.learn import Learner
    from tmaze.progress import ProgressLine
    from tmaze.record import make_record

    maze = load_maze(args)
    config = config_from_args(args)
    require_reachable_goal(maze, config)
    learner = Learner(maze, config)
    bar = ProgressLine("learning", quiet=args.quiet)

    def interrupted(signum, frame):
        # first Ctrl-C: stop after the running chunk and report; a second one aborts at once
        signal.signal(signal.SIGINT, signal.default_int_handler)
        learner.cancel()

    previous = signal.signal(signal.SIGINT, interrupted)
    # with --until covered the bar shows coverage (cheap to count in exact mode), else episodes
    covered = config.until == "covered"
    try:
        for p in learner.run(chunk_s=0.1, coverage=covered):
            fraction = p.coverage_pct / 100 if covered else p.episode / max(1, p.episodes_total)
            bar.update(fraction,
                       f"episode {p.episode}/{p.episodes_total}  {p.moves:,} moves  "
                       f"{p.moves_per_s / 1e6:.1f} M moves/s  eps {p.epsilon:.3f}  "
                       + (f"coverage {p.coverage_pct:.1f} %" if covered
                          else "solved" if p.solved else "not solved"), force=p.done)
    finally:
        signal.signal(signal.SIGINT, previous)
        bar.close()
    result = learner.result()
    if args.save:
        policies.save(learner.policy(), args.save)
    if args.json:
        print(json.dumps(make_record(maze, result)))
    else:
        print(train_summary(maze, result, saved=args.save))
    return 130 if result.stop_reason == "cancelled" else 0


def require_reachable_goal(maze, config) -> None:
    """A fixed start that cannot reach the goal can learn nothing: refuse it (TmazeError)."""
    from tmaze import metrics

    if config.start == "fixed" and metrics.shortest_path_length(maze) is None:
        raise TmazeError(f"{maze.source}: the start {maze.start} cannot reach the goal {maze.goal}")


def train_summary(maze, result, saved: str | None = None) -> str:
    """The human summary of a learning run."""
    c = result.config
    if result.solved:
        verdict = "optimal" if result.optimal else f"{result.path_length - result.shortest_path_length} longer than shortest"
        greedy = f"{result.path_length} moves (shortest {result.shortest_path_length}): {verdict}"
    else:
        greedy = f"does not reach the goal (shortest path {result.shortest_path_length})"
    rows = [
        ("maze", f"{maze.source} ({maze.height} x {maze.width}, {maze.free_cells} free cells)"),
        ("config", f"{c.heuristic} heuristic, {c.start} start, {c.agents} agents, "
                   f"{result.threads} threads, seed {c.seed}"
                   + (f", replay {c.replay}" if c.replay != "off" else "")),
        ("stopped", f"{result.stop_reason} after {result.episodes} of {c.episodes} episodes"),
        ("moves", f"{result.moves:,} in {result.learning_time_s:.3f} s "
                  f"({result.moves_per_s / 1e6:.1f} M moves/s; compile {result.compile_time_s:.2f} s)"),
        ("greedy path", greedy),
        ("coverage", f"{result.coverage_pct:.1f} % of free cells reach the goal greedily"),
        ("pruned", f"{result.pruned_actions} actions"),
    ]
    if saved:
        rows.append(("policy", f"saved to {saved}"))
    return "\n".join(f"{k + ':':13}{v}" for k, v in rows)


# ----------------------------------------------------------------------------------------------------
# solve


def add_solve_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "solve", help="draw a saved policy's greedy path on the maze",
        description="Follow a policy saved by `tmaze train --save` greedily from the start (or "
                    "--from R,C) and draw the path on the maze: colours on a terminal, plain "
                    "characters otherwise. Exit 0 when the path reaches the goal, 1 when not.",
        examples="""
  tmaze train mazes/maze21.txt --save p.npz -q && tmaze solve mazes/maze21.txt --policy p.npz
  tmaze solve mazes/maze21.txt --policy p.npz --from 5,9 --json
""")
    add_maze_arguments(p)
    p.add_argument("--policy", required=True, metavar="FILE", help="policy file from `tmaze train --save`")
    p.add_argument("--from", dest="from_cell", type=parse_cell, metavar="R,C", default=None,
                   help="start the path here (default: the maze's start)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the drawing")
    p.add_argument("--color", choices=("auto", "always", "never"), default="auto",
                   help="colour the drawing (default: auto, on a terminal)")
    p.set_defaults(func=cmd_solve)


def cmd_solve(args) -> int:
    from tmaze import metrics
    from tmaze import policy as policies

    maze = load_maze(args)
    policy = policies.load(args.policy, maze)
    start = args.from_cell or maze.start
    r, c = start
    if not (0 <= r < maze.height and 0 <= c < maze.width) or not maze.grid[r, c]:
        raise TmazeError(f"--from {r},{c} is not a free cell of the {maze.height}x{maze.width} maze")
    path = policy.path(maze, start)
    reached = path[-1] == maze.goal
    dist = metrics.bfs_distances(maze.grid, maze.goal)
    shortest = int(dist[r, c]) if dist[r, c] >= 0 else None
    length = len(path) - 1 if reached else None
    if args.json:
        print(json.dumps({"from": list(start), "goal": list(maze.goal), "reached": reached,
                          "path_length": length, "shortest_path_length": shortest,
                          "optimal": reached and length == shortest,
                          "path": [list(p) for p in path]}))
    else:
        color = args.color == "always" or (args.color == "auto" and sys.stdout.isatty())
        print(draw_path(maze, path, color))
        if reached:
            verdict = "optimal" if length == shortest else f"{length - shortest} longer than shortest"
            print(f"path: {length} moves from {r},{c} to the goal (shortest {shortest}): {verdict}")
        else:
            print(f"path: stops after {len(path) - 1} moves without reaching the goal "
                  f"(shortest {shortest if shortest is not None else 'none'})")
    return 0 if reached else 1


def draw_path(maze, path, color: bool) -> str:
    """The maze as text: # wall, . free, * path, S start, G goal; colours when asked."""
    import numpy as np

    chars = np.where(maze.grid.astype(bool), ".", "#").astype("<U1")
    for r, c in path:
        chars[r, c] = "*"
    chars[path[0]] = "S"
    chars[maze.goal] = "G"
    if not color:
        return "\n".join("".join(row) for row in chars)
    paint = {"#": "\x1b[90m#\x1b[0m", ".": " ", "*": "\x1b[1;33m*\x1b[0m",
             "S": "\x1b[1;32mS\x1b[0m", "G": "\x1b[1;31mG\x1b[0m"}
    return "\n".join("".join(paint[ch] for ch in row) for row in chars)


# ----------------------------------------------------------------------------------------------------
# bench


def add_bench_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "bench", help="reproduce the paper's Figures 3 and 4 and time them",
        description="Run the paper's experiments: `heuristics` (Figure 3: fixed start, Table I, the "
                    "four heuristics) and `init` (Figure 4: fixed vs varied start, Table II, with "
                    "coverage). Square mazes of the paper's generator, a seed per size and repeat "
                    "(the same mazes on every machine), or --mazes DIR. Prints one table per "
                    "experiment (median learning time ±half range, coverage, episodes, moves/s, "
                    "solved/optimal) and a terminal plot. Progress on stderr. Ctrl-C keeps the "
                    "finished runs, writes their files, prints their table and exits 130. "
                    "--heuristic and --start apply where the experiment does not vary them.",
        examples="""
  tmaze bench                                   # both figures at the paper's sizes, 5 repeats
  tmaze bench --experiment init --sizes 10:55:5
  tmaze bench --sizes 10:55 --json runs.jsonl --csv runs.csv
  tmaze bench --experiment heuristics --sizes 7,17,27 --repeats 1 --reference
  tmaze bench --mazes mazes/ --repeats 3 --agents 1 --threads 1
""")
    p.add_argument("--experiment", choices=("heuristics", "init", "all", "scale"), default="all",
                   help="which figure to reproduce; all = heuristics and init (default); scale "
                        "(not the paper): seconds to full coverage of big perfect mazes, with and "
                        "without replay")
    p.add_argument("--sizes", metavar="SIZES", default=None,
                   help="A:B (every size), A:B:STEP or a list 7,11,21 (default: the paper's, "
                        "7:77:10 for heuristics and 10:55:5 for init)")
    p.add_argument("--repeats", type=positive_int, default=5,
                   help="runs per size and variant, each on its own maze (default: 5, as the paper)")
    p.add_argument("--mazes", metavar="DIR", default=None,
                   help="learn the maze files of DIR instead of generated mazes (rows = files)")
    p.add_argument("--kind", choices=("paper", "perfect"), default=None,
                   help="generator of the mazes (default: paper, what made the paper's figures; "
                        "perfect for scale)")
    p.add_argument("--same-maze", action="store_true",
                   help="learn one maze per size --repeats times, as the paper did (default: a "
                        "maze per size and repeat)")
    add_learn_arguments(p)
    o = p.add_argument_group("output")
    o.add_argument("--json", metavar="FILE", default=None,
                   help="write one versioned record per run (JSON array; JSON Lines if FILE ends in .jsonl)")
    o.add_argument("--csv", metavar="FILE", default=None, help="write one CSV row per run")
    o.add_argument("--reference", action="store_true",
                   help="also run every maze and seed through the plain Python + numpy reference "
                        "(bench/reference_numpy.py) and print the speedup per row")
    o.add_argument("--reference-cap", type=positive_int, metavar="MOVES", default=2_000_000,
                   help="stop a reference run after this many moves; capped rows are marked "
                        "(default: 2000000)")
    o.add_argument("--no-plot", dest="plot", action="store_false", help="tables only")
    o.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_bench)


def cmd_bench(args) -> int:
    from tmaze import bench

    experiments = bench.PAPER_EXPERIMENTS if args.experiment == "all" else (args.experiment,)
    sizes = bench.parse_sizes(args.sizes) if args.sizes is not None else None
    if args.mazes is not None and sizes is not None:
        raise TmazeError("--sizes and --mazes exclude each other (the files have their sizes)")
    overrides = dict(
        heuristic=args.heuristic, start=args.start, episodes=args.episodes,
        max_moves=args.max_moves, gamma=args.gamma, eps_max=args.eps_max, eps_min=args.eps_min,
        decay=args.decay, alpha=args.alpha, reward=args.reward, agents=args.agents,
        threads=args.threads, tie_break=args.tie_break, until=args.until,
        time_limit_s=args.time_limit, replay=args.replay, trail_length=args.trail_length)
    return bench.run_command(
        experiments, sizes=sizes, repeats=args.repeats, seed=args.seed or 0, preset=args.preset,
        overrides=overrides, mazes_dir=args.mazes, kind=args.kind, json_path=args.json,
        csv_path=args.csv, reference_cap=args.reference_cap if args.reference else None,
        plot=args.plot, quiet=args.quiet, same_maze=args.same_maze)


# ----------------------------------------------------------------------------------------------------
# batch and report (tmaze/batch.py)


def add_batch_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "batch", help="run a sweep spec unattended: resumable, safe to interrupt",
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
""")
    p.add_argument("spec", metavar="SPEC", help="sweep spec file (TOML; JSON when named *.json)")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="results file, JSON lines (default: the spec's `output`, relative to the "
                        "spec's folder, else SPEC with .jsonl)")
    p.add_argument("--dry-run", action="store_true",
                   help="list the jobs on stdout (job_id, todo/done/failed, maze, values, seed); "
                        "run nothing")
    p.add_argument("--resume", action="store_true",
                   help="skip the jobs already recorded (what re-running always does; for scripts "
                        "that want to say so)")
    p.add_argument("--retry-failed", action="store_true",
                   help="run the jobs recorded as failed again (their failed lines are removed)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, default=1, metavar="N",
                       help="run N jobs at once in local processes, each with cores/N Taichi "
                            "threads unless the spec sets threads (default: 1, in this process)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="send the jobs to a running Dask distributed scheduler (needs "
                            "tmaze[cluster]); the results are written here")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="no progress lines (failures and the summary still go to stderr)")
    p.set_defaults(func=cmd_batch)


def cmd_batch(args) -> int:
    import signal

    from tmaze import batch

    spec = batch.load_spec(args.spec, output=args.output)
    if args.dry_run:
        records, _ = batch.read_results(spec.output)
        sys.stdout.write("".join(line + "\n" for line in batch.list_jobs(spec, records)))
        todo = len(batch.pending_jobs(spec.jobs, records))
        print(f"tmaze batch: {len(spec.jobs)} jobs, {len(spec.jobs) - todo} already in "
              f"{spec.output}, {todo} to run", file=sys.stderr)
        return 0
    summary = batch.run_sweep(spec, workers=args.workers, scheduler=args.scheduler,
                              retry_failed=args.retry_failed,
                              reporter=batch.Reporter(0, quiet=args.quiet))
    text = (f"{summary.ran} jobs run, {summary.skipped} already recorded, {summary.failed} "
            f"failed, of {summary.total}; results in {spec.output}")
    if summary.signum:
        text = (f"stopped by {signal.Signals(summary.signum).name}: {text}; run the same command "
                "again to resume")
    try:
        print(f"tmaze batch: {text}", file=sys.stderr)
    except OSError:  # stderr's reader (an SSH session) is gone; the results file says it all
        pass
    return summary.exit_status


def add_report_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "report", help="tables and plots of results files (tmaze batch, bench --json)",
        description="Print the tables and plots of `tmaze bench` from results files: the JSON "
                    "lines of `tmaze batch` (so a sweep run elsewhere is read here) or the output "
                    "of `tmaze bench --json`. Failed jobs are counted on stderr, not tabulated.",
        examples="""
  tmaze report results.jsonl
  tmaze report lab1.jsonl lab2.jsonl --no-plot
""")
    p.add_argument("results", nargs="+", metavar="RESULTS", help="results files")
    p.add_argument("--no-plot", action="store_true", help="tables only")
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    from tmaze import batch, bench

    records, failed, notes = batch.read_report(args.results)
    for note in notes:
        warn(note)
    if failed:
        first = failed[0]
        warn(f"{len(failed)} failed job{'s' * (len(failed) > 1)} not shown (first: "
             f"{first.get('job_id')}: {first.get('error')})")
    if not records:
        raise TmazeError(f"{', '.join(args.results)}: no finished runs to report")
    text = bench.render_tables(records)
    if not args.no_plot:
        plots = bench.render_plots(records)
        if plots:
            text += "\n" + plots
    sys.stdout.write(text)
    return 0


# ----------------------------------------------------------------------------------------------------
# tui (the Textual app lives in tui/, imported only here, lazily)


def add_tui_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "tui", help="watch the agents learn a maze, live, in the terminal",
        description="A terminal UI over the same Learner as `tmaze train`: the maze with the "
                    "agents, pruned dead ends, a value heat map and the greedy path; episodes, "
                    "epsilon, moves/s, coverage and path length against the BFS optimum, live. "
                    "Keys: space run/pause, s step, r restart, h heuristic, v start mode, +/- "
                    "speed, n new maze, o open, w save the policy, ? help, q quit. Without MAZE a "
                    "generated maze (--size, --kind). Needs a terminal: over SSH use `ssh -t`; for "
                    "headless runs use `tmaze train`.",
        examples="""
  tmaze tui                                   # a generated 21x21 maze
  tmaze tui mazes/maze55.txt --heuristic greedy-deadend --start fixed
  tmaze tui mazes/maze41.txt --heuristic deadend --start varied --agents 64
  tmaze tui --size 101 --kind perfect --heuristic deadend --replay trail
  ssh -t host tmaze tui --ascii               # plain characters instead of colour blocks
""")
    add_maze_arguments(p, required=False)
    add_learn_arguments(p)
    t = p.add_argument_group("tui options")
    t.add_argument("--size", type=maze_size, default=(21, 21), metavar="SIZE",
                   help="N or HxW of the generated maze when no MAZE is given, and of `n` "
                        "(default: 21)")
    t.add_argument("--kind", choices=("perfect", "paper"), default="perfect",
                   help="generator of the generated maze and of `n` (default: perfect)")
    t.add_argument("--maze-seed", type=int, default=0, metavar="N",
                   help="seed of the generated maze (default: 0; `n` counts up from it)")
    t.add_argument("--paused", action="store_true", help="open paused (space starts learning)")
    t.add_argument("--speed", type=int, default=None, metavar="LEVEL",
                   help="initial speed level, 1 (slow motion) to 8 (50 ms chunks); "
                        "default: 7 (20 ms chunks)")
    t.add_argument("--fps", type=float, default=None,
                   help="frame rate cap (default: 20, 10 above 128x128 cells)")
    t.add_argument("--ascii", action="store_true",
                   help="draw the maze with plain characters (# wall, o path, @ agent, S, G)")
    p.set_defaults(func=cmd_tui)


def cmd_tui(args) -> int:
    from tmaze.generate import generate

    if args.maze is None:
        h, w = args.size
        maze = generate(h, w, kind=args.kind, seed=args.maze_seed)
    else:
        maze = load_maze(args)
    config = config_from_args(args)
    require_reachable_goal(maze, config)
    from tui.app import DEFAULT_SPEED, SPEEDS, make_app

    speed = DEFAULT_SPEED if args.speed is None else args.speed - 1
    if not 0 <= speed < len(SPEEDS):
        raise TmazeError(f"--speed must be 1..{len(SPEEDS)}")
    if args.fps is not None and not args.fps > 0:
        raise TmazeError("--fps must be > 0")
    if not (sys.stdout.isatty() and sys.stdin.isatty()):
        # Textual would write escape codes into the pipe and exit 0.
        raise TmazeError("tmaze tui needs a terminal (stdin and stdout are not both a TTY): "
                         "use ssh -t, or tmaze train for headless runs")
    app = make_app(maze, config, ascii=args.ascii, autostart=not args.paused, speed=speed,
                   fps=args.fps, kind=args.kind, maze_seed=args.maze_seed)
    app.run()
    if app.result is not None:
        print(app.summary())
    return int(app.return_code or 0)


# ----------------------------------------------------------------------------------------------------
# Registration: one add_<cmd>_parser per command, in the order --help lists them.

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


if __name__ == "__main__":
    entry()
