"""Mazes: the grid, its start and goal, reading and writing maze files.

The maze
--------
A maze is an H x W grid of cells, 0 = wall, 1 = free. A free cell is a state; the actions are up,
down, left and right, and only moves into free cells exist. Free cells on the edge are allowed:
moves off the grid are walls. Cells are (row, column), 0-based, row 0 at the top.

Start defaults to (1, 1); the goal defaults to (H-2, W-2), stepping diagonally up-left until a free
cell is found, as the paper's code does. Both can be set (`--start-cell R,C`, `--goal-cell R,C`, or
the S and G markers of the ASCII format; an option wins over a marker). Start and goal must be
distinct free cells.

Rewards and termination
-----------------------
Entering the goal gives reward 100, every other move 0. An episode ends when the agent enters the
goal, or after `max_moves` moves. The update is Q(s,a) = r + gamma * max_a' Q(s',a') (the paper's
eq. 2, learning rate 1; eq. 1 with alpha < 1), the max over the actions still available at s'.

File formats
------------
Both formats are UTF-8 text, one maze row per line; "\\r\\n" line ends are accepted; blank (or
whitespace-only) lines at the end are ignored; an empty line inside the maze is an error. All rows
must have the same number of cells. Line N of the file holds grid row N-1.

* paper: the format of the paper's code, what `numpy.savetxt(path, grid, fmt="%d", delimiter="\\t")`
  writes: cells `0` (wall) and `1` (free) separated by tabs. Spaces, commas or no separator at all
  are read too: every `0`/`1` character is one cell and separators are ignored. Start and goal are
  not stored: they take the defaults unless given.
* ascii: `#` wall, space or `.` free, `S` start, `G` or `E` goal (at most one of each). Every
  character is a cell, spaces included, so the rows must have equal length *including trailing
  spaces*. The writer therefore never ends a line in a space: a free cell at the end of a row is
  written `.`, so an editor that strips trailing whitespace cannot change the maze.

Detection: a file is read as paper when it contains a `0` or `1` and no `#`; otherwise as ascii.
`fmt="paper"|"ascii"` (the CLI's `--format`) overrides it.

The writer's default is the paper format (byte for byte what numpy.savetxt writes, a newline after
every row); `fmt="ascii"` writes the ASCII art with S and G. Bad input raises MazeError with one
line "FILE:LINE: problem".
"""

import functools
import hashlib
import numbers
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from tmaze.core import maze_text
from tmaze.core.args import choice_arg, instance_arg, int_arg, path_arg
from tmaze.core.errors import TmazeError, TmazeTypeError
from tmaze.core.limits import DEFAULT_MAX_CELLS, MAZE_FILE_BYTES_PER_CELL

Cell = tuple[int, int]


class Action(IntEnum):
    """The four moves. The code is the action's bit in an action mask; the opposite is code ^ 1."""

    UP = 0
    DOWN = 1
    LEFT = 2
    RIGHT = 3

    @property
    def offset(self) -> Cell:
        """(row, column) change of the move."""
        return _OFFSETS[self]

    def cell_step(self, width: int) -> int:
        """Change of the cell index r * width + c."""
        dr, dc = _OFFSETS[self]
        return dr * width + dc

    @property
    def opposite(self) -> "Action":
        return Action(self ^ 1)


_OFFSETS = ((-1, 0), (1, 0), (0, -1), (0, 1))

FORMATS = ("paper", "ascii")


class MazeError(TmazeError):
    """A maze file or maze option that cannot be used. The message names file, line and problem."""


@dataclass(frozen=True, eq=False)
class Maze:
    """A validated maze: `grid` (H, W) uint8, 1 = free, read-only; `start` and `goal` distinct
    free cells. Built by hand, it is checked like a loaded one: a grid that is not a 2-D array of
    0 and 1, or a start or goal outside the grid, on a wall or equal, raises MazeError (a
    ValueError) or TmazeTypeError (a TypeError), naming the argument."""

    grid: np.ndarray
    start: Cell
    goal: Cell
    source: str = "<memory>"
    """Where the maze came from: a file path, or a generator description."""

    def __post_init__(self):
        if not isinstance(self.source, str):
            raise TmazeTypeError(f"Maze: source must be a str, not {self.source!r}")
        object.__setattr__(self, "grid", _checked_grid(self.grid, self.source))
        start = free_cell("start", self.start, self.grid, self.source)
        goal = free_cell("goal", self.goal, self.grid, self.source)
        if start == goal:
            raise MazeError(
                f"{self.source}:{start[0] + 1}: start and goal are the same cell "
                f"({start[0]},{start[1]})"
            )
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "goal", goal)

    @property
    def height(self) -> int:
        return int(self.grid.shape[0])

    @property
    def width(self) -> int:
        return int(self.grid.shape[1])

    @functools.cached_property
    def free_cells(self) -> int:
        """Free cells of the grid (counted once: the grid is read-only, and a big maze's count
        is a pass over all its cells)."""
        return int(np.count_nonzero(self.grid))

    def digest(self) -> str:
        """A stable hash of the grid, start and goal (hex): what a saved policy is tied to."""
        h = hashlib.sha256()
        h.update(f"{self.height}x{self.width};{self.start};{self.goal};".encode())
        h.update(np.ascontiguousarray(self.grid, dtype=np.uint8))  # its buffer: no copy
        return h.hexdigest()[:16]


def default_goal(grid: np.ndarray) -> Cell | None:
    """(H-2, W-2), stepping diagonally up-left until free, as the paper's code does; else None."""
    r, c = grid.shape[0] - 2, grid.shape[1] - 2
    while r > 0 and c > 0:
        if grid[r, c]:
            return (r, c)
        r, c = r - 1, c - 1
    return None


def _checked_grid(grid, source: str) -> np.ndarray:
    """`grid` as a read-only C-contiguous (H, W) uint8 array of 0 and 1 (the array itself when it
    is one already); MazeError or TmazeTypeError naming the grid otherwise."""
    if not isinstance(grid, np.ndarray):
        raise TmazeTypeError(
            f"{source}: grid must be a numpy array, not {type(grid).__name__} "
            "(tmaze.from_grid takes any 0/1 array-like)"
        )
    if grid.ndim != 2 or grid.shape[0] < 1 or grid.shape[1] < 1:
        raise MazeError(f"{source}: a maze grid is a non-empty 2-D array, not shape {grid.shape}")
    if grid.dtype.kind not in "biu":
        raise TmazeTypeError(
            f"{source}: grid must hold integers 0 and 1, not {grid.dtype} "
            "(tmaze.from_grid turns any non-zero value into a free cell)"
        )
    ready = grid.dtype == np.uint8 and grid.flags.c_contiguous and not grid.flags.writeable
    if (grid.dtype.kind == "i" and int(grid.min()) < 0) or int(grid.max()) > 1:
        raise MazeError(f"{source}: grid cells must be 0 (wall) or 1 (free)")
    if ready:
        return grid
    g = np.array(grid, dtype=np.uint8, order="C")
    g.setflags(write=False)
    return g


def _integer(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def grid_cell(name: str, value, shape: tuple, source: str = "<memory>") -> Cell:
    """`value` as a (row, col) pair of ints inside a grid of `shape`: TmazeTypeError for anything
    but a pair of integers (a float is not rounded), MazeError for a cell outside the grid."""
    try:
        r, c = value
    except (TypeError, ValueError):
        raise TmazeTypeError(
            f"{source}: {name} must be a (row, col) pair of integers, not {value!r}"
        ) from None
    if not (_integer(r) and _integer(c)):
        raise TmazeTypeError(
            f"{source}: {name} must be a (row, col) pair of integers, not {value!r}"
        )
    r, c = int(r), int(c)
    if not (0 <= r < shape[0] and 0 <= c < shape[1]):
        raise MazeError(f"{source}: {name} ({r},{c}) is outside the {shape[0]}x{shape[1]} grid")
    return (r, c)


def free_cell(name: str, value, grid: np.ndarray, source: str = "<memory>") -> Cell:
    """`value` as a free cell of `grid` (see grid_cell); MazeError for a wall."""
    r, c = grid_cell(name, value, grid.shape, source)
    if not grid[r, c]:
        raise MazeError(f"{source}:{r + 1}: {name} ({r},{c}) is on a wall")
    return (r, c)


def from_grid(
    grid, start: Cell | None = None, goal: Cell | None = None, source: str = "<memory>"
) -> Maze:
    """Validate a grid (any array-like; non-zero = free) and resolve the default start and goal
    into a Maze. A start or goal must be a pair of integers (TmazeTypeError otherwise)."""
    try:
        g = np.ascontiguousarray(np.asarray(grid) != 0, dtype=np.uint8)
    except (TypeError, ValueError):
        raise TmazeTypeError(f"{source}: grid must be a 2-D array of 0 and 1") from None
    if g.ndim != 2 or g.shape[0] < 1 or g.shape[1] < 1:
        raise MazeError(f"{source}: a maze is a non-empty 2-D grid")
    return _maze_of_own_grid(g, start, goal, source)


def _maze_of_own_grid(g: np.ndarray, start: Cell | None, goal: Cell | None, source: str) -> Maze:
    """from_grid's Maze of `g`, a new C-contiguous (H, W) uint8 array of 0 and 1 that no caller
    holds (it is made read-only and kept, not copied)."""
    if not g.any():
        raise MazeError(f"{source}:1: the maze has no free cell")
    start = (1, 1) if start is None else start
    if goal is None:
        goal = default_goal(g)
        if goal is None:
            raise MazeError(
                f"{source}:{max(g.shape[0] - 1, 1)}: no free cell on the diagonal up-left "
                "of (H-2, W-2) for the default goal; give --goal-cell R,C"
            )
    g.setflags(write=False)
    return Maze(grid=g, start=start, goal=goal, source=source)


# ------------------------------------------------------------------------------------------------
# Reading


def _unknown_char(data: bytes, pos: int, allowed: str, source: str, fmt: str) -> MazeError:
    """The error for the byte at `pos`: names line, column (in characters) and the character."""
    line_start = data.rfind(b"\n", 0, pos) + 1
    line_end = data.find(b"\n", pos)
    line = data[line_start : len(data) if line_end < 0 else line_end].decode("utf-8")
    col = len(data[line_start:pos].decode("utf-8"))  # characters before it
    ch = line[col]
    return MazeError(
        f"{source}:{maze_text.line_of(data, pos)}: unknown character {ch!r} in column {col + 1} "
        f"({fmt} format allows {allowed})"
    )


def _markers(cells: bytes, width: int, source: str) -> dict[str, Cell]:
    """The S and goal (G or E) markers of an ascii maze; a second one of a kind is an error."""
    markers: dict[str, Cell] = {}
    for name, chars in (("S", b"S"), ("G", b"GE")):
        hits = []
        for ch in chars:
            first = cells.find(bytes([ch]))
            if first >= 0:
                hits.append(first)
                second = cells.find(bytes([ch]), first + 1)
                if second >= 0:
                    hits.append(second)
        hits = [divmod(pos, width + 1) for pos in sorted(hits)[:2]]
        if len(hits) > 1:
            (r0, c0), (r1, c1) = hits
            what = "S" if name == "S" else "goal (G or E)"
            raise MazeError(
                f"{source}:{r1 + 1}: a second {what} marker in column {c1 + 1} "
                f"(the first is on line {r0 + 1}, column {c0 + 1})"
            )
        if hits:
            markers[name] = hits[0]
    return markers


def _check_cells(n_rows: int, width: int, max_cells: int, source: str) -> None:
    if n_rows * width > max_cells:
        raise MazeError(
            f"{source}:{max_cells // width + 1}: the maze has {n_rows}x{width} = "
            f"{n_rows * width} cells, more than --max-cells {max_cells}"
        )


def detect_format(data: bytes) -> str:
    """'paper' when the text has a 0 or 1 and no '#', else 'ascii' (see the module docstring)."""
    if b"#" not in data and (b"0" in data or b"1" in data):
        return "paper"
    return "ascii"


def loads(
    text: str | bytes,
    fmt: str | None = None,
    start: Cell | None = None,
    goal: Cell | None = None,
    max_cells: int = DEFAULT_MAX_CELLS,
    source: str = "<string>",
) -> Maze:
    """Parse a maze from text (str or bytes); `fmt` None or 'auto' detects (see the module doc)."""
    if not isinstance(text, (str, bytes, bytearray, memoryview)):
        raise TmazeTypeError(f"loads_maze: text must be str or bytes, not {type(text).__name__}")
    if fmt is not None and not isinstance(fmt, str):
        raise TmazeTypeError(f"loads_maze: fmt must be a str, not {type(fmt).__name__}")
    int_arg("loads_maze", "max_cells", max_cells, 1)
    data = text.encode("utf-8") if isinstance(text, str) else bytes(text)
    if fmt in (None, "auto"):
        fmt = None
    elif fmt not in FORMATS:
        raise MazeError(f"unknown maze format {fmt!r} (choose auto, paper or ascii)")
    if data.startswith(b"\xef\xbb\xbf"):  # a UTF-8 byte-order mark, as some editors write
        data = data[3:]
    if not data or data.isspace():  # (no stripped copy of a big file)
        raise MazeError(f"{source}:1: empty file: no maze rows")
    grid = maze_text.savetxt_grid(data) if fmt in (None, "paper") else None
    if grid is not None:
        _check_cells(*grid.shape, max_cells, source)
        return _maze_of_own_grid(grid, start, goal, source)
    try:
        if not data.isascii():  # (decoding to check makes a copy: only when it can fail)
            data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise MazeError(
            f"{source}:{maze_text.line_of(data, e.start)}: not UTF-8 text "
            f"(byte 0x{data[e.start]:02x}); is this a maze file?"
        ) from None
    nul = data.find(b"\x00")
    if nul >= 0:
        raise MazeError(
            f"{source}:{maze_text.line_of(data, nul)}: binary data (NUL byte); is this a maze file?"
        )
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n")
    if data.endswith(b"\r"):
        data = data[:-1]
    fmt = fmt or detect_format(data)

    paper = fmt == "paper"
    cells = data.translate(None, b"\t ,") if paper else data
    if cells.translate(None, b"01\n" if paper else maze_text.ASCII_BYTES):  # a byte not allowed
        ok = (maze_text.PAPER_OK if paper else maze_text.ASCII_OK)[
            np.frombuffer(data, dtype=np.uint8)
        ]
        allowed = "0, 1, tab, space, comma" if fmt == "paper" else "'#', ' ', '.', 'S', 'G', 'E'"
        raise _unknown_char(data, int(np.argmin(ok)), allowed, source, fmt)

    shape = maze_text.uniform_rows(cells, fmt)
    if shape is not None:
        n_rows, width = shape
    else:
        counts, n_rows = maze_text.row_lengths(cells, fmt)
        inner_blank = np.flatnonzero(counts[:n_rows] == 0)
        if inner_blank.size:
            raise MazeError(f"{source}:{inner_blank[0] + 1}: empty line inside the maze")
        counts = counts[:n_rows]
        width = int(counts[0])
        ragged = np.flatnonzero(counts != width)
        if ragged.size:
            i = int(ragged[0])
            hint = " (ASCII rows count trailing spaces too)" if fmt == "ascii" else ""
            raise MazeError(
                f"{source}:{i + 1}: ragged rows: line {i + 1} has {counts[i]} cells, "
                f"line 1 has {width}{hint}"
            )
    _check_cells(n_rows, width, max_cells, source)
    view = maze_text.cell_view(cells, n_rows, width)
    if paper:
        grid, markers = view - np.uint8(ord("0")), {}
    else:
        grid, markers = maze_text.ASCII_FREE_T[view].view(np.uint8), _markers(cells, width, source)
    start = markers.get("S") if start is None else start
    goal = markers.get("G") if goal is None else goal
    return _maze_of_own_grid(grid, start, goal, source)


def load(
    path,
    fmt: str | None = None,
    start: Cell | None = None,
    goal: Cell | None = None,
    max_cells: int = DEFAULT_MAX_CELLS,
) -> Maze:
    """Read a maze file (see the module docstring); MazeError on any problem, naming file and line.

    Only a regular file is read (a FIFO, device or folder is refused at once; tmaze.core.io),
    and only when its size can hold at most `max_cells` cells (tmaze.core.limits)."""
    from tmaze.core.io import TooBig, read_regular

    source = path_arg("load_maze", "path", path)
    if fmt is not None and not isinstance(fmt, str):
        raise TmazeTypeError(f"load_maze: fmt must be a str, not {type(fmt).__name__}")
    int_arg("load_maze", "max_cells", max_cells, 1)
    # A file certainly too large for max_cells cells is refused before it is read.
    limit = MAZE_FILE_BYTES_PER_CELL * max_cells + (1 << 20)
    try:
        data = read_regular(source, limit, what="maze file")
    except TooBig as e:
        raise MazeError(
            f"{source}:1: file of {e.size} bytes holds more than --max-cells {max_cells} cells"
        ) from None
    except MazeError:
        raise
    except TmazeError as e:
        raise MazeError(str(e)) from None
    return loads(data, fmt=fmt, start=start, goal=goal, max_cells=max_cells, source=source)


def check_size(height: int, width: int, max_cells: int = DEFAULT_MAX_CELLS) -> None:
    """Refuse (MazeError) a maze of more than `max_cells` cells before anything is allocated: the
    one bound for loading (`--max-cells`) and for generating (`generate`, bench and batch sizes)."""
    if height * width > max_cells:
        raise MazeError(
            f"a {height}x{width} maze has {height * width} cells, more than --max-cells {max_cells}"
        )


# ------------------------------------------------------------------------------------------------
# Writing


def dumps(maze: Maze, fmt: str = "paper") -> str:
    """The maze as text: 'paper' (exactly numpy.savetxt(fmt='%d', delimiter='\\t')) or 'ascii'."""
    return _text_bytes(maze, fmt).decode("ascii")


def _text_bytes(maze: Maze, fmt: str) -> bytes:
    """dumps as ASCII bytes (what save writes: no decode and encode of a 32 MB text)."""
    instance_arg("save_maze", "maze", maze, Maze, "a tmaze.Maze")
    choice_arg("save_maze", "fmt", fmt, FORMATS)
    g = np.asarray(maze.grid, dtype=np.uint8)
    h, w = g.shape
    if fmt == "paper":
        out = np.full((h, 2 * w), maze_text.TAB, dtype=np.uint8)
        out[:, 0::2] = g + ord("0")
        out[:, -1] = maze_text.NL
    elif fmt == "ascii":
        out = np.full((h, w + 1), maze_text.NL, dtype=np.uint8)
        cells = np.where(g != 0, maze_text.SPACE, ord("#")).astype(np.uint8)
        cells[:, -1][g[:, -1] != 0] = ord(".")  # no trailing spaces (see the module docstring)
        cells[maze.start] = ord("S")
        cells[maze.goal] = ord("G")
        out[:, :w] = cells
    else:
        raise MazeError(f"unknown maze format {fmt!r} (choose paper or ascii)")
    return out.tobytes()


def save(maze: Maze, path, fmt: str = "paper") -> None:
    """Write the maze to `path` atomically (a temporary file beside it, then os.replace)."""
    from tmaze.core.io import atomic_write

    atomic_write(path_arg("save_maze", "path", path), _text_bytes(maze, fmt))
