"""`tmaze train`: learn a maze headless and print a summary or one JSON result."""

import contextlib
import os

from tmaze.cli.common import (
    add_learn_arguments,
    add_maze_arguments,
    config_from_args,
    declare_paths,
    load_maze,
    make_subparser,
    require_learnable,
    warn,
)
from tmaze.core.io import strict_json


def add_train_parser(subparsers) -> None:
    p = make_subparser(
        subparsers,
        "train",
        help="learn a maze headless; summary or --json result",
        description="Learn a maze with tabular Q-learning: many agents step in parallel Taichi "
        "kernels over one shared Q table. Prints a summary (or one JSON object with "
        "--json), progress on stderr (a bar on a terminal, plain lines in a log). "
        "Ctrl-C stops cleanly, reports the partial result and exits 130 (an existing --save file "
        "is then kept, not replaced by the partial policy); SIGTERM does the same and exits 143.",
        examples="""
  tmaze train mazes/maze21.txt
  tmaze train mazes/maze55.txt --heuristic greedy-deadend --json
  tmaze train mazes/maze41.txt --preset table2 --start varied --until covered
  tmaze train big.txt --start varied --heuristic deadend --replay --until covered
  tmaze train mazes/maze21.txt --save policy.npz && tmaze solve mazes/maze21.txt --policy policy.npz
  tmaze train mazes/maze55.txt --agents 64 --deterministic --json   # same result on any machine
""",
    )
    add_maze_arguments(p)
    add_learn_arguments(p)
    o = p.add_argument_group("output")
    o.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object on stdout (the record: episodes, moves, solved, "
        "coverage_pct, ...) and nothing else",
    )
    o.add_argument(
        "--save", metavar="FILE", help="save the learned policy (.npz) for `tmaze solve`"
    )
    o.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.add_argument(
        "--deterministic",
        action="store_true",
        help="learn through the packed engine: the result is the same with any --threads and on "
        "any machine (one thread advances the run; every option but --time-limit-s)",
    )
    declare_paths(p, inputs=(("maze", "maze file"),), outputs=(("save", "--save file"),))
    p.set_defaults(func=cmd_train)


def cmd_train(args) -> int:
    import signal

    from tmaze.core.progress import ProgressLine
    from tmaze.learning import policy as policies
    from tmaze.learning import reach
    from tmaze.learning.learner import Learner
    from tmaze.learning.many_runs import PackedLearner
    from tmaze.records.record import make_record

    if not args.deterministic:
        with contextlib.suppress(OSError):  # (reading the maze then says what is wrong)
            # the writer's paper layout: two bytes a cell
            reach.prepare_child(os.stat(args.maze).st_size // 2)
    maze = load_maze(args)
    config = config_from_args(args)
    require_learnable(maze, config)
    learner = (PackedLearner if args.deterministic else Learner)(maze, config)
    bar = ProgressLine("learning", quiet=args.quiet)

    stopped_by = []

    def interrupted(signum, frame):
        # The first Ctrl-C or SIGTERM stops after the running chunk and reports; a second one
        # aborts at once. (Cooperative: an exception raised here could land in a library's bare
        # `except:`, as during `import taichi`, and be lost.)
        stopped_by.append(signum)
        again = signal.default_int_handler if signum == signal.SIGINT else previous[signum]
        signal.signal(signum, again or signal.SIG_DFL)
        learner.cancel()

    previous = {sig: signal.signal(sig, interrupted) for sig in (signal.SIGINT, signal.SIGTERM)}
    # with --until covered the bar shows coverage (cheap to count in exact mode), else episodes;
    # with no bar the progress events take no readings (a big maze's greedy walk is millions of
    # moves), and the result takes its own
    covered = config.until == "covered"
    try:
        for p in learner.run(chunk_s=0.1, coverage=covered and not args.quiet):
            fraction = (
                (p.coverage_pct or 0.0) / 100 if covered else p.episode / max(1, p.episodes_total)
            )
            bar.update(
                fraction,
                f"episode {p.episode}/{p.episodes_total}  {p.moves:,} moves  "
                f"{p.moves_per_s / 1e6:.1f} M moves/s  eps {p.epsilon:.3f}  "
                + (
                    f"coverage {p.coverage_pct or 0.0:.1f} %"
                    if covered
                    else "solved"
                    if p.solved
                    else "not solved"
                ),
                force=p.done,
            )
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler or signal.SIG_DFL)
        bar.close()
    result = learner.result()
    saved = None
    if args.save is not None:
        if result.stop_reason == "cancelled" and os.path.lexists(args.save):
            warn(f"interrupted: {args.save} keeps its old policy (not replaced by a partial one)")
        else:
            policies.save(learner.policy(), args.save)
            saved = args.save
    if args.json:
        print(strict_json(make_record(maze, result)))
    else:
        print(train_summary(maze, result, saved=saved))
    if result.stop_reason != "cancelled":
        return 0
    return 143 if signal.SIGTERM in stopped_by else 130


def train_summary(maze, result, saved: str | None = None) -> str:
    """The human summary of a learning run."""
    c = result.config
    if result.solved:
        verdict = (
            "optimal"
            if result.optimal
            else f"{result.path_length - result.shortest_path_length} longer than shortest"
        )
        greedy = f"{result.path_length} moves (shortest {result.shortest_path_length}): {verdict}"
    elif result.shortest_path_length is None:
        greedy = "none: the start cannot reach the goal (no path exists)"
    else:
        greedy = f"does not reach the goal (shortest path {result.shortest_path_length})"
    rows = [
        ("maze", f"{maze.source} ({maze.height} x {maze.width}, {maze.free_cells} free cells)"),
        (
            "config",
            f"{c.heuristic} heuristic, {c.start} start, {c.agents} agents, "
            f"{result.threads} threads, seed {c.seed}"
            + (f", replay {c.replay}" if c.replay != "off" else ""),
        ),
        ("stopped", f"{result.stop_reason} after {result.episodes} of {c.episodes} episodes"),
        (
            "moves",
            f"{result.moves:,} in {result.learning_time_s:.3f} s "
            f"({result.moves_per_s / 1e6:.1f} M moves/s; compile {result.compile_time_s:.2f} s)",
        ),
        ("greedy path", greedy),
        ("coverage", f"{result.coverage_pct:.1f} % of free cells reach the goal greedily"),
        ("pruned", f"{result.pruned_actions} actions"),
    ]
    if saved:
        rows.append(("policy", f"saved to {saved}"))
    return "\n".join(f"{k + ':':13}{v}" for k, v in rows)
