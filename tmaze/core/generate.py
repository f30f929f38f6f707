"""Maze generators: recursive backtrackers with an explicit stack, carving from (1, 1).

The maze is carved on a lattice of "rooms" at odd coordinates (1, 1), (1, 3), ... up to row H-2
and column W-2; a move goes two cells and knocks down the wall cell between. The outer border
stays wall, and for even sizes the last row and column stay wall too (only the (H-1) x (W-1) part
is carved, as the paper's code does for even n).

Two kinds:

* `perfect`: Algorithm 3 of the paper as printed. From the cell on top of the stack, pick
  uniformly among the 2-step moves to *unvisited* rooms; with none, pop (backtrack). The result is
  a tree: one path between any two free cells.
* `paper`: what the authors' code does, and what made the mazes of the paper's figures. While at
  least one 2-step neighbour is unvisited, pick uniformly among ALL in-bounds 2-step moves,
  visited or not, knock the wall down and move there (a visited target is pushed again); with
  none unvisited, backtrack. The mazes have loops and shortest paths near the Manhattan distance.

`braid=P` then removes a fraction P of the dead ends by knocking down one more wall at each, which
makes loops. Random numbers come from numpy.random.Generator(PCG64(seed)), drawn 65536 at a time,
so a seed gives the same maze on every machine.

The walks are pure Python; from KERNEL_MIN_ROOMS rooms they run as the serial Taichi kernels of
tmaze.engine.carve instead, fed the same draws in the same batches: the same maze, bit for bit.
"""

import itertools
import numbers
from array import array

import numpy as np

from tmaze.core.args import int_arg
from tmaze.core.errors import TmazeTypeError
from tmaze.core.limits import DEFAULT_MAX_CELLS
from tmaze.core.maze import Maze, MazeError, check_size, from_grid

KINDS = ("perfect", "paper")
MIN_SIZE = 5
_BATCH = 1 << 16  # random numbers drawn per refill: numpy per call is slow, per batch it is free
_BRAID_BATCH = 1 << 12  # 32-bit draws per refill of the braid kernel (one per braided dead end)
CARVERS = ("auto", "python", "taichi")
GENERATE_BYTES_PER_CELL = 10
"""A bound on the bytes a generate holds at its peak per cell of the maze: the grid, the walk's
rooms, stack and draws, the text written (measured: 6.5 at 16001 x 16001 perfect, 8 to 8.5 at
4001 x 4001 of either kind, Taichi's own memory included)."""
KERNEL_MIN_ROOMS = 500_000
"""From this many rooms (about 1415 x 1415) `auto` carves with the Taichi kernels: below it the
Python walk ends before importing and starting Taichi would (the break-even that
bench/big_files.py --reference measures).
Below, `tmaze generate` never imports Taichi."""


# The carve runs on the grid padded by two cells on every side, addressed by flat offsets, so a
# room's 2-step neighbours are always at +-2 rows / +-2 columns with no bounds test. Per cell,
# `unvisited` holds which of its four 2-step neighbours are unvisited rooms (bits up, down, left,
# right: the candidate order), shifted left by _SHIFT so `bits | code` indexes the choice table.
_PAD = 2
_SHIFT = 5
_UP, _DOWN, _LEFT, _RIGHT = (1 << (_SHIFT + b) for b in range(4))
_SENTINEL = 0
"""Padded cell (0, 0), never a room nor a room's neighbour: the bottom of the stack, 'unvisited'."""


def _choice_table(steps: tuple[int, int, int, int]) -> list[int]:
    """table[bits | code]: steps[d] for the candidate d (0-3: up, down, left, right) a draw picks.

    The Python walks take the half steps (to the wall cell) as `steps`, the kernels directions.
    A draw u picks candidate int(u * n) among the n neighbours set in `bits`; `code` packs
    int(u*2), int(u*3) and int(u*4) (computed by _code_array with the same float products), so any
    n from 1 to 4 is served by one lookup.
    """
    table = [0] * (16 << _SHIFT)
    for bits in range(1, 16):
        cand = [steps[b] for b in range(4) if bits >> b & 1]
        for f2, f3, f4 in itertools.product(range(2), range(3), range(4)):
            table[bits << _SHIFT | (f2 * 12 + f3 * 4 + f4)] = cand[(0, 0, f2, f3, f4)[len(cand)]]
    return table


def _code_array(rng: np.random.Generator, n: int = _BATCH) -> np.ndarray:
    """The next n draws u of rng.random, each as its choice-table code (uint8)."""
    u = rng.random(n)
    three, four = (u * 3).astype(np.uint8), (u * 4).astype(np.uint8)
    return (u * 2).astype(np.uint8) * 12 + three * 4 + four


def _codes(rng: np.random.Generator) -> bytes:
    """The next batch of codes, as bytes (iterating bytes gives Python ints: the fastest loop)."""
    return _code_array(rng).tobytes()


def _lattice(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """(rooms, neighbours) over the padded grid: room flags, and each room's neighbour bits."""
    hp, wp = 2 * rows + 1 + 2 * _PAD, 2 * cols + 1 + 2 * _PAD
    at_rooms = np.s_[_PAD + 1 : hp - _PAD : 2, _PAD + 1 : wp - _PAD : 2]
    rooms = np.zeros((hp, wp), dtype=bool)
    rooms[at_rooms] = True
    bits = np.zeros((hp, wp), dtype=np.uint16)
    room_bits = bits[at_rooms]  # a view: (rows, cols), one entry per room
    room_bits[1:, :] |= _UP
    room_bits[:-1, :] |= _DOWN
    room_bits[:, 1:] |= _LEFT
    room_bits[:, :-1] |= _RIGHT
    bits.flat[_SENTINEL] = _UP
    return rooms, bits


def _carve(rows: int, cols: int, kind: str, rng: np.random.Generator, compiled: bool) -> np.ndarray:
    """Run the backtracker on the room lattice; returns the (2*rows+1, 2*cols+1) carved grid."""
    if compiled:
        return _carve_compiled(rows, cols, kind, rng)
    rooms, bits = _lattice(rows, cols)
    hp, wp = rooms.shape
    first = (_PAD + 1) * wp + _PAD + 1  # room (0, 0), grid cell (1, 1)
    carved = bytearray(rooms.astype(np.uint8).tobytes())
    unvisited = array("H", bits.tobytes())
    if kind == "perfect":
        _walk_perfect(carved, unvisited, first, wp, rows * cols - 1, rng)
    else:
        _walk_paper(carved, unvisited, array("H", bits.tobytes()), first, wp, rng)
    grid = np.frombuffer(carved, dtype=np.uint8).reshape(hp, wp)
    return grid[_PAD : hp - _PAD, _PAD : wp - _PAD]


def _carve_compiled(rows: int, cols: int, kind: str, rng: np.random.Generator) -> np.ndarray:
    """The same walks as Taichi kernels, fed the same draws in the same batches: the same maze."""
    from tmaze.engine import carve

    table = np.array(_choice_table((0, 1, 2, 3)), dtype=np.int32)
    if kind == "perfect":
        moves = rows * cols - 1
        codes = np.concatenate([_code_array(rng) for _ in range(-(-moves // _BATCH))])[:moves]
        return carve.walk_perfect(rows, cols, table, codes, _SHIFT)
    batches = (_code_array(rng) for _ in itertools.count())
    return carve.walk_paper(rows, cols, table, batches, _SHIFT)


# The walks inline "visit a room" (clear its bit in its four neighbours' masks): a call per step
# would cost more than the step. `stack` holds the rooms under the current one, `cur`.


def _walk_perfect(carved, unvisited, cur: int, wp: int, moves: int, rng) -> None:
    """Algorithm 3: step to a random unvisited neighbour; with none, backtrack. A tree takes exactly
    `moves` (rooms - 1) steps, one draw each."""
    table, wp2 = _choice_table((-wp, wp, -1, 1)), 2 * wp
    not_up, not_down, not_left, not_right = ~_UP, ~_DOWN, ~_LEFT, ~_RIGHT
    stack = [_SENTINEL]
    push, pop = stack.append, stack.pop
    unvisited[cur - wp2] &= not_down
    unvisited[cur + wp2] &= not_up
    unvisited[cur - 2] &= not_right
    unvisited[cur + 2] &= not_left
    bits = unvisited[cur]
    while moves > 0:
        codes = _codes(rng)
        for code in codes[:moves]:
            half = table[bits | code]
            push(cur)
            cur += half
            carved[cur] = 1  # the wall between
            cur += half
            unvisited[cur - wp2] &= not_down
            unvisited[cur + wp2] &= not_up
            unvisited[cur - 2] &= not_right
            unvisited[cur + 2] &= not_left
            bits = unvisited[cur]
            while not bits:  # backtrack
                cur = pop()
                bits = unvisited[cur]
        moves -= len(codes)


def _walk_paper(carved, unvisited, inbounds, cur: int, wp: int, rng) -> None:
    """The authors' code: while some neighbour is unvisited, step to ANY in-bounds neighbour (a
    visited one is pushed again); with none unvisited, backtrack. Draws are taken as needed."""
    table, wp2 = _choice_table((-wp, wp, -1, 1)), 2 * wp
    not_up, not_down, not_left, not_right = ~_UP, ~_DOWN, ~_LEFT, ~_RIGHT
    visited = bytearray(len(carved))
    visited[cur] = 1
    stack = [_SENTINEL]
    push, pop = stack.append, stack.pop
    unvisited[cur - wp2] &= not_down
    unvisited[cur + wp2] &= not_up
    unvisited[cur - 2] &= not_right
    unvisited[cur + 2] &= not_left
    while True:
        for code in _codes(rng):
            half = table[inbounds[cur] | code]
            push(cur)
            cur += half
            carved[cur] = 1
            cur += half
            if not visited[cur]:
                visited[cur] = 1
                unvisited[cur - wp2] &= not_down
                unvisited[cur + wp2] &= not_up
                unvisited[cur - 2] &= not_right
                unvisited[cur + 2] &= not_left
            while not unvisited[cur]:
                cur = pop()
            if cur == _SENTINEL:
                return


_DIRS = ((-1, 0), (1, 0), (0, -1), (0, 1))


def _braid(
    grid: np.ndarray,
    rows: int,
    cols: int,
    fraction: float,
    rng: np.random.Generator,
    compiled: bool,
) -> None:
    """Knock down one wall at a fraction of the dead ends (in place), preferring another dead end.

    Dead ends are always rooms (a knocked-down wall cell has two free neighbours). They are visited
    in random order; one an earlier knock already opened is skipped.
    """
    free = np.pad(grid != 0, 1).astype(np.int8)  # room (i, j) is padded cell (2i + 2, 2j + 2)
    deg = sum(
        free[2 + dr : 2 * rows + 1 + dr : 2, 2 + dc : 2 * cols + 1 + dc : 2] for dr, dc in _DIRS
    )
    ends = np.flatnonzero(deg.ravel() == 1)  # room indices i * cols + j, ascending
    order = rng.permutation(len(ends))
    chosen = ends[order[: int(round(fraction * len(ends)))]]
    if compiled:
        from tmaze.engine import carve

        carve.braid(grid, chosen, rows, cols, lambda: _uint32_draws(rng))
    else:
        _braid_python(grid, rows, cols, chosen.tolist(), rng)


def _braid_python(grid: np.ndarray, rows: int, cols: int, ends: list[int], rng) -> None:
    def degree(r: int, c: int) -> int:  # free neighbours of the room at cell (r, c)
        return int(grid[r - 1, c]) + int(grid[r + 1, c]) + int(grid[r, c - 1]) + int(grid[r, c + 1])

    for end in ends:
        i, j = divmod(end, cols)
        r, c = 2 * i + 1, 2 * j + 1
        if degree(r, c) != 1:
            continue
        closed = [
            (r + dr, c + dc, r + 2 * dr, c + 2 * dc)
            for dr, dc in _DIRS
            if 0 <= i + dr < rows and 0 <= j + dc < cols and not grid[r + dr, c + dc]
        ]
        preferred = [x for x in closed if degree(x[2], x[3]) == 1] or closed
        wr, wc, _, _ = preferred[int(rng.integers(len(preferred)))]
        grid[wr, wc] = 1


def _uint32_draws(rng: np.random.Generator, n: int = _BRAID_BATCH) -> np.ndarray:
    """The next n 32-bit draws (as uint64) in the order rng.integers reads them: numpy's Lemire
    method takes the bit generator's next_uint32, the held upper half of a 64-bit output first,
    then each new output low half first. The braid is rng's last use: nothing reads it after."""
    state = rng.bit_generator.state
    held = [state["uinteger"]] if state["has_uint32"] else []
    state["has_uint32"] = 0
    rng.bit_generator.state = state
    raw = rng.bit_generator.random_raw(n // 2)
    halves = np.stack([raw & 0xFFFFFFFF, raw >> 32], axis=1).ravel()
    return np.concatenate([np.array(held, dtype=np.uint64), halves])


def check_memory(height: int, width: int) -> None:
    """Refuse (MazeError) a maze whose generation would not fit in the machine's memory."""
    from tmaze.core.config import available_memory

    need, have = GENERATE_BYTES_PER_CELL * int(height) * int(width), available_memory()
    if have is not None and need > have:
        raise MazeError(
            f"a {height}x{width} maze needs {need / 2**30:.1f} GiB to generate; the machine has "
            f"{have / 2**30:.1f} GiB available"
        )


def generate(
    height: int,
    width: int,
    kind: str = "perfect",
    seed: int = 0,
    braid: float = 0.0,
    carver: str = "auto",
    max_cells: int = DEFAULT_MAX_CELLS,
) -> Maze:
    """A height x width maze (each >= 5, at most `max_cells` cells: tmaze.core.limits) of the given
    kind; start (1, 1), goal the default.

    `carver` picks the walk's implementation, never the maze: "python", "taichi" (the kernels of
    tmaze.engine.carve: worth it at any size once Taichi runs in the process), or "auto" (Taichi
    from KERNEL_MIN_ROOMS rooms)."""
    for name, value in (("height", height), ("width", width), ("seed", seed)):
        if not isinstance(value, numbers.Integral) or isinstance(value, bool):
            raise TmazeTypeError(f"generate: {name} must be an integer, not {value!r}")
    if not isinstance(braid, numbers.Real) or isinstance(braid, bool):
        raise TmazeTypeError(f"generate: braid must be a number, not {braid!r}")
    if not isinstance(kind, str) or kind not in KINDS:
        raise MazeError(f"unknown maze kind {kind!r} (choose perfect or paper)")
    if int(height) < MIN_SIZE or int(width) < MIN_SIZE:
        raise MazeError(f"mazes are at least {MIN_SIZE}x{MIN_SIZE}, not {height}x{width}")
    if not isinstance(carver, str) or carver not in CARVERS:
        raise MazeError(f"unknown carver {carver!r} (choose auto, python or taichi)")
    if not 0.0 <= braid <= 1.0:
        raise MazeError(f"--braid is a fraction of dead ends between 0 and 1, not {braid}")
    if not 0 <= int(seed) < 2**64:
        raise MazeError(f"generate: seed must be in 0 .. 2**64-1, not {seed}")
    h, w = int(height), int(width)
    check_size(h, w, int_arg("generate", "max_cells", max_cells, 1))  # before anything is allocated
    rows, cols = (h - 1) // 2, (w - 1) // 2  # rooms at odd coordinates up to H-2 / W-2
    rng = np.random.Generator(np.random.PCG64(seed))
    grid = np.zeros((h, w), dtype=np.uint8)
    compiled = carver == "taichi" or (carver == "auto" and rows * cols >= KERNEL_MIN_ROOMS)
    grid[: 2 * rows + 1, : 2 * cols + 1] = _carve(rows, cols, kind, rng, compiled)
    if braid > 0:
        _braid(grid, rows, cols, braid, rng, compiled)
    source = f"generated:{kind}:{h}x{w}:seed={seed}" + (f":braid={braid:g}" if braid else "")
    return from_grid(grid, source=source)
