"""The maze generators' backtracking walks and braid as serial Taichi kernels: the same decisions
as the pure-Python code of tmaze.core.generate, from the same draws, 20 to 60 times faster.

tmaze.core.generate owns the random numbers and the choice table; it hands over choice-table codes
drawn exactly as its Python walks draw them, so both give the same maze bit for bit. Taichi is
imported with this module (tmaze.core.generate imports it lazily, for big mazes only) and, if
nothing in the process did yet, initialised with one thread when a walk or a braid is asked for.

The walks run on the rooms alone, not on the grid's cells: one u16 per room, the lattice padded by
a room on every side (rooms (i, j) at (i + 1) * (cols + 2) + j + 1), a quarter of the cells, so
the random steps of the walk stay in cache. Per room, bits 0-3: its unvisited neighbours (up,
down, left, right, the candidate order); 4-7: its in-bounds neighbours; 8 and 9: the walls below
and to the right are knocked down; 10: visited (the paper walk). Pad room 0 reads "unvisited
neighbours": it is the bottom of the stack. The choice table maps (bits << shift | code) to the
direction (0-3) a draw picks.
"""

import numpy as np

from tmaze.engine import runtime

ti = runtime.taichi()
i32, i64, u8, u16, u64 = ti.i32, ti.i64, ti.u8, ti.u16, ti.u64
nd = ti.types.ndarray

UNVISITED, IN_BOUNDS = 0xF, 4  # mask of bits 0-3; shift of bits 4-7
DOWN_OPEN, RIGHT_OPEN, VISITED = 1 << 8, 1 << 9, 1 << 10


@ti.func
def clear_bit(room: ti.template(), k, bit):
    room[k] = ti.cast(ti.cast(room[k], i32) & ~bit, u16)


@ti.func
def set_bit(room: ti.template(), k, bit):
    room[k] = ti.cast(ti.cast(room[k], i32) | bit, u16)


@ti.func
def visit(room: ti.template(), cur, cw):
    """Room `cur` is visited: clear its bit in its four neighbours' masks."""
    clear_bit(room, cur - cw, 2)  # the room above loses its "down" neighbour
    clear_bit(room, cur + cw, 1)
    clear_bit(room, cur - 1, 8)
    clear_bit(room, cur + 1, 4)


@ti.func
def knock(room: ti.template(), cur, d, cw):
    """Knock down the wall from room `cur` in direction d; returns the room behind it."""
    nxt = cur + 1
    if d == 0:
        nxt = cur - cw
        set_bit(room, nxt, DOWN_OPEN)
    elif d == 1:
        nxt = cur + cw
        set_bit(room, cur, DOWN_OPEN)
    elif d == 2:
        nxt = cur - 1
        set_bit(room, nxt, RIGHT_OPEN)
    else:
        set_bit(room, cur, RIGHT_OPEN)
    return nxt


@ti.func
def unvisited(room: ti.template(), k):
    return ti.cast(room[k], i32) & UNVISITED


@ti.kernel
def _perfect(
    room: nd(dtype=u16, ndim=1),
    stack: nd(dtype=i64, ndim=1),
    codes: nd(dtype=u8, ndim=1),
    table: nd(dtype=i32, ndim=1),
    first: i64,
    cw: i64,
    shift: i32,
):
    cur, sp = first, 0
    stack[0] = 0  # pad room 0: the bottom
    visit(room, cur, cw)
    k = ti.cast(0, i64)
    while k < codes.shape[0]:
        d = table[unvisited(room, cur) << shift | ti.cast(codes[k], i32)]
        sp += 1
        stack[sp] = cur
        cur = knock(room, cur, d, cw)
        visit(room, cur, cw)
        while unvisited(room, cur) == 0:  # backtrack
            cur = stack[sp]
            sp -= 1
        k += 1


@ti.kernel
def _paper(
    room: nd(dtype=u16, ndim=1),
    stack: nd(dtype=i64, ndim=1),
    codes: nd(dtype=u8, ndim=1),
    table: nd(dtype=i32, ndim=1),
    state: nd(dtype=i64, ndim=1),
    cw: i64,
    shift: i32,
) -> i32:
    """Consume `codes` from the walk's `state` (current room, stack top); 1 when the walk ended."""
    cur, sp = state[0], state[1]
    if ti.cast(room[cur], i32) & VISITED == 0:  # the first call: start by visiting `first`
        set_bit(room, cur, VISITED)
        visit(room, cur, cw)
    done = 0
    k = ti.cast(0, i64)
    while k < codes.shape[0] and done == 0:
        bounds = ti.cast(room[cur], i32) >> IN_BOUNDS & 0xF
        d = table[bounds << shift | ti.cast(codes[k], i32)]
        sp += 1
        stack[sp] = cur
        cur = knock(room, cur, d, cw)
        if ti.cast(room[cur], i32) & VISITED == 0:
            set_bit(room, cur, VISITED)
            visit(room, cur, cw)
        while unvisited(room, cur) == 0:
            cur = stack[sp]
            sp -= 1
        if cur == 0:
            done = 1
        k += 1
    state[0], state[1] = cur, sp
    return done


def _rooms(rows: int, cols: int) -> np.ndarray:
    """The padded room array before the walk: every neighbour unvisited and in bounds."""
    room = np.zeros((rows + 2, cols + 2), dtype=np.uint16)
    inner = room[1:-1, 1:-1]
    inner[1:, :] |= 1
    inner[:-1, :] |= 2
    inner[:, 1:] |= 4
    inner[:, :-1] |= 8
    inner |= inner << IN_BOUNDS
    room[0, 0] = UNVISITED
    return room


def _grid(room: np.ndarray) -> np.ndarray:
    """The (2 rows + 1, 2 cols + 1) grid of a walked room array: rooms and knocked walls free."""
    inner = room[1:-1, 1:-1]
    rows, cols = inner.shape
    grid = np.zeros((2 * rows + 1, 2 * cols + 1), dtype=np.uint8)
    grid[1::2, 1::2] = 1
    grid[2:-1:2, 1::2] = (inner[:-1, :] & DOWN_OPEN) != 0
    grid[1::2, 2:-1:2] = (inner[:, :-1] & RIGHT_OPEN) != 0
    return grid


def walk_perfect(rows: int, cols: int, table: np.ndarray, codes: np.ndarray, shift: int):
    """Algorithm 3 from room (0, 0), one step per code (len(codes) = rooms - 1); the grid."""
    runtime.ensure(1)
    room = _rooms(rows, cols)
    stack = np.empty(len(codes) + 1, dtype=np.int64)  # a tree's path is at most every room
    _perfect(room.ravel(), stack, codes, table, cols + 3, cols + 2, shift)
    return _grid(room)


def walk_paper(rows: int, cols: int, table: np.ndarray, batches, shift: int) -> np.ndarray:
    """The authors' walk from room (0, 0), taking code batches from the iterator `batches` as it
    needs them (it ends within the last one taken, as the Python walk does); the grid."""
    runtime.ensure(1)
    room = _rooms(rows, cols)
    state = np.array([cols + 3, 0], dtype=np.int64)
    stack = np.zeros(1 << 16, dtype=np.int64)
    for codes in batches:
        if len(stack) < state[1] + len(codes) + 1:  # each code pushes at most once
            stack = np.concatenate([stack, np.zeros(max(len(stack), len(codes)), np.int64)])
        if _paper(room.ravel(), stack, codes, table, state, cols + 2, shift):
            return _grid(room)
    raise ValueError("walk_paper: the batches ran out before the walk ended")


_DIRS = ((-1, 0), (1, 0), (0, -1), (0, 1))  # up, down, left, right: the candidate order


@ti.func
def degree(grid: ti.template(), r, c):
    """Free neighbours of the cell (r, c)."""
    return (
        ti.cast(grid[r - 1, c], i32)
        + ti.cast(grid[r + 1, c], i32)
        + ti.cast(grid[r, c - 1], i32)
        + ti.cast(grid[r, c + 1], i32)
    )


@ti.kernel
def _braid(
    grid: nd(dtype=u8, ndim=2),
    ends: nd(dtype=i64, ndim=1),
    draws: nd(dtype=u64, ndim=1),
    state: nd(dtype=i64, ndim=1),
    rows: i64,
    cols: i64,
) -> i32:
    """Braid the dead ends from ends[state[0]], taking draws from draws[state[1]]; 1 when done,
    0 when the draws ran out before an end's pick (state then points at that end)."""
    k, pos, starved = state[0], state[1], 0
    low, top = ti.u64(0xFFFFFFFF), ti.u64(0x100000000)
    while k < ends.shape[0] and starved == 0:
        i, j = ends[k] // cols, ends[k] % cols
        r, c = 2 * i + 1, 2 * j + 1
        if degree(grid, r, c) == 1:
            closed, preferred = 0, 0  # direction bits: walls to knock, those onto another end
            for d in ti.static(range(4)):
                dr, dc = ti.static(_DIRS[d])
                inside = 0 <= i + dr and i + dr < rows and 0 <= j + dc and j + dc < cols
                if inside and grid[r + dr, c + dc] == 0:
                    closed |= 1 << d
                    if degree(grid, r + 2 * dr, c + 2 * dc) == 1:
                        preferred |= 1 << d
            cand = closed
            if preferred != 0:
                cand = preferred
            n = (cand & 1) + (cand >> 1 & 1) + (cand >> 2 & 1) + (cand >> 3 & 1)
            pick, at = 0, pos
            if n > 1:  # numpy's Generator.integers(n): Lemire's method on 32-bit draws
                nn = ti.cast(n, u64)
                threshold = (top - nn) % nn
                left = ti.u64(0)
                m = ti.u64(0)
                first = 1
                while at >= 0 and (first == 1 or left < threshold):
                    if at >= draws.shape[0]:
                        at = -1
                    else:
                        m = draws[at] * nn
                        at += 1
                        left = m & low
                        first = 0
                pick = ti.cast(m >> 32, i32)
            if at < 0:
                starved = 1
            else:
                pos = at
                seen = 0
                for d in ti.static(range(4)):
                    dr, dc = ti.static(_DIRS[d])
                    if cand >> d & 1:
                        if seen == pick:
                            grid[r + dr, c + dc] = 1
                        seen += 1
                k += 1
        else:
            k += 1
    state[0], state[1] = k, pos
    return 1 - starved


def braid(grid: np.ndarray, ends: np.ndarray, rows: int, cols: int, more) -> None:
    """Knock down one wall at each dead end of `ends` (room indices, in order) that is still one,
    preferring a wall onto another dead end, in place: tmaze.core.generate's braid, bit for bit.

    `more()` gives the next 32-bit draws (uint64) as numpy's Generator.integers reads them."""
    runtime.ensure(1)
    ends = np.ascontiguousarray(ends, dtype=np.int64)
    draws, state = more(), np.zeros(2, dtype=np.int64)
    while not _braid(grid, ends, draws, state, rows, cols):
        draws = np.concatenate([draws[state[1] :], more()])
        state[1] = 0
