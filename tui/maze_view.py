"""The maze widget, drawn with Textual's line API from numpy arrays (a Maze and a learner Snapshot).

tui/raster.py turns a frame into one integer key per terminal cell (half-block pair, braille dots
and colour, or ASCII code); this widget turns runs of equal keys (of equal colour, in braille) into
Segments. Styles are cached per key and strips per row content, so a frame where only the agents
moved re-renders little. The keys of a frame are numpy work: `frame_rows` lets the learner's
worker thread compute them, so the UI thread only builds the strips of the rows that changed.
"""

from dataclasses import dataclass

import numpy as np
from rich.color import Color
from rich.segment import Segment
from rich.style import Style
from rich.text import Text
from textual import events
from textual.geometry import Size
from textual.message import Message
from textual.strip import Strip
from textual.widget import Widget

from tmaze.core.maze import Maze
from tmaze.learning.learner import Snapshot
from tui.raster import (
    AGENT,
    ASCII_CHARS,
    BLANK,
    BRAILLE0,
    CODES,
    COLORS,
    GOAL,
    HALF_BLOCK,
    HEAT0,
    HEAT_COLORS,
    PATH,
    PRUNED,
    START,
    WALL,
    WALL_COLOR,
    Scale,
    cell_codes,
    fit_scale,
    terminal_rows,
)

NO_STYLE = Style()
BOLD = Style(bold=True)


@dataclass(frozen=True)
class FrameRows:
    """A frame's terminal keys, computed for a maze, scale and set of layers (see `frame_rows`)."""

    maze: Maze
    layers: tuple
    """(scale, heat, path, agents) they were computed for."""
    rows: np.ndarray


class MazeView(Widget):
    class CellClicked(Message):
        """A click on the maze: the cell under it (on a scaled-down maze, the block's first)."""

        def __init__(self, cell: tuple[int, int]) -> None:
            super().__init__()
            self.cell = cell

    """The maze with its live layers. Feed it with `set_maze` and `update_snapshot`."""

    DEFAULT_CSS = """
    MazeView {
        width: 1fr;
        height: 1fr;
        border: round $primary-darken-2;
        border-title-align: left;
        border-subtitle-align: left;
    }
    """

    def __init__(
        self,
        maze: Maze,
        *,
        ascii: bool = False,
        colours: str = "full",
        name: str | None = None,
        id: str | None = None,
        classes: str | None = None,
    ) -> None:
        """ascii: one glyph per cell; colours: "full", "16" or "mono" (tui/terminal.py): all but
        "full" draw glyphs, and "mono" draws them with no colour."""
        super().__init__(name=name, id=id, classes=classes)
        self.colours = colours
        self.ascii = ascii or colours != "full"
        self.show_heat = True
        self.show_path = True
        self.show_agents = True
        self.maze = maze
        self.snapshot: Snapshot | None = None
        self.scale = Scale("ascii" if self.ascii else "half")
        self._rows: np.ndarray = np.zeros((0, 0), dtype=np.uint16)
        """Per terminal cell of the frame, its key (see tui.raster.terminal_rows)."""
        self._content_size = Size(0, 0)
        self._strips: dict[bytes, Strip] = {}
        self._styles: dict[tuple[str, int], Style] = {}
        self._blank: FrameRows | None = None
        """The last frame without a snapshot (a restart shows it again)."""
        self.busy: str | None = None
        """What is being made (shown in the border instead of the legend), or None."""
        self.subtitle = Text()
        """The bottom border's text: the legend, or what is being made."""
        self._legend_key: tuple | None = None
        self.title_prefix = ""
        """Said first in the box's title (compare mode: the variant)."""
        self.inspection = None
        """The inspector's CellInfo (tui/inspector.py): its cell and greedy path are drawn."""

    # -- feeding -----------------------------------------------------------------------------------
    def set_maze(self, maze: Maze, rows: FrameRows | None = None) -> None:
        """rows: frame_rows(None, maze), if computed."""
        self.maze = maze
        self.snapshot = None
        self._rebuild(frame=rows)

    def update_snapshot(
        self, snapshot: Snapshot | None, rows: FrameRows | None = None, inspection=None
    ) -> None:
        """rows: this snapshot's frame_rows, if computed (used when the view has not changed its
        maze, scale or layers since); inspection: the inspector's CellInfo or None."""
        self.snapshot = snapshot
        self.inspection = inspection
        self._rebuild(frame=rows)

    def set_inspection(self, inspection) -> None:
        """Draw the inspector's cell and its greedy path (None: the start's path again)."""
        self.inspection = inspection
        self._rebuild()

    # -- the cursor ----------------------------------------------------------------------------
    def cell_at(self, x: int, y: int) -> tuple[int, int] | None:
        """The maze cell under content offset (x, y) (an open one where a character holds
        several), or None outside the maze."""
        scale = self.scale
        size = self._content_size
        top = max((size.height - len(self._rows)) // 2, 0)
        width = self._rows.shape[1] if self._rows.ndim == 2 else 0
        left = max((size.width - width) // 2, 0)
        x, y = x - left, y - top
        if not (0 <= y < len(self._rows) and 0 <= x < width):
            return None
        s, z = scale.shrink, scale.zoom
        if scale.mode == "ascii":
            candidates = [(y * s, x * s)]
        elif scale.mode == "half":
            candidates = [((2 * y) // z, x // z), ((2 * y + 1) // z, x // z)]
        else:
            candidates = [((4 * y + i) * s, (2 * x + j) * s) for i in range(4) for j in range(2)]
        inside = [
            (r, c) for r, c in candidates if 0 <= r < self.maze.height and 0 <= c < self.maze.width
        ]
        if not inside:
            return None
        return next((cell for cell in inside if self.maze.grid[cell] != 0), inside[0])

    def on_click(self, event: events.Click) -> None:
        offset = event.get_content_offset(self)
        if offset is None:
            return
        cell = self.cell_at(offset.x, offset.y)
        if cell is not None:
            self.post_message(self.CellClicked(cell))

    def _layers(self, maze: Maze, inspection=None) -> tuple:
        size = self._content_size
        scale = fit_scale(maze.height, maze.width, size.width, size.height, ascii=self.ascii)
        return (scale, self.show_heat, self.show_path, self.show_agents, inspection)

    def frame_rows(
        self, snapshot: Snapshot | None, maze: Maze | None = None, inspection=None
    ) -> FrameRows:
        """The terminal keys of a frame showing `snapshot` on `maze` (default: the view's), at
        the scale it gets in the box, with the current layers and the inspector's cell and path
        (a CellInfo, or None). Numpy only, and safe from any thread (it reads a few attributes,
        writes none)."""
        maze = self.maze if maze is None else maze
        layers = self._layers(maze, inspection)
        scale, heat, path, agents, _ = layers
        cursor = None if inspection is None else inspection.cell
        codes = cell_codes(
            maze,
            snapshot,
            heat=heat,
            path=path,
            agents=agents,
            cursor=cursor,
            cursor_path=None if inspection is None else inspection.path,
        )
        rows = terminal_rows(codes, scale)
        # The rows' strips too, into the cache render_line reads (Python objects, costly for a
        # big maze: the UI thread then only looks them up).
        width = self._content_size.width
        for row in rows:
            self._strip(row, width, scale.mode)
        return FrameRows(maze, layers, rows)

    def _fits(self, frame: FrameRows | None) -> bool:
        return (
            frame is not None
            and frame.maze is self.maze
            and frame.layers == self._layers(self.maze, self.inspection)
        )

    def toggle(self, layer: str) -> bool:
        """Flip a layer ("heat", "path" or "agents"); returns its new state."""
        attribute = f"show_{layer}"
        setattr(self, attribute, not getattr(self, attribute))
        self._rebuild()
        return getattr(self, attribute)

    def set_busy(self, doing: str | None) -> None:
        """Say in the border what is being made (None: the legend again)."""
        self.busy = doing
        self._show_legend()

    def legend(self, width: int) -> Text:
        """The key to what is drawn, with the layers shown, in at most `width` cells if one of
        its forms fits (longest first): the value scale far to near, path, agents, pruned, start
        and goal, as colour swatches or as the glyphs of the glyph drawing."""
        forms = [self._legend_form(short) for short in range(4)]
        return next((form for form in forms if form.cell_len <= width), forms[-1])

    def _legend_form(self, short: int) -> Text:
        glyphs = self.scale.mode == "ascii"
        heat_swatches = (8, 8, 4, 2)[short]
        names = {  # per layer, its name in each form (the glyph forms keep start and goal)
            PATH: ("path", "path", "path", "path"),
            AGENT: ("agents", "agents", "agent", "agt"),
            PRUNED: ("pruned", "pruned", "pruned", "prn"),
            START: ("start", "start", "start", "start" if glyphs else "S"),
            GOAL: ("goal", "goal", "goal", "goal" if glyphs else "G"),
        }
        gap = "  " if short == 0 else " "
        sep = " " if short == 0 else ""
        text = Text()
        items = []
        if glyphs and short < 2:
            items.append(("#", self._style(WALL, "ascii"), "wall"))
        if self.show_heat:
            if glyphs:
                items.append(
                    (".", self._style(HEAT0, "ascii"), ("valued", "valued", "val", "val")[short])
                )
            else:
                text.append("far" + sep, NO_STYLE)
                step = len(HEAT_COLORS) // heat_swatches
                for color in HEAT_COLORS[step - 1 :: step]:
                    text.append("█", Style(color=color))
                text.append(sep + "near", NO_STYLE)
        shown = {PATH: self.show_path, AGENT: self.show_agents}
        for code, name in names.items():
            if shown.get(code, True):
                if glyphs:
                    items.append((ASCII_CHARS[code], self._style(code, "ascii"), name[short]))
                else:
                    items.append(("█", Style(color=COLORS[code]), name[short]))
        for glyph, style, name in items:
            if text:
                text.append(gap, NO_STYLE)
            text.append(glyph, style)
            text.append(sep + name, NO_STYLE)
        return text

    def _show_legend(self) -> None:
        """The bottom border's text, set anew only when what it says changed (not every frame:
        setting a border text refreshes the box)."""
        key = (self.size.width, self.show_heat, self.show_path, self.show_agents)
        key += (self.scale.mode, self.busy)
        if key == self._legend_key:
            return
        self._legend_key = key
        if self.busy:
            self.subtitle = Text(f"⧗ {self.busy}", NO_STYLE)
        else:
            self.subtitle = self.legend(max(self.size.width - 6, 0))
        self.border_subtitle = self.subtitle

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

    def _rebuild(self, refresh: bool = True, frame: FrameRows | None = None) -> None:
        """Recompute the frame's terminal cells (numpy only; or take `frame`'s if it fits); rows
        already drawn are cached."""
        size = self.content_size
        if size != self._content_size:
            self._content_size = size
            self._strips.clear()
        cols, rows = size.width, size.height
        h, w = self.maze.height, self.maze.width
        self.scale = fit_scale(h, w, cols, rows, ascii=self.ascii)
        # The size and the scale first: a narrow box truncates the end of its title.
        title = f"{h}x{w} · {self.scale.label}"
        if self.title_prefix:
            title = f"{self.title_prefix} · {title}"
        if title != self.border_title:  # (setting it refreshes the box)
            self.border_title = title
        self._show_legend()
        if cols <= 0 or rows <= 0:
            self._rows = np.zeros((0, 0), dtype=np.uint16)
            return
        if self.snapshot is None and frame is None:
            frame = self._blank
        if not self._fits(frame):
            frame = self.frame_rows(self.snapshot, None, self.inspection)
        if self.snapshot is None and self.inspection is None:
            self._blank = frame
        self._rows = frame.rows
        if len(self._strips) > 4 * max(rows, 1) + 64:  # keep the strips of the rows shown
            keys = (self._row_key(row, cols, self.scale.mode) for row in self._rows)
            self._strips = {key: self._strips[key] for key in keys if key in self._strips}
        if refresh:
            self.refresh()

    # -- drawing -----------------------------------------------------------------------------------
    def _style(self, key: int, mode: str) -> Style:
        """Every segment gets a Style, never None (Textual's monochrome filter reads it)."""
        style = self._styles.get((mode, key))
        if style is None:
            if mode == "ascii":
                if key == BLANK:
                    style = NO_STYLE
                elif self.colours == "mono":
                    style = BOLD if key >= PATH else NO_STYLE
                else:
                    style = ascii_style(COLORS[key] or WALL_COLOR)
            elif mode == "half":
                top, bottom = COLORS[key // CODES], COLORS[key % CODES]
                style = Style(color=top, bgcolor=bottom)
            else:
                color = key >> 8
                fg = COLORS[color]
                style = NO_STYLE if color == BLANK else Style(color=fg, bgcolor=WALL_COLOR)
            self._styles[mode, key] = style
        return style

    def _text(self, key: int, n: int, mode: str) -> str:
        """n characters of key in the half-block or ASCII mode (braille: braille_text)."""
        if mode == "ascii":
            return ASCII_CHARS[key] * n
        return (" " if key // CODES == key % CODES else HALF_BLOCK) * n

    def render_line(self, y: int) -> Strip:
        if self.content_size != self._content_size:
            # The content size can change with no Resize event (e.g. when the border style
            # arrives after the first layout).
            self._rebuild(refresh=False)
        width = self._content_size.width
        y -= max((self._content_size.height - len(self._rows)) // 2, 0)  # centred vertically
        if not 0 <= y < len(self._rows):
            return Strip.blank(width, NO_STYLE)
        return self._strip(self._rows[y], width, self.scale.mode)

    @staticmethod
    def _row_key(row: np.ndarray, width: int, mode: str) -> bytes:
        return f"{mode} {width} ".encode() + row.tobytes()

    def _strip(self, row: np.ndarray, width: int, mode: str) -> Strip:
        """The row's strip, from the cache or made and cached (on either thread: one dict get
        and set, atomic under the GIL)."""
        key = self._row_key(row, width, mode)
        strip = self._strips.get(key)
        if strip is None:
            strip = self._render_row(row, width, mode)
            self._strips[key] = strip
        return strip

    def _render_row(self, row: np.ndarray, width: int, mode: str) -> Strip:
        left = max((width - len(row)) // 2, 0)
        segments = [Segment(" " * left, NO_STYLE)] if left else []
        if mode == "braille":
            # one segment per run of a colour (dots differ from character to character): a few
            # segments a row, where runs of equal keys gave one per character
            colors = row >> 8
            cuts = np.flatnonzero(np.diff(colors)) + 1
            text = braille_text(row & 0xFF)
            runs = zip([0, *cuts.tolist()], [*cuts.tolist(), len(row)], strict=True)
            for start, end in runs:
                style = self._style(int(colors[start]) << 8, mode)
                segments.append(Segment(text[start:end], style))
        else:
            cuts = np.flatnonzero(np.diff(row)) + 1
            runs = zip([0, *cuts.tolist()], [*cuts.tolist(), len(row)], strict=True)
            for start, end in runs:
                key = int(row[start])
                segments.append(Segment(self._text(key, end - start, mode), self._style(key, mode)))
        strip = Strip(segments, left + len(row))
        return strip.adjust_cell_length(width, NO_STYLE)


def braille_text(bits: np.ndarray) -> str:
    """The braille characters of dot bits, a space where no dot is set (one numpy pass)."""
    codes = np.where(bits != 0, BRAILLE0 + bits.astype(np.uint32), ord(" ")).astype("<u4")
    return codes.tobytes().decode("utf-32-le")


def ascii_style(background: str) -> Style:
    """Black or white text, whichever reads on the background."""
    color = Color.parse(background)
    r, g, b = color.triplet
    light = 0.299 * r + 0.587 * g + 0.114 * b > 140
    return Style(color="#000000" if light else "#ffffff", bgcolor=color)
