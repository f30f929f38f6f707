"""Breadth-first distances of a big maze as one serial Taichi kernel (tmaze.core.metrics's big
mazes).

A queue walk from the goal, the same as tmaze.core.metrics' Python walk, compiled: the distances in
a ring of walls (-2 a wall, -1 a free cell not reached yet, so one read tells both) and a queue of
free cells, 4 bytes a cell each and nothing else. Serial on purpose: a perfect maze's BFS has as
many levels as its longest path (millions from 4001 x 4001 up), so a level-synchronous parallel
BFS would launch millions of tiny steps. Taichi is imported with this module and, if nothing in
the process did yet, initialised with one thread when distances are asked for.
"""

import numpy as np

from tmaze.engine import runtime

ti = runtime.taichi()
i32, i64 = ti.i32, ti.i64
nd = ti.types.ndarray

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
