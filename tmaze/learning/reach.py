"""A run's BFS numbers: the moves of the shortest path from the start (None: the goal is out of
its reach) and the share of free cells that can reach the goal, which `until optimal`, `until
covered` and the result take.

A big maze's walk runs in a child process (tmaze.core.background) while the engine is built, on
the core the build leaves idle, and the learning does not wait for it: the Learner asks, between
chunks, whether the numbers are in, and waits only as a run stops (see Learner._stop_reason).
`tmaze train` starts that child before it even reads the maze (prepare_child).
"""

from tmaze.core import background, metrics
from tmaze.core.errors import EnvironmentFailure
from tmaze.core.maze import Maze
from tmaze.engine import runtime
from tmaze.engine.grid_bits import open_bits

CHILD_BFS_CELLS = 1 << 25
"""From this many cells (5793 x 5793) a run's BFS walks in a child process beside the engine's
build, on the core the build leaves idle (0.5 s of walk off the command's path at 8001 x 8001);
the child's own start, about 0.5 s, is as long as the whole build of a smaller maze's, and at
4001 x 4001 a child gained nothing (bench/README.md)."""


def prepare_child(cells: int) -> None:
    """Start the BFS child of a run on a maze of about `cells` cells now, before the maze is
    read: its own start (the interpreter, Taichi, the walk's kernel; 0.6 s) then runs while this
    process reads the maze and not beside the engine's build. Nothing below CHILD_BFS_CELLS."""
    if cells >= CHILD_BFS_CELLS and not runtime.started():
        background.prepare("tmaze.engine.bfs:warm")


class Reach:
    """The BFS numbers of `maze`: `shortest` and `reachable_pct`, set once known()."""

    def __init__(self, maze: Maze):
        self.maze = maze
        self.shortest: int | None = None
        self.reachable_pct: float | None = None
        self._walking = None

    def begin(self) -> None:
        """Before the engine's build: the walk starts in a child for a maze of CHILD_BFS_CELLS
        and more whose build starts Taichi (a build that does not is shorter than the child's own
        start), else it runs here, once known() is asked, after the build. The child gets the
        free cells' bits (8 MB at 8001 x 8001), not the grid."""
        m = self.maze
        if m.height * m.width < CHILD_BFS_CELLS or runtime.started() or not m.grid[m.goal]:
            return
        from tmaze.engine import bfs  # imports Taichi here, before the build's arrays' thread

        self._walking = background.start(
            bfs.reach_of_bits, open_bits(m.grid), m.width, m.goal, m.start
        )

    def known(self, wait: bool) -> bool:
        """The numbers are in: a walk here is made now; a child's numbers are taken in once it
        has answered, or (`wait`) when it has not yet."""
        if self.reachable_pct is None and self._walking is None:
            self.shortest, self.reachable_pct = metrics.reach(self.maze)
        elif self._walking is not None and (wait or self._walking.ready()):
            walked, self._walking = self._walking, None
            self.shortest, self.reachable_pct = self._numbers_of(walked)
        return self.reachable_pct is not None

    def _numbers_of(self, walked) -> tuple[int | None, float]:
        """The child's walk's numbers, or this process's walk's when the child could not walk
        (its own Taichi start failing for want of memory, say: this process's has not)."""
        try:
            return metrics.reach_of_walk(self.maze, *walked())
        except (EnvironmentFailure, MemoryError):
            return metrics.reach(self.maze)
