"""The maze as terminal cells, in numpy: cell codes, fitting a scale, downscaling, and packing
pixels into half blocks or braille characters. No Textual here (the widget is tui/maze_view.py).

Every maze cell gets a code (wall, pruned, free, heat level, path, agent, start, goal; a larger code
wins when cells share a character). Three ways to draw, the first that fits at 1:1 wins:

* half blocks: one cell per column, two cells per row ("▀": foreground = upper, background =
  lower); mazes much smaller than the box are zoomed by a whole factor;
* braille: 2 x 4 cells per character, a dot for every cell that is not a wall, one colour per
  character (the highest code among its cells), so corridors and walls keep their exact shape;
* past that, braille of a downscaled maze: each dot stands for an s x s block of cells, and a wall
  wins where more than half of the block is wall; otherwise (ties included, so corridors never
  vanish at a tie) the dot shows the block's highest non-wall code. Path, agents, start and goal
  always show, whatever the walls.

The ASCII mode draws one character per cell (downscaled by the same rule when needed).
"""

from typing import NamedTuple

import numpy as np
from rich.color import Color

from tmaze.core.maze import Maze
from tmaze.learning.learner import Snapshot

# Cell codes, ordered by priority: a character shared by several cells shows the largest code.
WALL = 0
PRUNED = 1
"""Cut off by dead-end pruning, no value: dimmed."""
FREE = 2
HEAT_LEVELS = 8
DIM_HEAT0 = 3
"""Pruned cells with a value: the heat scale, dimmed (dead-end pruning peels whole branches, even
the start's corridor, and those cells keep their values)."""
HEAT0 = DIM_HEAT0 + HEAT_LEVELS
PATH = HEAT0 + HEAT_LEVELS
AGENT = PATH + 1
START = AGENT + 1
GOAL = START + 1
CURSOR = GOAL + 1
"""The inspector's cell."""
BLANK = CURSOR + 1
"""Outside the maze (padding up to whole characters)."""
CODES = BLANK + 1

# Viridis-like heat scale, far from the goal (dark) to near it (bright).
HEAT_COLORS = [
    "#440154",
    "#46327e",
    "#365c8d",
    "#277f8e",
    "#1fa187",
    "#4ac16d",
    "#a0da39",
    "#fde725",
]
WALL_COLOR = "#14141c"


def dimmed(color: str, keep: float = 0.45) -> str:
    """The colour mixed toward the wall colour."""
    a, b = Color.parse(color).triplet, Color.parse(WALL_COLOR).triplet
    mixed = (round(x * keep + y * (1 - keep)) for x, y in zip(a, b, strict=True))
    return "#" + "".join(f"{v:02x}" for v in mixed)


COLORS = (
    [WALL_COLOR, "#2c2e3e", "#6b7089"]
    + [dimmed(c) for c in HEAT_COLORS]
    + HEAT_COLORS
    + ["#ff3e7f", "#ffffff", "#00e5ff", "#ff9f1c", "#ff00ff", None]
)
assert len(COLORS) == CODES and len(HEAT_COLORS) == HEAT_LEVELS

ASCII_CHARS = "#~ " + "~" * HEAT_LEVELS + "." * HEAT_LEVELS + "o@SGX "
"""One character per code in the ASCII mode (heat shows only as "has a value": '.')."""
assert len(ASCII_CHARS) == CODES

HALF_BLOCK = "\u2580"  # ▀
BRAILLE0 = 0x2800
BRAILLE_BITS = np.array([[0x01, 0x08], [0x02, 0x10], [0x04, 0x20], [0x40, 0x80]], dtype=np.uint16)
"""Unicode braille: the bit of the dot at (row 0..3, column 0..1) of a character."""


def cell_codes(
    maze: Maze,
    snapshot: Snapshot | None,
    *,
    heat: bool = True,
    path: bool = True,
    agents: bool = True,
    cursor: tuple[int, int] | None = None,
    cursor_path: np.ndarray | None = None,
) -> np.ndarray:
    """The (H, W) uint8 code of every cell for one frame; with a cursor (the inspector's cell),
    its greedy path `cursor_path` ((L, 2) cells) takes the place of the start's."""
    codes = np.where(maze.grid != 0, FREE, WALL).astype(np.uint8)
    if snapshot is not None:
        pruned = snapshot.pruned & (maze.grid != 0)
        if heat:
            codes[...] = np.maximum(codes, heat_codes(snapshot.value, maze.grid))
        hot = codes >= HEAT0
        codes[pruned & ~hot] = PRUNED
        codes[pruned & hot] -= HEAT_LEVELS  # the dimmed heat colour
        shown_path = snapshot.greedy_path if cursor is None else cursor_path
        if path and shown_path is not None and len(shown_path):
            cells = np.asarray(shown_path, dtype=np.intp).reshape(-1, 2)
            codes[cells[:, 0], cells[:, 1]] = PATH
        if agents and len(snapshot.agents):
            cells = np.asarray(snapshot.agents, dtype=np.intp).reshape(-1, 2)
            codes[cells[:, 0], cells[:, 1]] = AGENT
    codes[maze.start] = START
    codes[maze.goal] = GOAL
    if cursor is not None:
        codes[cursor] = CURSOR
    return codes


def heat_codes(value: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """HEAT0..HEAT0+7 where a cell has a value, by log(value) (linear in moves to the goal), else
    WALL.

    With learning rate 1 the value is reward * gamma^d, so log(value) spaces the levels evenly in d
    whatever gamma is; the scale stretches over the values known in this frame.
    """
    out = np.zeros(value.shape, dtype=np.uint8)
    known = (value > 0) & (grid != 0)
    if not known.any():
        return out
    logv = np.log(value[known])
    low, high = float(logv.min()), float(logv.max())
    if high - low < 1e-12:
        levels = np.full(logv.shape, HEAT_LEVELS - 1)
    else:
        levels = np.floor((logv - low) / (high - low) * (HEAT_LEVELS - 1) + 0.5)
    out[known] = HEAT0 + levels.astype(np.uint8)
    return out


class Scale(NamedTuple):
    """How the maze maps onto the box: mode "half", "braille" or "ascii"; zoom k: a cell is k x k
    pixels (half blocks only); shrink s: a dot or pixel is an s x s block of cells."""

    mode: str
    zoom: int = 1
    shrink: int = 1

    @property
    def label(self) -> str:
        """`1:1 braille`, `1:3 braille`, `zoom 2x half blocks`, ..."""
        ratio = f"zoom {self.zoom}x" if self.zoom > 1 else f"1:{self.shrink}"
        return f"{ratio} {'half blocks' if self.mode == 'half' else self.mode}"


def fit_scale(height: int, width: int, cols: int, rows: int, ascii: bool = False) -> Scale:
    """The largest scale at which an height x width maze fits cols x rows terminal cells: half
    blocks zoomed or at 1:1, else braille at 1:1, else braille (or ASCII) downscaled."""
    cols, rows = max(cols, 1), max(rows, 1)
    if ascii:
        return Scale("ascii", 1, shrink_for(height, width, cols, rows))
    zoom = min(cols // width, (2 * rows) // height)
    if zoom >= 1:
        return Scale("half", zoom, 1)
    return Scale("braille", 1, shrink_for(height, width, 2 * cols, 4 * rows))


def shrink_for(height: int, width: int, dot_cols: int, dot_rows: int) -> int:
    """The smallest s so that ceil(height / s) x ceil(width / s) dots fit."""
    return max(1, -(-width // dot_cols), -(-height // dot_rows))


def downscale(codes: np.ndarray, shrink: int) -> np.ndarray:
    """One code per shrink x shrink block: WALL where more than half of the block's cells are wall,
    else the block's largest code; path, agents, start and goal always win."""
    if shrink <= 1:
        return codes
    h, w = codes.shape
    ph, pw = -(-h // shrink), -(-w // shrink)
    padded = np.zeros((ph * shrink, pw * shrink), dtype=np.uint8)  # padding: WALL, not counted
    padded[:h, :w] = codes
    # Over strided views, not a reshaped block axis (numpy reduces those far faster), and in two
    # passes, columns then rows: 2 * shrink views rather than shrink^2 (484 of them at 1:22).
    col_top = np.zeros((ph * shrink, pw), dtype=np.uint8)
    col_walls = np.zeros((ph * shrink, pw), dtype=np.int32)
    for j in range(shrink):
        view = padded[:, j::shrink]
        np.maximum(col_top, view, out=col_top)
        col_walls += view == WALL
    top = np.zeros((ph, pw), dtype=np.uint8)
    walls = np.zeros((ph, pw), dtype=np.int32)
    for i in range(shrink):
        np.maximum(top, col_top[i::shrink], out=top)
        walls += col_walls[i::shrink]
    rows_in = np.minimum(shrink, h - shrink * np.arange(ph))
    cols_in = np.minimum(shrink, w - shrink * np.arange(pw))
    inside = np.outer(rows_in, cols_in)
    walls -= shrink * shrink - inside
    wall_wins = (2 * walls > inside) & (top < PATH)
    return np.where(wall_wins, WALL, top).astype(np.uint8)


def zoomed(codes: np.ndarray, zoom: int) -> np.ndarray:
    if zoom <= 1:
        return codes
    return np.repeat(np.repeat(codes, zoom, axis=0), zoom, axis=1)


def padded_to(codes: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """The codes padded with BLANK to a multiple of rows x cols."""
    h, w = codes.shape
    out = np.full((-(-h // rows) * rows, -(-w // cols) * cols), BLANK, dtype=np.uint8)
    out[:h, :w] = codes
    return out


def half_block_rows(pixels: np.ndarray) -> np.ndarray:
    """Per terminal cell, the pair code top * CODES + bottom (two pixel rows per terminal row)."""
    pixels = padded_to(pixels, 2, 1).astype(np.uint16)
    return pixels[0::2] * CODES + pixels[1::2]


def braille_rows(pixels: np.ndarray) -> np.ndarray:
    """Per terminal cell, colour code * 256 + the dot bits of its 2 x 4 pixels (a dot per pixel that
    is neither wall nor outside the maze; the colour is the largest code among those)."""
    pixels = padded_to(pixels, 4, 2)
    h, w = pixels.shape
    blocks = pixels.reshape(h // 4, 4, w // 2, 2).transpose(0, 2, 1, 3)  # (rows, cols, 4, 2)
    dots = (blocks != WALL) & (blocks != BLANK)
    bits = np.where(dots, BRAILLE_BITS, 0).sum(axis=(2, 3), dtype=np.uint16)
    color = np.where(dots, blocks, 0).max(axis=(2, 3)).astype(np.uint16)
    all_blank = (blocks == BLANK).all(axis=(2, 3))
    color[all_blank] = BLANK
    return color * 256 + bits


def terminal_rows(codes: np.ndarray, scale: Scale) -> np.ndarray:
    """The (rows, cols) uint16 key of every terminal cell of the frame for this scale."""
    pixels = downscale(codes, scale.shrink)
    if scale.mode == "ascii":
        return pixels.astype(np.uint16)
    if scale.mode == "half":
        return half_block_rows(zoomed(pixels, scale.zoom))
    return braille_rows(pixels)
