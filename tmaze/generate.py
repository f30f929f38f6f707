"""Maze generators: recursive backtrackers with an explicit stack, carving from (1, 1).

The maze is carved on a lattice of "rooms" at odd coordinates (1, 1), (1, 3), ... up to row H-2 and
column W-2; a move goes two cells and knocks down the wall cell between. The outer border stays wall,
and for even sizes the last row and column stay wall too (only the (H-1) x (W-1) part is carved, as the
paper's code does for even n).

Two kinds:

* `perfect`: Algorithm 3 of the paper as printed. From the cell on top of the stack, pick uniformly
  among the 2-step moves to *unvisited* rooms; with none, pop (backtrack). The result is a tree: one
  path between any two free cells.
* `paper`: what the authors' code does, and what made the mazes of the paper's figures. While at least
  one 2-step neighbour is unvisited, pick uniformly among ALL in-bounds 2-step moves, visited or not,
  knock the wall down and move there (a visited target is pushed again); with none unvisited,
  backtrack. The mazes have loops and shortest paths near the Manhattan distance.

`braid=P` then removes a fraction P of the dead ends by knocking down one more wall at each, which makes
loops. Random numbers come from numpy.random.Generator(PCG64(seed)), so a seed gives the same maze on
every machine.
"""

import numpy as np

from tmaze.maze import Maze, MazeError, from_grid

KINDS = ("perfect", "paper")
MIN_SIZE = 5
_BATCH = 1 << 16  # random numbers drawn per refill: numpy per call is slow, per batch it is free


def _lattice_neighbours(rows: int, cols: int) -> list[tuple[int, ...]]:
    """For each room (index i * cols + j), the rooms one 2-step move away, order up/down/left/right."""
    out = []
    for i in range(rows):
        for j in range(cols):
            n = []
            if i > 0:
                n.append((i - 1) * cols + j)
            if i < rows - 1:
                n.append((i + 1) * cols + j)
            if j > 0:
                n.append(i * cols + j - 1)
            if j < cols - 1:
                n.append(i * cols + j + 1)
            out.append(tuple(n))
    return out


class _Uniform:
    """Floats in [0, 1) drawn from the generator in batches (one deterministic stream)."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.buf: list[float] = []

    def refill(self) -> list[float]:
        self.buf = self.rng.random(_BATCH).tolist()
        self.buf.reverse()  # pop() from the end then yields them in drawn order
        return self.buf


def _carve(rows: int, cols: int, kind: str, uniform: _Uniform) -> tuple[list[int], list[int]]:
    """Run the backtracker on the room lattice; returns the carved moves as (from, to) room lists."""
    nbrs = _lattice_neighbours(rows, cols)
    n_rooms = rows * cols
    visited = bytearray(n_rooms)
    # unvisited[k]: how many of room k's neighbours are still unvisited (kept up to date on each visit).
    unvisited = [len(n) for n in nbrs]
    src: list[int] = []
    dst: list[int] = []
    buf = uniform.buf

    def visit(k: int) -> None:
        visited[k] = 1
        for m in nbrs[k]:
            unvisited[m] -= 1

    visit(0)
    stack = [0]
    perfect = kind == "perfect"
    while stack:
        cur = stack[-1]
        if not unvisited[cur]:
            stack.pop()  # backtrack: the new top is the current cell, not pushed again
            continue
        if not buf:
            buf = uniform.refill()
        u = buf.pop()
        if perfect:
            cand = [m for m in nbrs[cur] if not visited[m]]
        else:
            cand = nbrs[cur]
        nxt = cand[int(u * len(cand))]
        src.append(cur)
        dst.append(nxt)
        if not visited[nxt]:
            visit(nxt)
        stack.append(nxt)  # the paper kind pushes an already visited target again
    return src, dst


def _rooms_to_cells(k: np.ndarray, cols: int) -> tuple[np.ndarray, np.ndarray]:
    return 2 * (k // cols) + 1, 2 * (k % cols) + 1


_DIRS = ((-1, 0), (1, 0), (0, -1), (0, 1))


def _braid(grid: np.ndarray, rows: int, cols: int, fraction: float,
           rng: np.random.Generator) -> None:
    """Knock down one wall at a fraction of the dead ends (in place), preferring another dead end.

    Dead ends are always rooms (a knocked-down wall cell has two free neighbours). They are visited
    in random order; one an earlier knock already opened is skipped.
    """
    def degree(r: int, c: int) -> int:  # free neighbours of the room at cell (r, c)
        return int(grid[r - 1, c]) + int(grid[r + 1, c]) + int(grid[r, c - 1]) + int(grid[r, c + 1])

    ends = [k for k in range(rows * cols) if degree(2 * (k // cols) + 1, 2 * (k % cols) + 1) == 1]
    order = rng.permutation(len(ends))
    for idx in order[: int(round(fraction * len(ends)))].tolist():
        i, j = divmod(ends[idx], cols)
        r, c = 2 * i + 1, 2 * j + 1
        if degree(r, c) != 1:
            continue
        closed = [(r + dr, c + dc, r + 2 * dr, c + 2 * dc) for dr, dc in _DIRS
                  if 0 <= i + dr < rows and 0 <= j + dc < cols and not grid[r + dr, c + dc]]
        preferred = [x for x in closed if degree(x[2], x[3]) == 1] or closed
        wr, wc, _, _ = preferred[int(rng.integers(len(preferred)))]
        grid[wr, wc] = 1


def generate(height: int, width: int, kind: str = "perfect", seed: int = 0,
             braid: float = 0.0) -> Maze:
    """A height x width maze (each >= 5) of the given kind; start (1, 1), goal the default."""
    if kind not in KINDS:
        raise MazeError(f"unknown maze kind {kind!r} (choose perfect or paper)")
    if int(height) < MIN_SIZE or int(width) < MIN_SIZE:
        raise MazeError(f"mazes are at least {MIN_SIZE}x{MIN_SIZE}, not {height}x{width}")
    if not 0.0 <= braid <= 1.0:
        raise MazeError(f"--braid is a fraction of dead ends between 0 and 1, not {braid}")
    h, w = int(height), int(width)
    rows, cols = (h - 1) // 2, (w - 1) // 2  # rooms at odd coordinates up to H-2 / W-2
    rng = np.random.Generator(np.random.PCG64(seed))
    src, dst = _carve(rows, cols, kind, _Uniform(rng))

    grid = np.zeros((h, w), dtype=np.uint8)
    r0, c0 = _rooms_to_cells(np.arange(rows * cols), cols)
    grid[r0, c0] = 1
    if src:
        ra, ca = _rooms_to_cells(np.asarray(src), cols)
        rb, cb = _rooms_to_cells(np.asarray(dst), cols)
        grid[(ra + rb) // 2, (ca + cb) // 2] = 1
    if braid > 0:
        _braid(grid, rows, cols, braid, rng)
    source = f"generated:{kind}:{h}x{w}:seed={seed}" + (f":braid={braid:g}" if braid else "")
    return from_grid(grid, source=source)
