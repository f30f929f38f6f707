"""The maze widget, drawn with Textual's line API from numpy arrays (a Maze and a learner Snapshot).

tui/raster.py turns a frame into one integer key per terminal cell (half-block pair, braille dots
and colour, or ASCII code); this widget turns runs of equal keys into Segments. Styles are cached
per key and strips per row content, so a frame where only the agents moved re-renders little.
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
from tui.raster import (
    ASCII_CHARS,
    BLANK,
    BRAILLE0,
    CODES,
    COLORS,
    HALF_BLOCK,
    WALL_COLOR,
    Scale,
    cell_codes,
    fit_scale,
    terminal_rows,
)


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

    def __init__(
        self,
        maze: Maze,
        *,
        ascii: bool = False,
        name: str | None = None,
        id: str | None = None,
        classes: str | None = None,
    ) -> None:
        super().__init__(name=name, id=id, classes=classes)
        self.ascii = ascii
        self.show_heat = True
        self.show_path = True
        self.show_agents = True
        self.maze = maze
        self.snapshot: Snapshot | None = None
        self.scale = Scale("ascii" if ascii else "half")
        self._rows: np.ndarray = np.zeros((0, 0), dtype=np.uint16)
        """Per terminal cell of the frame, its key (see tui.raster.terminal_rows)."""
        self._size = Size(0, 0)
        self._strips: dict[bytes, Strip] = {}
        self._styles: dict[tuple[str, int], Style] = {}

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
        return self.scale.label

    def needed_size(self, cols: int, rows: int) -> Size:
        """The content size the maze needs at the scale it would get in cols x rows."""
        scale = fit_scale(self.maze.height, self.maze.width, cols, rows, ascii=self.ascii)
        h, w = -(-self.maze.height // scale.shrink), -(-self.maze.width // scale.shrink)
        if scale.mode == "half":
            return Size(w * scale.zoom, -(-h * scale.zoom // 2))
        if scale.mode == "braille":
            return Size(-(-w // 2), -(-h // 4))
        return Size(w, h)

    # -- layout ------------------------------------------------------------------------------------
    def on_resize(self) -> None:
        self._rebuild()

    def _rebuild(self, refresh: bool = True) -> None:
        """Recompute the frame's terminal cells (numpy only); rows already drawn are cached."""
        size = self.content_size
        if size != self._size:
            self._size = size
            self._strips.clear()
        cols, rows = size.width, size.height
        h, w = self.maze.height, self.maze.width
        self.scale = fit_scale(h, w, cols, rows, ascii=self.ascii)
        # The size and the scale first: a narrow box truncates the end of its title.
        self.border_title = f"{h}x{w} · {self.scale.label}"
        if cols <= 0 or rows <= 0:
            self._rows = np.zeros((0, 0), dtype=np.uint16)
            return
        codes = cell_codes(
            self.maze,
            self.snapshot,
            heat=self.show_heat,
            path=self.show_path,
            agents=self.show_agents,
        )
        self._rows = terminal_rows(codes, self.scale)
        if len(self._strips) > 4 * max(rows, 1) + 64:
            self._strips.clear()
        if refresh:
            self.refresh()

    # -- drawing -----------------------------------------------------------------------------------
    def _style(self, key: int) -> Style | None:
        mode = self.scale.mode
        style = self._styles.get((mode, key))
        if style is None and (mode, key) not in self._styles:
            if mode == "ascii":
                style = None if key == BLANK else ascii_style(COLORS[key] or WALL_COLOR)
            elif mode == "half":
                top, bottom = COLORS[key // CODES], COLORS[key % CODES]
                style = None if top is None and bottom is None else Style(color=top, bgcolor=bottom)
            else:
                color = key >> 8
                style = None if color == BLANK else Style(color=COLORS[color], bgcolor=WALL_COLOR)
            self._styles[mode, key] = style
        return style

    def _text(self, key: int, n: int) -> str:
        mode = self.scale.mode
        if mode == "ascii":
            return ASCII_CHARS[key] * n
        if mode == "half":
            return (" " if key // CODES == key % CODES else HALF_BLOCK) * n
        bits = key & 0xFF
        return (chr(BRAILLE0 + bits) if bits else " ") * n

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
        key = self.scale.mode.encode() + row.tobytes()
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
            key = int(row[start])
            segments.append(Segment(self._text(key, end - start), self._style(key)))
        strip = Strip(segments, left + len(row))
        return strip.adjust_cell_length(width)


def ascii_style(background: str) -> Style:
    """Black or white text, whichever reads on the background."""
    color = Color.parse(background)
    r, g, b = color.triplet
    light = 0.299 * r + 0.587 * g + 0.114 * b > 140
    return Style(color="#000000" if light else "#ffffff", bgcolor=color)
