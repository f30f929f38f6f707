"""`tmaze info`, `tmaze generate` and `tmaze solve`: describe, make and walk mazes (no Taichi)."""

import sys

from tmaze.cli.common import (
    add_kind_argument,
    add_max_cells_argument,
    add_maze_arguments,
    declare_paths,
    load_maze,
    make_subparser,
    maze_size,
    parse_cell,
    seed_int,
    use_color,
    warn,
)
from tmaze.core.errors import TmazeError
from tmaze.core.io import strict_json


def add_info_parser(subparsers) -> None:
    p = make_subparser(
        subparsers,
        "info",
        help="describe a maze: size, start, goal, shortest path, loops",
        description="Describe a maze file: size, free cells, dead ends, start, goal, the shortest "
        "path length (BFS), the share of free cells that can reach the goal, and whether "
        "the maze is perfect (a tree), has loops or is in separate parts. Warns when the start "
        "cannot reach the goal.",
        examples="""
  tmaze info mazes/maze21.txt
  tmaze info mazes/maze21.txt --json
  tmaze info my.txt --format ascii --goal-cell 5,7
""",
    )
    add_maze_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object (for scripts)")
    declare_paths(p, inputs=(("maze", "maze file"),))
    p.set_defaults(func=cmd_info)


def maze_info(maze) -> dict:
    """The facts `tmaze info` reports, as JSON-ready values."""
    from tmaze.core import metrics

    dist = metrics.bfs_distances(maze.grid, maze.goal)  # once: the slow part on a big maze
    spl = metrics.shortest_path_length(maze, dist)
    shape = metrics.graph_shape(maze.grid)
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
        "perfect": shape.perfect,
        "parts": shape.parts,
        "loops": shape.loops,
        "digest": maze.digest(),
    }


def cmd_info(args) -> int:
    maze = load_maze(args)
    info = maze_info(maze)
    if info["shortest_path_length"] is None:
        warn(
            f"{maze.source}: the start {tuple(maze.start)} cannot reach the goal {tuple(maze.goal)}"
        )
    if args.json:
        print(strict_json(info))
        return 0
    spl = info["shortest_path_length"]
    rows = [
        ("maze", info["maze"]),
        ("size", f"{info['height']} x {info['width']} ({info['cells']} cells)"),
        ("free cells", info["free_cells"]),
        ("dead ends", info["dead_ends"]),
        ("start", "{},{}".format(*info["start"])),
        ("goal", "{},{}".format(*info["goal"])),
        (
            "shortest path",
            "none: the start cannot reach the goal" if spl is None else f"{spl} moves",
        ),
        ("reach the goal", f"{info['reachable_pct']:.1f} % of free cells"),
        ("shape", shape(info)),
        ("digest", info["digest"]),
    ]
    for key, value in rows:
        print(f"{key + ':':16}{value}")
    return 0


def shape(info: dict) -> str:
    """What maze_info says the maze graph is: a tree, with loops, in separate parts."""
    if info["perfect"]:
        return "perfect (a tree: one path between any two cells)"
    loops = f"has loops ({info['loops']:,} independent)" if info["loops"] else "no loops"
    if info["parts"] == 1:
        return loops
    return f"{loops}, in {info['parts']:,} separate parts (not every cell reaches every other)"


def add_generate_parser(subparsers) -> None:
    p = make_subparser(
        subparsers,
        "generate",
        help="generate a maze (recursive backtracker)",
        description="Generate a maze with a recursive backtracker and print it (or write it with "
        "-o). --kind perfect is the paper's Algorithm 3 (a tree); --kind paper is what the "
        "paper's code does (the mazes of its figures, with loops). The same size, seed "
        "and options give the same maze on any machine.",
        examples="""
  tmaze generate 21                        # 21x21 perfect maze on stdout
  tmaze generate 21x35 --seed 7 -o m.txt   # non-square, written atomically
  tmaze generate 41 --kind paper --format ascii
  tmaze generate 31 --braid 0.5 -o braided31.txt
""",
    )
    p.add_argument("size", type=maze_size, metavar="SIZE", help="N (square) or HxW, each >= 5")
    p.add_argument(
        "-o", "--output", metavar="FILE", help="write here (atomically) instead of stdout"
    )
    p.add_argument(
        "--seed", type=seed_int, default=0, help="random seed, 0 .. 2**64-1 (default: 0)"
    )
    add_max_cells_argument(p, "to generate mazes")
    add_kind_argument(p, "generator")
    p.add_argument(
        "--braid",
        type=float,
        default=0.0,
        metavar="P",
        help="remove this fraction (0..1) of dead ends, making loops (default: 0)",
    )
    p.add_argument(
        "--format",
        choices=("paper", "ascii"),
        default="paper",
        help="output format (default: paper, tab-separated 0/1)",
    )
    declare_paths(p, outputs=(("output", "output file"),))
    p.set_defaults(func=cmd_generate)


def cmd_generate(args) -> int:
    from tmaze.core.generate import check_memory, generate
    from tmaze.core.maze import check_size, dumps, save

    h, w = args.size
    check_size(h, w, args.max_cells)
    check_memory(h, w)
    maze = generate(
        h, w, kind=args.kind, seed=args.seed, braid=args.braid, max_cells=args.max_cells
    )
    if args.output is not None:
        save(maze, args.output, args.format)
    else:
        sys.stdout.write(dumps(maze, args.format))
    return 0


def add_solve_parser(subparsers) -> None:
    p = make_subparser(
        subparsers,
        "solve",
        help="draw a saved policy's greedy path on the maze",
        description="Follow a policy saved by `tmaze train --save` greedily from the start (or "
        "--from R,C) and draw the path on the maze: colours on a terminal, plain "
        "characters otherwise. Exit 0 when the path reaches the goal, 1 when not.",
        examples="""
  tmaze train mazes/maze21.txt --save p.npz -q && tmaze solve mazes/maze21.txt --policy p.npz
  tmaze solve mazes/maze21.txt --policy p.npz --from 5,9 --json
""",
    )
    add_maze_arguments(p)
    p.add_argument(
        "--policy", required=True, metavar="FILE", help="policy file from `tmaze train --save`"
    )
    p.add_argument(
        "--from",
        dest="from_cell",
        type=parse_cell,
        metavar="R,C",
        default=None,
        help="start the path here (default: the maze's start)",
    )
    p.add_argument(
        "--json", action="store_true", help="print one JSON object instead of the drawing"
    )
    p.add_argument(
        "--color",
        choices=("auto", "always", "never"),
        default="auto",
        help="colour the drawing (default: auto, on a terminal unless NO_COLOR is set)",
    )
    declare_paths(p, inputs=(("maze", "maze file"), ("policy", "policy file")))
    p.set_defaults(func=cmd_solve)


def cmd_solve(args) -> int:
    from tmaze.core import metrics
    from tmaze.learning import policy as policies

    maze = load_maze(args)
    policy = policies.load(args.policy, maze)
    start = args.from_cell or maze.start
    r, c = start
    if not (0 <= r < maze.height and 0 <= c < maze.width) or not maze.grid[r, c]:
        raise TmazeError(
            f"--from {r},{c} is not a free cell of the {maze.height}x{maze.width} maze"
        )
    path = policy.path(maze, start)
    reached = path[-1] == maze.goal
    dist = metrics.bfs_distances(maze.grid, maze.goal)
    shortest = int(dist[r, c]) if dist[r, c] >= 0 else None
    length = len(path) - 1 if reached else None
    if args.json:
        print(
            strict_json(
                {
                    "from": list(start),
                    "goal": list(maze.goal),
                    "reached": reached,
                    "path_length": length,
                    "shortest_path_length": shortest,
                    "optimal": reached and length == shortest,
                    "path": [list(p) for p in path],
                }
            )
        )
    else:
        print(draw_path(maze, path, use_color(sys.stdout, args.color)))
        if reached:
            verdict = (
                "optimal" if length == shortest else f"{length - shortest} longer than shortest"
            )
            print(f"path: {length} moves from {r},{c} to the goal (shortest {shortest}): {verdict}")
        else:
            print(
                f"path: stops after {len(path) - 1} moves without reaching the goal "
                + (f"(shortest {shortest})" if shortest is not None else "(no path exists)")
            )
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
    paint = {
        "#": "\x1b[90m#\x1b[0m",
        ".": " ",
        "*": "\x1b[1;33m*\x1b[0m",
        "S": "\x1b[1;32mS\x1b[0m",
        "G": "\x1b[1;31mG\x1b[0m",
    }
    return "\n".join("".join(paint[ch] for ch in row) for row in chars)
