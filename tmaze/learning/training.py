"""`train(maze, ...)`: learn one maze from Python and get everything back as numpy.

The Python API's verb (`tmaze.train`): it drives a Learner to the end of its run and returns a
Result holding the run's numbers, the learned Policy, the greedy path from the start, the coverage
and the Q values. `drive` is the loop shared with the bench sweep.
"""

import os
import threading
from dataclasses import asdict, dataclass, field

import numpy as np

from tmaze.core.config import LearnConfig, make_config
from tmaze.core.errors import TmazeError, TmazeTypeError
from tmaze.core.maze import Maze, load
from tmaze.learning.learner import Learner, RunStats
from tmaze.learning.policy import Policy
from tmaze.records import record as records


@dataclass(frozen=True, eq=False, repr=False)
class Result:
    """What `train` learned: the run's numbers (`stats`), the policy, and numpy views of it."""

    maze: Maze
    stats: RunStats = field(repr=False)
    """The run's metrics under the record's names (episodes, moves, learning_time_s, ...)."""
    policy: Policy = field(repr=False)
    """The learned greedy policy: save it, load it, follow it from any cell."""
    q: np.ndarray = field(repr=False)
    """(H, W, 4) float64 Q of every action (up, down, left, right); 0 where unknown or absent."""
    path: list = field(repr=False)
    """Cells (row, col) of the greedy path from the start; it ends at the goal when solved."""

    @property
    def config(self) -> LearnConfig:
        """The config the run used, with agents and threads resolved."""
        return self.stats.config

    @property
    def solved(self) -> bool:
        """The greedy path from the start reaches the goal."""
        return self.stats.solved

    @property
    def path_length(self) -> int | None:
        """Moves of the greedy path from the start to the goal; None when not solved."""
        return self.stats.path_length

    @property
    def shortest_path_length(self) -> int | None:
        """The BFS shortest path from the start to the goal."""
        return self.stats.shortest_path_length

    @property
    def optimal(self) -> bool:
        """The greedy path is a shortest path."""
        return self.stats.optimal

    @property
    def coverage_pct(self) -> float:
        """% of the free cells other than the goal whose greedy path reaches the goal."""
        return self.stats.coverage_pct

    def record(self, **extra) -> dict:
        """The run as a versioned JSON record (tmaze.records.record), `extra` keys added."""
        return records.make_record(self.maze, self.stats, **extra)

    def __repr__(self) -> str:
        return f"<tmaze.Result: {self}>"

    def __str__(self) -> str:
        s = self.stats
        path = f"path {s.path_length} moves (shortest {s.shortest_path_length})"
        return (
            f"{self.maze.height}x{self.maze.width} maze: "
            f"{'solved' if s.solved else 'not solved'}, "
            f"{path if s.solved else 'no path'}, coverage {s.coverage_pct:.1f} %, "
            f"{s.episodes} episodes, {s.moves} moves in {s.learning_time_s:.3f} s ({s.stop_reason})"
        )


def drive(learner: Learner, on_progress=None, chunk_s: float = 0.5) -> RunStats:
    """Run `learner` to its end, calling `on_progress(Progress)` after every chunk; returns its
    numbers. A KeyboardInterrupt cancels the learner and propagates."""
    covered = learner.config.until == "covered"  # then progress is coverage, not episodes
    try:
        for progress in learner.run(chunk_s=chunk_s, coverage=covered):
            if on_progress is not None:
                on_progress(progress)
    except KeyboardInterrupt:
        learner.cancel()
        raise
    return learner.result()


_ONE_RUN_AT_A_TIME = threading.RLock()
"""Held by a train call while its learner runs. Taichi is one runtime per process: its frontend
compiles a kernel through process-wide state (two threads compiling at once fail with "Kernels
cannot call other kernels"), and a run on another thread count restarts it under the other
runs' kernels. Re-entrant: an on_progress that trains runs inside its caller's turn."""


def train(
    maze,
    config: LearnConfig | None = None,
    *,
    preset: str | None = None,
    on_progress=None,
    **options,
) -> Result:
    """Learn `maze` (a Maze, or the path of a maze file) and return a Result.

    The config is `config`, or `preset` ("table1" or "table2", the paper's tables; LearnConfig's
    defaults otherwise), with `options` (any LearnConfig field: heuristic="deadend", seed=3, ...)
    on top. `on_progress(Progress)` is called after every chunk of learning. Bad options raise
    TmazeError with a one-line message. Calls from several threads run one at a time (Taichi is
    one runtime per process)."""
    if not isinstance(maze, Maze):
        if not isinstance(maze, (str, os.PathLike)):
            raise TmazeTypeError(
                f"train: maze must be a Maze or a maze file path, not {type(maze).__name__}"
            )
        maze = load(maze)
    if config is not None and not isinstance(config, LearnConfig):
        hint = f" (for a preset name, preset={config!r})" if isinstance(config, str) else ""
        raise TmazeTypeError(
            f"train: config must be a tmaze.LearnConfig, not {type(config).__name__}{hint}"
        )
    if on_progress is not None and not callable(on_progress):
        raise TmazeTypeError(f"train: on_progress must be callable, not {on_progress!r}")
    if config is None:
        config = make_config(preset, **options)
    elif preset is not None:
        raise TmazeError("train: give a config or a preset, not both")
    elif options:
        config = make_config(None, **{**asdict(config), **options})
    with _ONE_RUN_AT_A_TIME:
        learner = Learner(maze, config)
        stats = drive(learner, on_progress)
        policy = learner.policy()
        q = learner.q_values()
    return Result(maze=maze, stats=stats, policy=policy, q=q, path=policy.path(maze, maze.start))
