"""The maze generators' backtracking walks and braid as serial Taichi kernels: the same steps as
the pure-Python code of tmaze.generate, over the same arrays, 30 to 100 times faster.

tmaze.generate owns the lattice and the random numbers; it hands over numpy arrays (changed in
place) and choice-table codes drawn exactly as its Python walks draw them, so both give the same
maze bit for bit. Taichi is imported and, if nothing in the process did yet, initialised with one
thread when this module is imported (tmaze.generate imports it lazily, for big mazes only).

The arrays, over the padded grid addressed by flat offsets (see tmaze.generate):
  carved     u8, 1 = free (rooms from the start; the walk frees the wall cells it knocks down)
  unvisited  u16, per cell the bits of its unvisited 2-step neighbours (up, down, left, right)
             at bit `shift` + 0..3; cell 0 is the stack's bottom and reads non-zero
  table      i64, table[bits | code] = the half step (to the wall cell) a draw picks
"""

from collections.abc import Iterator

import numpy as np

from tmaze.engine import runtime

ti = runtime.taichi()
if runtime.threads() is None:  # a walk is serial: one thread is all it needs
    runtime.init(1)
i32, i64, u8, u16, u64 = ti.i32, ti.i64, ti.u8, ti.u16, ti.u64
nd = ti.types.ndarray


@ti.func
def visit(unvisited: ti.template(), cur, wp2, shift):
    """Room `cur` is visited: clear its bit in its four neighbours' masks."""
    up, down, left, right = 1 << shift, 2 << shift, 4 << shift, 8 << shift
    unvisited[cur - wp2] = ti.cast(ti.cast(unvisited[cur - wp2], i32) & ~down, u16)
    unvisited[cur + wp2] = ti.cast(ti.cast(unvisited[cur + wp2], i32) & ~up, u16)
    unvisited[cur - 2] = ti.cast(ti.cast(unvisited[cur - 2], i32) & ~right, u16)
    unvisited[cur + 2] = ti.cast(ti.cast(unvisited[cur + 2], i32) & ~left, u16)


@ti.kernel
def _perfect(
    carved: nd(dtype=u8, ndim=1),
    unvisited: nd(dtype=u16, ndim=1),
    stack: nd(dtype=i64, ndim=1),
    codes: nd(dtype=u8, ndim=1),
    table: nd(dtype=i64, ndim=1),
    first: i64,
    wp: i64,
    shift: i32,
):
    cur, sp, wp2 = first, 0, 2 * wp
    stack[0] = 0  # the bottom: cell 0, never a room
    visit(unvisited, cur, wp2, shift)
    bits = ti.cast(unvisited[cur], i32)
    k = ti.cast(0, i64)
    while k < codes.shape[0]:
        half = table[bits | ti.cast(codes[k], i32)]
        sp += 1
        stack[sp] = cur
        cur += half
        carved[cur] = 1  # the wall between
        cur += half
        visit(unvisited, cur, wp2, shift)
        bits = ti.cast(unvisited[cur], i32)
        while bits == 0:  # backtrack
            cur = stack[sp]
            sp -= 1
            bits = ti.cast(unvisited[cur], i32)
        k += 1


@ti.kernel
def _paper(
    carved: nd(dtype=u8, ndim=1),
    unvisited: nd(dtype=u16, ndim=1),
    inbounds: nd(dtype=u16, ndim=1),
    visited: nd(dtype=u8, ndim=1),
    stack: nd(dtype=i64, ndim=1),
    codes: nd(dtype=u8, ndim=1),
    table: nd(dtype=i64, ndim=1),
    state: nd(dtype=i64, ndim=1),
    wp: i64,
    shift: i32,
) -> i32:
    """Consume `codes` from the walk's `state` (current room, stack top); 1 when the walk ended
    (then state[2] is how many codes it used)."""
    cur, sp, wp2 = state[0], state[1], 2 * wp
    if visited[cur] == 0:  # the first call: the walk starts by visiting room `first`
        visited[cur] = 1
        visit(unvisited, cur, wp2, shift)
    done = 0
    k = ti.cast(0, i64)
    while k < codes.shape[0] and done == 0:
        half = table[ti.cast(inbounds[cur], i32) | ti.cast(codes[k], i32)]
        sp += 1
        stack[sp] = cur
        cur += half
        carved[cur] = 1
        cur += half
        if visited[cur] == 0:
            visited[cur] = 1
            visit(unvisited, cur, wp2, shift)
        while unvisited[cur] == 0:
            cur = stack[sp]
            sp -= 1
        if cur == 0:
            done = 1
        k += 1
    state[0], state[1], state[2] = cur, sp, k
    return done


def walk_perfect(
    carved: np.ndarray,
    unvisited: np.ndarray,
    first: int,
    wp: int,
    table: np.ndarray,
    codes: np.ndarray,
    shift: int,
) -> None:
    """Algorithm 3 from room `first`: one step per code (len(codes) = rooms - 1), in place."""
    stack = np.empty(len(codes) + 1, dtype=np.int64)  # a tree's path is at most every room
    _perfect(carved, unvisited, stack, codes, table, first, wp, shift)


def walk_paper(
    carved: np.ndarray,
    unvisited: np.ndarray,
    inbounds: np.ndarray,
    first: int,
    wp: int,
    table: np.ndarray,
    batches: Iterator[np.ndarray],
    shift: int,
) -> None:
    """The authors' walk from room `first`, taking code batches as it needs them (it ends within
    the last one taken, as the Python walk does), in place."""
    visited = np.zeros(len(carved), dtype=np.uint8)
    state = np.array([first, 0, 0], dtype=np.int64)
    stack = np.zeros(1 << 16, dtype=np.int64)
    for codes in batches:
        if len(stack) < state[1] + len(codes) + 1:  # each code pushes at most once
            stack = np.concatenate([stack, np.zeros(max(len(stack), len(codes)), np.int64)])
        if _paper(carved, unvisited, inbounds, visited, stack, codes, table, state, wp, shift):
            return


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
    preferring a wall onto another dead end, in place: tmaze.generate's braid, bit for bit.

    `more()` gives the next 32-bit draws (uint64) as numpy's Generator.integers reads them."""
    ends = np.ascontiguousarray(ends, dtype=np.int64)
    draws, state = more(), np.zeros(2, dtype=np.int64)
    while not _braid(grid, ends, draws, state, rows, cols):
        draws = np.concatenate([draws[state[1] :], more()])
        state[1] = 0
