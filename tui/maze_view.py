"""The maze, drawn with Textual's line API from numpy arrays (a Maze and a learner Snapshot).

Every maze cell gets a code (wall, pruned, free, heat level, path, agent, start, goal; a larger code
wins when cells are merged), the codes become a pixel grid fitted to the widget (whole-number zoom,
or max-pooled blocks when the maze is larger than the window), and each terminal row shows two pixel
rows with the half block "▀" (foreground = upper pixel, background = lower). Runs of equal pixel
pairs become one Segment, styles are cached per pair and strips are cached per row content, so a
frame where only the agents moved re-renders little. The ASCII mode draws one character per pixel,
one pixel row per terminal row, so a plain `tmux capture-pane` can read the screen.
"""

import numpy as np
from rich.color import Color
from rich.segment import Segment
from rich.style import Style
from textual.geometry import Size
from textual.strip import Strip
from textual.widget import Widget

from tmaze.learn import Snapshot
from tmaze.maze import Maze

# Cell codes, ordered by priority: a downscaled pixel shows the largest code of its block.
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
BLANK = GOAL + 1
"""Outside the maze (the lower half of the last terminal row when the pixel rows are odd)."""
CODES = BLANK + 1

# Viridis-like heat scale, far from the goal (dark) to near it (bright).
HEAT_COLORS = ["#440154", "#46327e", "#365c8d", "#277f8e",
               "#1fa187", "#4ac16d", "#a0da39", "#fde725"]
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
    + ["#ff3e7f", "#ffffff", "#00e5ff", "#ff9f1c", None]
)
assert len(COLORS) == CODES and len(HEAT_COLORS) == HEAT_LEVELS

ASCII_CHARS = "#~ " + "~" * HEAT_LEVELS + "." * HEAT_LEVELS + "o@SG "
"""One character per code in the ASCII mode (heat shows only as "has a value": '.')."""
assert len(ASCII_CHARS) == CODES

HALF_BLOCK = "\u2580"  # ▀


def cell_codes(maze: Maze, snapshot: Snapshot | None, *, heat: bool = True, path: bool = True,
               agents: bool = True) -> np.ndarray:
    """The (H, W) uint8 code of every cell for one frame."""
    codes = np.where(maze.grid != 0, FREE, WALL).astype(np.uint8)
    if snapshot is not None:
        pruned = snapshot.pruned & (maze.grid != 0)
        if heat:
            codes[...] = np.maximum(codes, heat_codes(snapshot.value, maze.grid))
        hot = codes >= HEAT0
        codes[pruned & ~hot] = PRUNED
        codes[pruned & hot] -= HEAT_LEVELS  # the dimmed heat colour
        if path and len(snapshot.greedy_path):
            cells = np.asarray(snapshot.greedy_path, dtype=np.intp).reshape(-1, 2)
            codes[cells[:, 0], cells[:, 1]] = PATH
        if agents and len(snapshot.agents):
            cells = np.asarray(snapshot.agents, dtype=np.intp).reshape(-1, 2)
            codes[cells[:, 0], cells[:, 1]] = AGENT
    codes[maze.start] = START
    codes[maze.goal] = GOAL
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


def fit_scale(height: int, width: int, cols: int, rows: int,
              half_blocks: bool = True) -> tuple[int, int]:
    """(zoom, shrink) so an height x width maze fits cols x rows terminal cells; one of them is 1.

    zoom k: each cell is k x k pixels; shrink s: each pixel is an s x s block of cells.
    A half-block row holds two pixel rows; the ASCII mode never zooms (one character per cell).
    """
    pixel_rows = rows * 2 if half_blocks else rows
    cols, pixel_rows = max(cols, 1), max(pixel_rows, 1)
    zoom = min(cols // width, pixel_rows // height)
    if zoom >= 1:
        return (zoom if half_blocks else 1), 1
    shrink = max(-(-width // cols), -(-height // pixel_rows))
    return 1, shrink


def scale_pixels(codes: np.ndarray, zoom: int, shrink: int) -> np.ndarray:
    """Zoom by repeating cells, or shrink by max-pooling shrink x shrink blocks (walls pad)."""
    if shrink > 1:
        h, w = codes.shape
        ph, pw = -(-h // shrink), -(-w // shrink)
        padded = np.zeros((ph * shrink, pw * shrink), dtype=codes.dtype)
        padded[:h, :w] = codes
        return padded.reshape(ph, shrink, pw, shrink).max(axis=(1, 3))
    if zoom > 1:
        return np.repeat(np.repeat(codes, zoom, axis=0), zoom, axis=1)
    return codes


def scale_label(zoom: int, shrink: int) -> str:
    if shrink > 1:
        return f"scaled down 1:{shrink} (each dot is {shrink}x{shrink} cells)"
    return f"zoom {zoom}x" if zoom > 1 else "1:1"


class MazeView(Widget):
    """The maze with its live layers. Feed it with `set_maze` and `update_snapshot`."""

    DEFAULT_CSS = """
    MazeView {
        width: 1fr;
        height: 1fr;
        border: round $primary-darken-2;
        border-title-align: left;
    }
    """

    def __init__(self, maze: Maze, *, ascii: bool = False, name: str | None = None,
                 id: str | None = None, classes: str | None = None) -> None:
        super().__init__(name=name, id=id, classes=classes)
        self.ascii = ascii
        self.show_heat = True
        self.show_path = True
        self.show_agents = True
        self.maze = maze
        self.snapshot: Snapshot | None = None
        self.zoom, self.shrink = 1, 1
        self._rows: np.ndarray = np.zeros((0, 0), dtype=np.uint16)
        """Per terminal row, the pixel pair codes (top * CODES + bottom), or ASCII pixel codes."""
        self._size = Size(0, 0)
        self._strips: dict[bytes, Strip] = {}
        self._styles: dict[int, Style] = {}

    # -- feeding -----------------------------------------------------------------------------------
    def set_maze(self, maze: Maze) -> None:
        self.maze = maze
        self.snapshot = None
        self._rebuild()

    def update_snapshot(self, snapshot: Snapshot | None) -> None:
        self.snapshot = snapshot
        self._rebuild()

    def toggle(self, layer: str) -> bool:
        """Flip a layer ("heat", "path" or "agents"); returns its new state."""
        attribute = f"show_{layer}"
        setattr(self, attribute, not getattr(self, attribute))
        self._rebuild()
        return getattr(self, attribute)

    @property
    def scale_text(self) -> str:
        return scale_label(self.zoom, self.shrink)

    # -- layout ------------------------------------------------------------------------------------
    def on_resize(self) -> None:
        self._rebuild()

    def _rebuild(self, refresh: bool = True) -> None:
        """Recompute the frame's pixel rows (numpy only); rows already drawn come from the cache."""
        size = self.content_size
        if size != self._size:
            self._size = size
            self._strips.clear()
        cols, rows = size.width, size.height
        if cols <= 0 or rows <= 0:
            self._rows = np.zeros((0, 0), dtype=np.uint16)
            return
        self.zoom, self.shrink = fit_scale(self.maze.height, self.maze.width, cols, rows,
                                           half_blocks=not self.ascii)
        codes = cell_codes(self.maze, self.snapshot, heat=self.show_heat, path=self.show_path,
                           agents=self.show_agents)
        pixels = scale_pixels(codes, self.zoom, self.shrink).astype(np.uint16)
        if self.ascii:
            self._rows = pixels
        else:
            if pixels.shape[0] % 2:
                pixels = np.vstack([pixels, np.full((1, pixels.shape[1]), BLANK, np.uint16)])
            self._rows = pixels[0::2] * CODES + pixels[1::2]
        if len(self._strips) > 4 * max(rows, 1) + 64:
            self._strips.clear()
        mode = "ascii" if self.ascii else "half blocks"
        self.border_title = f"{self.maze.height}x{self.maze.width} · {self.scale_text} · {mode}"
        if refresh:
            self.refresh()

    # -- drawing -----------------------------------------------------------------------------------
    def _style(self, pair: int) -> Style:
        style = self._styles.get(pair)
        if style is None:
            if self.ascii:
                background = Color.parse(COLORS[pair] or WALL_COLOR)
                r, g, b = background.triplet
                light = 0.299 * r + 0.587 * g + 0.114 * b > 140
                style = Style(color="#000000" if light else "#ffffff", bgcolor=background)
            else:
                top, bottom = COLORS[pair // CODES], COLORS[pair % CODES]
                style = Style(color=top, bgcolor=bottom)
            self._styles[pair] = style
        return style

    def render_line(self, y: int) -> Strip:
        if self.content_size != self._size:
            # The content size can change with no Resize event (e.g. when the border style
            # arrives after the first layout).
            self._rebuild(refresh=False)
        width = self._size.width
        y -= max((self._size.height - len(self._rows)) // 2, 0)  # centred vertically
        if not 0 <= y < len(self._rows):
            return Strip.blank(width)
        row = self._rows[y]
        key = row.tobytes()
        strip = self._strips.get(key)
        if strip is None:
            strip = self._render_row(row, width)
            self._strips[key] = strip
        return strip

    def _render_row(self, row: np.ndarray, width: int) -> Strip:
        left = max((width - len(row)) // 2, 0)
        segments = [Segment(" " * left)] if left else []
        cuts = np.flatnonzero(np.diff(row)) + 1
        starts = [0, *cuts.tolist()]
        ends = [*cuts.tolist(), len(row)]
        for start, end in zip(starts, ends, strict=True):
            code = int(row[start])
            n = end - start
            if self.ascii:
                text = ASCII_CHARS[code] * n
            elif code // CODES == code % CODES:
                text = " " * n  # both halves alike: background only
            else:
                text = HALF_BLOCK * n
            segments.append(Segment(text, self._style(code) if not self._blank(code) else None))
        strip = Strip(segments, left + len(row))
        return strip.adjust_cell_length(width)

    def _blank(self, code: int) -> bool:
        if self.ascii:
            return code == BLANK
        return code == BLANK * CODES + BLANK
