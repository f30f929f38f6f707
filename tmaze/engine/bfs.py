"""Breadth-first distances of a big maze as one serial Taichi kernel (tmaze.metrics, big mazes).

A queue walk from the goal, the same as tmaze.metrics' Python walk, compiled: a few nanoseconds a
cell, and no structure beside the distances and the queue (4 bytes a cell, 4 a free cell). Serial
on purpose: a perfect maze's BFS has as many levels as its longest path (millions from 4001 x 4001
up), so a level-synchronous parallel BFS would launch millions of tiny steps. Taichi is imported
and, if nothing in the process did yet, initialised with one thread when this module is imported.
"""

import numpy as np

from tmaze.engine import runtime

ti = runtime.taichi()
if runtime.threads() is None:  # a walk is serial: one thread is all it needs
    runtime.init(1)
i32, i64, u8 = ti.i32, ti.i64, ti.u8
nd = ti.types.ndarray


@ti.kernel
def _walk(
    free: nd(dtype=u8, ndim=1),
    dist: nd(dtype=i32, ndim=1),
    queue: nd(dtype=i32, ndim=1),
    goal: i32,
    width: i32,
):
    """dist: -1 everywhere on entry; the goal is free. Visits in queue order, each cell once."""
    n = free.shape[0]
    dist[goal] = 0
    queue[0] = goal
    head, tail = i64(0), i64(1)
    while head < tail:
        s = queue[head]
        head += 1
        d = dist[s] + 1
        c = s % width
        # up, down, left, right; off the grid is wall (never across a row's end)
        if s >= width and free[s - width] != 0 and dist[s - width] < 0:
            dist[s - width] = d
            queue[tail] = s - width
            tail += 1
        if s + width < n and free[s + width] != 0 and dist[s + width] < 0:
            dist[s + width] = d
            queue[tail] = s + width
            tail += 1
        if c > 0 and free[s - 1] != 0 and dist[s - 1] < 0:
            dist[s - 1] = d
            queue[tail] = s - 1
            tail += 1
        if c + 1 < width and free[s + 1] != 0 and dist[s + 1] < 0:
            dist[s + 1] = d
            queue[tail] = s + 1
            tail += 1


def distances(grid: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """Moves from every cell to `goal` (int32, shape of grid); -1 for walls and cells that cannot
    reach it."""
    grid = np.asarray(grid)
    h, w = grid.shape
    free = np.ascontiguousarray(grid != 0).view(np.uint8).ravel()
    dist = np.full(h * w, -1, np.int32)
    g = goal[0] * w + goal[1]
    if free[g]:
        _walk(free, dist, np.empty(int(np.count_nonzero(free)), np.int32), g, w)
    return dist.reshape(h, w)
