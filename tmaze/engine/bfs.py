"""Breadth-first distances of a big maze as one serial Taichi kernel (tmaze.core.metrics's big
mazes).

A queue walk from the goal, the same as tmaze.core.metrics' Python walk, compiled: the distances in
a ring of walls (-2 a wall, -1 a free cell not reached yet, so one read tells both) and a queue of
free cells, 4 bytes a cell each and nothing else. Serial on purpose: a perfect maze's BFS has as
many levels as its longest path (millions from 4001 x 4001 up), so a level-synchronous parallel
BFS would launch millions of tiny steps. `reach` is the same walk for a run's two numbers (the
start's distance and how many cells reach the goal): a byte a cell marks what is still to visit,
and the walk counts levels instead of storing every distance. Taichi is imported with this module
and, if nothing in the process did yet, initialised with one thread when a walk is asked for.
"""

import numpy as np

from tmaze.engine import runtime

ti = runtime.taichi()
i32, i64 = ti.i32, ti.i64
u8, nd = ti.u8, ti.types.ndarray

WALL, UNREACHED = -2, -1


@ti.kernel
def _walk(dist: nd(dtype=i32, ndim=1), queue: nd(dtype=i32, ndim=1), goal: i32, width: i32):
    """dist: the padded grid (`width` with its ring), WALL or UNREACHED; the goal is free.
    Visits in queue order, each cell once."""
    dist[goal] = 0
    queue[0] = goal
    head, tail = i64(0), i64(1)
    while head < tail:
        s = queue[head]
        head += 1
        d = dist[s] + 1
        for t in ti.static((-width, width, -1, 1)):  # the ring: no bounds to check
            if dist[s + t] == UNREACHED:
                dist[s + t] = d
                queue[tail] = s + t
                tail += 1


def distances(grid: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """Moves from every cell to `goal` (int32, shape of grid); -1 for walls and cells that cannot
    reach it."""
    grid = np.asarray(grid)
    h, w = grid.shape
    dist = np.full((h + 2, w + 2), WALL, np.int32)
    free = grid != 0
    dist[1:-1, 1:-1] += free  # WALL + 1: UNREACHED
    if free[goal]:
        runtime.ensure(1)
        queue = np.empty(int(np.count_nonzero(free)), np.int32)
        del free
        _walk(dist.ravel(), queue, (goal[0] + 1) * (w + 2) + goal[1] + 1, w + 2)
    np.maximum(dist, UNREACHED, out=dist)  # walls read -1, as unreached cells do
    return dist[1:-1, 1:-1]


@ti.kernel
def _reach_walk(
    open_cells: nd(dtype=u8, ndim=1),
    queue: nd(dtype=i32, ndim=1),
    found: nd(dtype=i64, ndim=1),
    goal: i32,
    start: i32,
    width: i32,
):
    """open_cells: the padded grid (`width` with its ring), 1 a free cell not queued yet; the
    goal is free. The walk of _walk, each cell closed as it is queued; found: [the level at which
    `start` is queued (-1: never), the cells queued]."""
    open_cells[goal] = 0
    queue[0] = goal
    head, tail = i64(0), i64(1)
    level, level_end = i64(0), i64(1)  # the queue holds levels in turn: level ends before level_end
    at_start = i64(-1)
    if goal == start:
        at_start = 0
    while head < tail:
        if head == level_end:
            level += 1
            level_end = tail
        s = queue[head]
        head += 1
        for t in ti.static((-width, width, -1, 1)):  # the ring: no bounds to check
            if open_cells[s + t] == 1:
                open_cells[s + t] = 0
                if s + t == start:
                    at_start = level + 1
                queue[tail] = s + t
                tail += 1
    found[0] = at_start
    found[1] = tail


def reach(grid: np.ndarray, goal: tuple[int, int], start: tuple[int, int]) -> tuple[int, int]:
    """(moves from `start` to `goal`, -1 when it cannot reach it; free cells that reach `goal`,
    the goal included, 0 when it is a wall): what distances() tells of these two, by one walk."""
    grid = np.asarray(grid)
    h, w = grid.shape
    open_cells = np.zeros((h + 2, w + 2), np.uint8)
    np.not_equal(grid, 0, out=open_cells[1:-1, 1:-1], casting="unsafe")
    if not open_cells[goal[0] + 1, goal[1] + 1]:
        return -1, 0
    runtime.ensure(1)
    queue = np.empty(int(np.count_nonzero(open_cells)), np.int32)
    found = np.zeros(2, np.int64)
    cell = lambda rc: (rc[0] + 1) * (w + 2) + rc[1] + 1  # noqa: E731
    _reach_walk(open_cells.ravel(), queue, found, cell(goal), cell(start), w + 2)
    return int(found[0]), int(found[1])
