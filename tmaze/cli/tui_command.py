"""`tmaze tui`: the Textual app (tui/ is imported only here, lazily, inside cmd_tui)."""

import os
import sys

from tmaze.cli.common import (
    add_kind_argument,
    add_learn_arguments,
    add_maze_arguments,
    config_from_args,
    declare_paths,
    load_maze,
    make_subparser,
    maze_size,
    require_learnable,
)
from tmaze.core.errors import TmazeError


def add_tui_parser(subparsers) -> None:
    p = make_subparser(
        subparsers,
        "tui",
        help="watch the agents learn a maze, live, in the terminal",
        description="A terminal UI over the same Learner as `tmaze train`: the maze with the "
        "agents, pruned dead ends, a value heat map and the greedy path; episodes, "
        "epsilon, moves/s, coverage and path length against the BFS optimum, live. "
        "Keys: space run/pause, s step, r restart, h heuristic, v start mode, +/- "
        "speed, m heat map, p path, c inspect a cell (arrows, a click, Escape), n new maze, "
        "o open, w save the policy, ? help, q quit. Without MAZE a generated maze (--size, "
        "--kind). --compare runs 2 to 4 variants side by side; --serve serves the app to a web "
        "browser. Needs a terminal: over SSH use `ssh -t` (or --serve and `ssh -L`); for "
        "headless runs use `tmaze train`.",
        examples="""
  tmaze tui                                   # a generated 21x21 maze
  tmaze tui mazes/maze55.txt --heuristic greedy-deadend --start fixed
  tmaze tui mazes/maze41.txt --heuristic deadend --start varied --agents 64
  tmaze tui --size 101 --kind perfect --heuristic deadend --replay trail
  tmaze tui mazes/maze21.txt --compare heuristic   # the four heuristics side by side
  tmaze tui mazes/maze41.txt --compare start --heuristic deadend
  tmaze tui mazes/maze41.txt --compare replay=off,trail --start varied
  ssh -t host tmaze tui --ascii               # plain characters instead of colour blocks
  tmaze tui mazes/maze41.txt --serve          # in a browser at http://localhost:8000
""",
    )
    add_maze_arguments(p, required=False)
    add_learn_arguments(p)
    t = p.add_argument_group("tui options")
    t.add_argument(
        "--size",
        type=maze_size,
        default=(21, 21),
        metavar="SIZE",
        help="N or HxW of the generated maze when no MAZE is given, and of `n` (default: 21)",
    )
    add_kind_argument(t, "generator of the generated maze and of `n`")
    t.add_argument(
        "--maze-seed",
        type=int,
        default=0,
        metavar="N",
        help="seed of the generated maze (default: 0; `n` counts up from it)",
    )
    t.add_argument("--paused", action="store_true", help="open paused (space starts learning)")
    t.add_argument(
        "--speed",
        type=int,
        default=None,
        metavar="LEVEL",
        help="initial speed level, 1 (slow motion) to 8 (50 ms chunks); default: 7 (20 ms chunks)",
    )
    t.add_argument(
        "--fps",
        type=float,
        default=None,
        help="frame rate cap (default: 20, 10 above 128x128 cells)",
    )
    t.add_argument(
        "--serve",
        action="store_true",
        help="serve the app to a web browser instead (textual-serve, the optional extra web); "
        "over SSH: ssh -L 8000:localhost:8000 host 'tmaze tui maze.txt --serve', then open "
        "http://localhost:8000",
    )
    t.add_argument("--port", type=int, default=8000, help="--serve's port (default: 8000)")
    t.add_argument(
        "--host",
        default="127.0.0.1",
        help="--serve's address (default: 127.0.0.1; another one serves the app to the network)",
    )
    t.add_argument(
        "--compare",
        metavar="WHAT",
        help="learn the maze with 2 to 4 variants side by side, same seed: `heuristic` (the "
        "four), `start` (fixed, varied, frontier) or FIELD=v1,v2,... for any learning option "
        "(e.g. replay=off,trail or agents=1,16); one shared coverage plot",
    )
    t.add_argument(
        "--ascii",
        action="store_true",
        help="draw the maze with plain characters (# wall, o path, @ agent, S, G)",
    )
    declare_paths(p, inputs=(("maze", "maze file"),))
    p.set_defaults(func=cmd_tui)


def cmd_tui(args) -> int:
    from tmaze.core.generate import generate

    if not 0 <= args.maze_seed < 2**64:  # what the generator takes
        raise TmazeError(f"--maze-seed must be in 0..{2**64 - 1}, not {args.maze_seed}")
    h, w = args.size
    if h * w > args.max_cells:  # the generated maze, and every maze of `n`
        raise TmazeError(f"--size {h}x{w} is {h * w} cells, more than --max-cells {args.max_cells}")
    if args.maze is None:
        maze = generate(h, w, kind=args.kind, seed=args.maze_seed)
    else:
        maze = load_maze(args)
    config = config_from_args(args)
    variants = None
    if args.compare is not None:
        from tui.compare import parse_compare

        variants = parse_compare(args.compare, config)
        for _, variant in variants:
            require_learnable(maze, variant)
    else:
        require_learnable(maze, config)
    from tui.app import make_app
    from tui.run_control import DEFAULT_SPEED, SPEEDS
    from tui.terminal import colour_level, under_web_driver

    speed = DEFAULT_SPEED if args.speed is None else args.speed - 1
    if not 0 <= speed < len(SPEEDS):
        raise TmazeError(f"--speed must be 1..{len(SPEEDS)}")
    if args.fps is not None and not args.fps > 0:
        raise TmazeError("--fps must be > 0")
    if args.serve:
        from tui.serve import serve

        return serve(getattr(args, "argv", sys.argv[1:]), args.host, args.port)
    streams = (sys.stdin, sys.stdout, sys.stderr)  # Textual draws on stderr, reads stdin
    if not all(s is not None and s.isatty() for s in streams) and not under_web_driver():
        # Textual would write escape codes into the pipe or the log, and exit 0.
        raise TmazeError(
            "tmaze tui needs a terminal (stdin, stdout and stderr are not all a TTY): "
            "use ssh -t, or tmaze train for headless runs"
        )
    colours = colour_level()
    if colours == "mono":
        os.environ.setdefault("NO_COLOR", "1")  # a terminal without colours: Textual's greys too
    options = dict(
        ascii=args.ascii, colours=colours, autostart=not args.paused, speed=speed, fps=args.fps
    )
    if variants is not None:
        from tui.compare import CompareApp

        app = CompareApp(maze, variants, **options)
    else:
        app = make_app(maze, config, kind=args.kind, maze_seed=args.maze_seed, **options)
    app.run()
    # compare mode says of every variant whether it finished; the single view only of a result
    said = variants is not None or app.result is not None
    if said and not under_web_driver():  # (there stdout is the browser's channel)
        print(app.summary())
    return int(app.return_code or 0)
