"""Breadth-first distances of a big maze as one serial Taichi kernel (tmaze.core.metrics's big
mazes).

A queue walk from the goal, the same as tmaze.core.metrics' Python walk, compiled: the distances in
a ring of walls (-2 a wall, -1 a free cell not reached yet, so one read tells both) and a queue of
free cells, 4 bytes a cell each and nothing else. Serial on purpose: a perfect maze's BFS has as
many levels as its longest path (millions from 4001 x 4001 up), so a level-synchronous parallel
BFS would launch millions of tiny steps. `reach` is the same walk for a run's two numbers (the
start's distance and how many cells reach the goal): a bit a cell marks what is still to visit,
the queue wraps round a few slots (a level of a maze is narrow), and the walk counts levels
instead of storing every distance, so at 16001 x 16001 it needs 32 MB, not the 768 MB of a byte
grid and a slot per cell. Taichi is imported with this module and, if nothing in the process did
yet, initialised with one thread when a walk is asked for.
"""

import numpy as np

from tmaze.engine import runtime
from tmaze.engine.grid_bits import open_bits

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
    open_bits: nd(dtype=u8, ndim=1),
    queue: nd(dtype=i32, ndim=1),
    found: nd(dtype=i64, ndim=1),
    goal: i32,
    start: i32,
    width: i32,
):
    """open_bits: the padded grid (`width` with its ring) as bits, bit t % 8 of byte t // 8 set
    for a free cell not queued yet; the goal is free. The walk of _walk, each cell closed as it is
    queued, in a `queue` that wraps round (a power of two long); found: [the level at which
    `start` is queued (-1: never), the cells queued, or -1 if the queue outgrew its slots]. No
    branch on what a neighbour is: a maze's walls and free cells alternate unpredictably, and a
    misprediction costs more than the unconditional writes."""
    wrap = queue.shape[0] - 1
    open_bits[goal >> 3] = open_bits[goal >> 3] & ti.cast(~(1 << (goal & 7)), u8)
    queue[0] = goal
    head, tail = i64(0), i64(1)
    level, level_end = i64(0), i64(1)  # the queue holds levels in turn: level ends before level_end
    at_start = i64(-1)
    if goal == start:
        at_start = 0
    while head < tail:
        if tail - head + 4 > wrap:  # four more might overwrite the queue's head
            tail = -1
            break
        if head == level_end:
            level += 1
            level_end = tail
        s = queue[head & wrap]
        head += 1
        for d in ti.static((-width, width, -1, 1)):  # the ring of walls: no bounds to check
            t = s + d
            byte = open_bits[t >> 3]
            bit = ti.cast(1 << (t & 7), u8)
            is_open = ti.cast((byte & bit) != 0, i64)
            open_bits[t >> 3] = byte & ~bit
            at_start = ti.select((t == start) & (is_open == 1), level + 1, at_start)
            queue[tail & wrap] = t  # a slot past the queue's end unless t is open
            tail += is_open
    found[0] = at_start
    found[1] = tail


QUEUE_SLOTS = 1 << 16
"""Slots of reach's queue (256 KB): a BFS level of a perfect maze is a few dozen cells (under 100
at 16001 x 16001), an open room's a few times its side; a maze whose queue outgrows them is
walked again with a slot per free cell."""


def reach(grid: np.ndarray, goal: tuple[int, int], start: tuple[int, int]) -> tuple[int, int]:
    """(moves from `start` to `goal`, -1 when it cannot reach it; free cells that reach `goal`,
    the goal included, 0 when it is a wall): what distances() tells of these two, by one walk."""
    grid = np.asarray(grid)
    if not grid[goal]:
        return -1, 0
    return reach_of_bits(open_bits(grid), grid.shape[1], goal, start)


def reach_of_bits(bits: np.ndarray, width: int, goal: tuple[int, int], start: tuple[int, int]):
    """reach() of the maze whose free cells, `width` a row, are `bits` (grid_bits.open_bits; the
    goal free); `bits` is left as it was."""
    runtime.ensure(1)
    padded = width + 2
    goal_cell, start_cell = ((r + 1) * padded + c + 1 for r, c in (goal, start))
    found = np.zeros(2, np.int64)
    size = QUEUE_SLOTS
    while True:
        _reach_walk(bits.copy(), np.empty(size, np.int32), found, goal_cell, start_cell, padded)
        if found[1] >= 0:
            return int(found[0]), int(found[1])
        # a slot per free cell, and the four past the end: a queue that cannot outgrow it (the
        # free cells counted a byte of bits at a time, not unpacked to a byte a cell)
        free = int(_ONES[bits].sum(dtype=np.int64))
        size = 1 << (free + 5).bit_length()


_ONES = np.array([bin(b).count("1") for b in range(256)], np.uint8)
"""The bits set in each byte value."""


def warm() -> None:
    """Taichi started and the walk loaded (on a maze of one cell): what a child prepared to walk
    a big maze does while its parent parses it (tmaze.core.background.prepare)."""
    reach_of_bits(open_bits(np.ones((1, 1), np.uint8)), 1, (0, 0), (0, 0))
