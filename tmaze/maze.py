"""Mazes: the grid, its start and goal, reading and writing maze files.

(The foundation issue fills in the full file-format documentation and parsing here.)

A maze is an H x W grid of cells, 0 = wall, 1 = free. A free cell is a state; the actions are up, down,
left and right, and only moves into free cells exist (moves off the grid are walls). Start defaults to
(1, 1); the goal defaults to (H-2, W-2), stepping diagonally up-left until free, as the paper's code does.
"""

import hashlib
from dataclasses import dataclass

import numpy as np

from tmaze.errors import TmazeError

Cell = tuple[int, int]


class MazeError(TmazeError):
    """A maze file or maze option that cannot be used. The message names file, line and problem."""


@dataclass(frozen=True, eq=False)
class Maze:
    """A validated maze: `grid` (H, W) uint8 with 1 = free, read-only; `start` and `goal` free cells."""

    grid: np.ndarray
    start: Cell
    goal: Cell
    source: str = "<memory>"
    """Where the maze came from: a file path, or a generator description."""

    @property
    def height(self) -> int:
        return int(self.grid.shape[0])

    @property
    def width(self) -> int:
        return int(self.grid.shape[1])

    @property
    def free_cells(self) -> int:
        return int(np.count_nonzero(self.grid))

    def digest(self) -> str:
        """A stable hash of the grid, start and goal (hex): what a saved policy is tied to."""
        h = hashlib.sha256()
        h.update(f"{self.height}x{self.width};{self.start};{self.goal};".encode())
        h.update(np.ascontiguousarray(self.grid, dtype=np.uint8).tobytes())
        return h.hexdigest()[:16]


def default_goal(grid: np.ndarray) -> Cell | None:
    """(H-2, W-2), stepping diagonally up-left until free, as the paper's code does; None if none is."""
    r, c = grid.shape[0] - 2, grid.shape[1] - 2
    while r > 0 and c > 0:
        if grid[r, c]:
            return (r, c)
        r, c = r - 1, c - 1
    return None


def from_grid(grid, start: Cell | None = None, goal: Cell | None = None,
              source: str = "<memory>") -> Maze:
    """Validate a 0/1 grid and resolve the default start and goal into a Maze."""
    g = np.ascontiguousarray(np.asarray(grid) != 0, dtype=np.uint8)
    if g.ndim != 2 or g.shape[0] < 1 or g.shape[1] < 1:
        raise MazeError(f"{source}: a maze is a non-empty 2-D grid")
    if not g.any():
        raise MazeError(f"{source}: the maze has no free cell")
    start = (1, 1) if start is None else (int(start[0]), int(start[1]))
    if goal is None:
        goal = default_goal(g)
        if goal is None:
            raise MazeError(f"{source}: no free cell on the diagonal up-left of (H-2, W-2) "
                            "for the default goal; give --goal-cell R,C")
    goal = (int(goal[0]), int(goal[1]))
    for name, (r, c) in (("start", start), ("goal", goal)):
        if not (0 <= r < g.shape[0] and 0 <= c < g.shape[1]):
            raise MazeError(f"{source}: {name} ({r},{c}) is outside the {g.shape[0]}x{g.shape[1]} grid")
        if not g[r, c]:
            raise MazeError(f"{source}: {name} ({r},{c}) is on a wall")
    if start == goal:
        raise MazeError(f"{source}: start and goal are the same cell ({start[0]},{start[1]})")
    g.setflags(write=False)
    return Maze(grid=g, start=start, goal=goal, source=source)
