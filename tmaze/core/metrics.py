"""Reference metrics: BFS distances to the goal, shortest path, reachability, maze shape; the greedy
path; the value encoding (how the engine's values and action masks read as scores and Q).

Numpy and scipy, no taichi but for big mazes' BFS: that is the same queue walk as a compiled
kernel (tmaze.engine.bfs, imported only then). These are the ground truth that optimality and
coverage are measured against. Moves follow tmaze.core.maze.Action: up/down/left/right into free
cells; off the grid is wall.
"""

from typing import NamedTuple

import numpy as np

from tmaze.core.maze import Action, Cell, Maze

# scipy is imported inside the functions that need it: its import is slow, and `tmaze --help` (whose
# parsers import tmaze.learning.learner, which imports this module) must start fast.


PYTHON_BFS_CELLS = 1 << 18
"""Up to this many cells (512 x 512) bfs_distances walks in Python, which ends before
importing and starting Taichi would, which a sweep's maze maker and a small maze's `tmaze
train` are then spared; above, the same walk as a compiled kernel (tmaze.engine.bfs)."""


def bfs_distances(grid: np.ndarray, goal: Cell) -> np.ndarray:
    """Moves from every cell to `goal` (int32, shape of grid); -1 for walls and cells that cannot
    reach it."""
    grid = np.asarray(grid)
    if grid.size <= PYTHON_BFS_CELLS:
        return _bfs_python(grid, goal)
    from tmaze.engine import bfs

    return bfs.distances(grid, goal)


def _bfs_python(grid: np.ndarray, goal: Cell) -> np.ndarray:
    """bfs_distances as a queue walk over the grid in a ring of walls, as flat Python lists."""
    h, w = grid.shape
    width = w + 2
    free = np.pad(grid != 0, 1).ravel().tolist()
    dist = [-1] * len(free)
    g = (goal[0] + 1) * width + goal[1] + 1
    if free[g]:
        dist[g] = 0
        queue = [g]
        for s in queue:  # the list grows as it is walked: a FIFO queue
            d = dist[s] + 1
            for t in (s - width, s + width, s - 1, s + 1):
                if free[t] and dist[t] < 0:
                    dist[t] = d
                    queue.append(t)
    return np.array(dist, dtype=np.int32).reshape(h + 2, width)[1:-1, 1:-1].copy()


def shortest_path_length(maze: Maze, distances: np.ndarray | None = None) -> int | None:
    """Moves on a shortest path from the maze's start to its goal; None when there is none.

    `distances`: bfs_distances(maze.grid, maze.goal) if already computed (saves a BFS).
    """
    d = bfs_distances(maze.grid, maze.goal) if distances is None else distances
    steps = int(d[maze.start])
    return None if steps < 0 else steps


def reach(maze: Maze) -> tuple[int | None, float]:
    """(shortest_path_length, reachable_pct) of the maze by one BFS that keeps no distances (on
    big mazes a bit a cell and a small queue; tmaze.engine.bfs.reach)."""
    if maze.grid.size <= PYTHON_BFS_CELLS:
        d = _bfs_python(maze.grid, maze.goal)
        return shortest_path_length(maze, d), reachable_pct(maze, d)
    from tmaze.engine import bfs

    return reach_of_walk(maze, *bfs.reach(maze.grid, maze.goal, maze.start))


def reach_of_walk(maze: Maze, steps: int, reached: int) -> tuple[int | None, float]:
    """reach's numbers from the compiled walk's (tmaze.engine.bfs.reach: moves or -1, cells)."""
    return (None if steps < 0 else steps), _reachable_pct(maze, reached)


def reachable_mask(maze: Maze, distances: np.ndarray | None = None) -> np.ndarray:
    """bool (H, W): free cells from which the goal can be reached (the goal included)."""
    d = bfs_distances(maze.grid, maze.goal) if distances is None else distances
    return d >= 0


def reachable_pct(maze: Maze, distances: np.ndarray | None = None) -> float:
    """% of free cells other than the goal that can reach the goal (100.0 when there are none)."""
    if maze.free_cells <= 1:
        return 100.0
    return _reachable_pct(maze, int(reachable_mask(maze, distances).sum()))


def _reachable_pct(maze: Maze, reached: int) -> float:
    """reachable_pct from the free cells that reach the goal, the goal included."""
    others = maze.free_cells - 1
    return 100.0 * (reached - 1) / others if others > 0 else 100.0


def free_neighbours(grid: np.ndarray) -> np.ndarray:
    """int (H, W): number of free 4-neighbours of each cell (off the grid counts as wall)."""
    f = np.pad(np.asarray(grid) != 0, 1).astype(np.int8)
    return f[:-2, 1:-1] + f[2:, 1:-1] + f[1:-1, :-2] + f[1:-1, 2:]


def dead_ends(grid: np.ndarray) -> int:
    """Free cells with exactly one free neighbour."""
    free = np.asarray(grid) != 0
    return int(np.count_nonzero(free & (free_neighbours(grid) == 1)))


def edge_count(grid: np.ndarray) -> int:
    """Pairs of adjacent free cells (the edges of the maze graph)."""
    free = np.asarray(grid) != 0
    return int(
        np.count_nonzero(free[:, :-1] & free[:, 1:]) + np.count_nonzero(free[:-1] & free[1:])
    )


def components(grid: np.ndarray) -> int:
    """Connected parts of the free cells (4-neighbour moves; 0 without free cells)."""
    from scipy.ndimage import label

    return int(label(np.asarray(grid) != 0)[1])  # label's default structure: the 4 neighbours


def is_connected(grid: np.ndarray) -> bool:
    """True when every free cell can reach every other (and there is at least one)."""
    return components(grid) == 1


class GraphShape(NamedTuple):
    """What the maze graph is: its connected parts and independent loops (the cycle rank, edges
    - free cells + parts: 0 when every part is a tree, however many parts there are)."""

    parts: int
    loops: int

    @property
    def perfect(self) -> bool:
        """A tree: one part, no loops."""
        return self.parts == 1 and self.loops == 0


def graph_shape(grid: np.ndarray) -> GraphShape:
    parts = components(grid)
    return GraphShape(parts, edge_count(grid) - int(np.count_nonzero(grid)) + parts)


def is_perfect(grid: np.ndarray) -> bool:
    """A perfect maze is a tree: free cells connected and no loops."""
    return graph_shape(grid).perfect


# --- value encoding ---
# The engine keeps, per cell index s = r * W + c, an action mask (bit a set while Action a exists)
# and four values value[4 s + a]: in exact mode (learning rate 1) the integer D = moves to the goal
# after taking a (UNKNOWN while not learned; Q = reward * gamma^D), in float mode Q itself. Scores
# turn both into one float scale: higher is better, -inf where nothing is learned.

UNKNOWN = np.int32(2**30)
"""Exact mode: D of an action whose value is not learned yet (Q = 0)."""


def initial_mask(grid) -> np.ndarray:
    """(cells,) uint8: bit a of cell s set when Action a leads into a free cell (off the grid is
    wall)."""
    grid = np.asarray(grid)
    if grid.dtype != np.uint8 or grid.max(initial=0) > 1:  # any nonzero cell is free
        grid = (grid != 0).view(np.uint8)
    h, w = grid.shape
    bits = np.empty((h, w), np.uint8)
    # each neighbour's 0/1 byte times its action's bit, added (the bits are distinct), a block
    # of rows at a time: the temporaries stay in the last-level cache and the maze-sized output
    # is written once (a new big maze waits for this)
    rows = max(1, MASK_BLOCK_CELLS // max(w, 1))
    for r0 in range(0, h, rows):
        r1 = min(h, r0 + rows)
        own, out = grid[r0:r1], bits[r0:r1]
        np.multiply(own[:, 1:], np.uint8(1 << Action.RIGHT), out=out[:, :-1])
        out[:, -1] = 0
        out[:, 1:] += own[:, :-1] * np.uint8(1 << Action.LEFT)
        above = grid[max(r0 - 1, 0) : r1 - 1]  # one short at the grid's first row
        out[r1 - r0 - above.shape[0] :] += above * np.uint8(1 << Action.UP)
        below = grid[r0 + 1 : r1 + 1]  # one short at its last
        out[: below.shape[0]] += below * np.uint8(1 << Action.DOWN)
        out *= own
    return bits.ravel()


MASK_BLOCK_CELLS = 1 << 22
"""Cells of a block of rows in initial_mask: 4 MB buffers stay in the last-level cache, and few
blocks mean few numpy calls (the engine builds its arrays in a thread beside Taichi's start,
which holds the GIL: each call waits for it)."""


def scores(value: np.ndarray, exact: bool) -> np.ndarray:
    """Engine values as (cells, 4) float scores, higher is better, -inf where nothing is learned."""
    v = value.reshape(-1, 4)
    if exact:
        return np.where(v < UNKNOWN, -v.astype(np.float64), -np.inf)
    return np.where(v > 0, v, -np.inf)


def q_from_scores(score: np.ndarray, exact: bool, reward: float, gamma: float) -> np.ndarray:
    """Q values from scores: reward * gamma^D in exact mode; 0 where nothing is learned."""
    finite = np.isfinite(score)
    if exact:
        d = np.where(finite, -score, 0.0)
        return np.where(finite, reward * np.power(gamma, d), 0.0)
    return np.where(finite, score, 0.0)


def pruned_cells(grid: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: cells some action into which was removed by dead-end pruning."""
    h, w = grid.shape
    removed = (initial_mask(grid) & ~mask).reshape(h, w)
    out = np.zeros((h, w), bool)
    for a in Action:
        # the cell that action a of each cell leads into
        dr, dc = a.offset
        into = out[max(dr, 0) : h + min(dr, 0), max(dc, 0) : w + min(dc, 0)]
        came = removed[max(-dr, 0) : h + min(-dr, 0), max(-dc, 0) : w + min(-dc, 0)]
        into |= ((came >> a) & 1).astype(bool)
    return out


# --- greedy policy ---
# A greedy policy is given as `actions`: for every cell index s, the Action of largest learned value
# among the available ones, or -1 where no available action has a value yet. A greedy path follows
# these actions and ends at the goal or at a cell without one. A saved policy walks it here (numpy,
# no Taichi); a run's path length and coverage are the engines' readings (tmaze.engine.readings),
# by the same rule.


MASK_BITS = (np.arange(16)[:, None] >> np.arange(4)) & 1 == 1
"""(16, 4) bool: the actions of each 4-bit mask (row m: which bits of m are set)."""


def masked_scores(score: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """score: (cells, 4) float, higher is better, -inf where nothing is learned; mask: (cells,)
    uint8 bits of the available actions. Returns the scores with -inf where an action is not
    available."""
    return np.where(MASK_BITS[mask], score, -np.inf)


def greedy_actions(score: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per cell, the first action of highest score among those in `mask` with a finite score
    (arguments as for masked_scores). Returns int8 (cells,), -1 where no available action has a
    value."""
    masked = masked_scores(score, mask)
    best = np.argmax(masked, axis=1).astype(np.int8)  # argmax takes the first of equal values
    # the top by columns: max along an axis of 4 is a slow loop per cell in numpy
    top = np.maximum(np.maximum(masked[:, 0], masked[:, 1]), np.maximum(masked[:, 2], masked[:, 3]))
    best[~np.isfinite(top)] = -1
    return best


def greedy_path(actions: np.ndarray, width: int, start: int, goal: int, max_moves: int) -> list:
    """Cells of the greedy path from `start` (start included), at most `max_moves` moves; it ends at
    the goal when the policy leads there."""
    path = [start]
    s = start
    seen = {start}
    step = [a.cell_step(width) for a in Action]
    action = actions.item  # a Python int at once (int(actions[s]) makes a numpy scalar first)
    while s != goal and len(path) <= max_moves:
        a = action(s)
        if a < 0:
            break
        s += step[a]
        if s in seen:  # a cycle never reaches the goal
            break
        seen.add(s)
        path.append(s)
    return path
