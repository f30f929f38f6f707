"""Live plots of the run over episodes, drawn by plotext: axes with ticks, labels with units, the
plot filling its box whatever the box's size.

A thin widget over plotext itself rather than textual-plotext: that package pins plotext < 6,
which conflicts with the plotext 6 that bench and report use (tmaze/records/report.py).
"""

import functools
import itertools
import math
import re
from collections.abc import Callable

import plotext
from rich.segment import Segment
from rich.style import Style
from rich.text import Text
from textual.strip import Strip
from textual.widget import Widget

MAX_POINTS = 2000
"""Past this many points every other one is dropped, so a long run stays cheap to keep."""
REDRAW_S = 0.25
"""A plotext redraw is costly on the UI thread: a plot is redrawn at most this often."""


def thinned(xs: list, ys: list, n: int) -> tuple[list, list]:
    """At most n points, evenly spaced over the series, the newest one kept (plotext's time grows
    with the points, and a braille plot shows two per column)."""
    if len(xs) <= n:
        return xs, ys
    step = len(xs) / n
    picks = [min(len(xs) - 1, int((i + 1) * step) - 1) for i in range(n)]
    return [xs[i] for i in picks], [ys[i] for i in picks]


def human(value: float) -> str:
    """A tick label people read: 8, 0.5, 250, 1.7k, 3.3k, 65k, 1.5M, 2G."""
    for factor, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k"), (1, "")):
        if abs(value) >= factor or factor == 1:
            x = value / factor
            if x == int(x):
                return f"{int(x)}{suffix}"
            return f"{x:.0f}{suffix}" if abs(x) >= 100 else f"{x:.2g}{suffix}"
    raise AssertionError("unreachable")


def nice_ticks(low: float, high: float, count: int, whole: bool = False) -> list[float]:
    """About `count` ticks at round steps (1, 2, 2.5 or 5 times a power of ten) in [low, high];
    whole: steps of at least 1 (counts)."""
    if not high > low:
        return [low]
    raw = (high - low) / max(count, 1)
    magnitude = 10 ** math.floor(math.log10(raw))
    step = next(m * magnitude for m in (1, 2, 2.5, 5, 10) if m * magnitude >= raw)
    if step >= 1 or whole:
        step = max(1, round(step))
    first = math.ceil(low / step) * step
    return [first + i * step for i in range(int((high - first) // step) + 1)]


def set_human_ticks(
    fig, axis: str, low: float, high: float, count: int, whole: bool = False
) -> None:
    """The axis from low to high, with round ticks labelled by `human` (plotext's own labels are
    scientific notation for counts: 8.0e0 1.7e3)."""
    if not high > low:
        high = low + 1
    ticks = nice_ticks(low, high, count, whole)
    ruler = fig.ruler(axis)
    ruler.lim(low, high)
    ruler.ticks(ticks, [human(t) for t in ticks])


def plot_text(
    title: str,
    x_label: str,
    y_label: str,
    xs: list,
    ys: list,
    width: int,
    height: int,
    y_max: float | None = None,
) -> str:
    """The plot of one series as a string with ANSI colours."""
    return plot_series_text(title, x_label, y_label, [(None, xs, ys)], width, height, y_max)


SERIES_COLORS = ("color(12)", "color(10)", "color(9)", "color(14)")
"""The colours plotext gives its first four series (its pixel sequence), for our legend."""
MONO_MARKERS = ("•", "x", "+", "o")
"""Without colours, a marker per series."""


def plot_series_text(
    title: str,
    x_label: str,
    y_label: str,
    series: list[tuple[str | None, list, list]],
    width: int,
    height: int,
    y_max: float | None = None,
    mono: bool = False,
) -> str:
    """The plot of (label, xs, ys) series as a string with ANSI colours (plotext draws into one
    shared figure); labelled series get a legend; mono: a marker per series instead of colours."""
    fig = plotext.figure
    fig.clear()
    fig.theme("simple")  # the box's own background; colours on the series only
    fig.plot_size(width, height)
    all_x, all_y = [], []
    drawn = [thinned(xs, ys, 2 * width) for _, xs, ys in series]
    first = next(((xs[0], ys[0]) for xs, ys in drawn if xs), None)
    for i, (xs, ys) in enumerate(drawn):
        if first is None:
            break
        if not xs:  # a point under another series' first: plotext colours series in turn
            xs, ys = [first[0]], [first[1]]
        all_x += [xs[0], xs[-1]]
        all_y += [min(ys), max(ys)]
        marker = MONO_MARKERS[i % 4] if mono else "braille"
        signal = fig.signal(xs, ys, marker=marker)
        fig.draw(signal.lines())
    fig.title(title)
    fig.label(x_label, axis="x")
    fig.label(y_label, axis="y")
    if all_x:
        set_human_ticks(fig, "x", min(all_x), max(all_x), max(2, width // 8), whole=True)
        y_low = 0 if y_max is not None else min(all_y)
        y_high = y_max if y_max is not None else max(all_y)
        set_human_ticks(fig, "y", y_low, y_high, max(2, height // 4))
    elif y_max is not None:
        set_human_ticks(fig, "y", 0, y_max, max(2, height // 4))
    text = fig.build().string()
    fig.clear()
    return text


class SeriesPlot(Widget):
    """One series y(episode), its newest value in the title."""

    DEFAULT_CSS = """
    SeriesPlot {
        height: 1fr;
        min-height: 7;
    }
    """

    def __init__(
        self,
        title: str,
        y_label: str,
        *,
        unit: str = "",
        y_max: float | None = None,
        id: str | None = None,
    ) -> None:
        super().__init__(id=id)
        self.title = title
        self.y_label = y_label
        self.unit = unit
        self.y_max = y_max
        self.episodes: list[int] = []
        self.values: list[float] = []
        self._redraw_due = False
        self._version = 0
        """Bumped when the plot is to show the series anew (at most every REDRAW_S, or cleared):
        the drawn plot is kept until then."""
        self._drawn: tuple[tuple, list[Strip]] | None = None

    def clear(self) -> None:
        self.episodes, self.values = [], []
        self._version += 1
        self.refresh()

    def redraw(self) -> None:
        """Show the points appended since the last redraw (the app calls it on a timer)."""
        if self._redraw_due:
            self._redraw_due = False
            self._version += 1
            self.refresh()

    def append(self, episode: int, value: float) -> None:
        self.episodes.append(int(episode))
        self.values.append(float(value))
        if len(self.values) > MAX_POINTS:
            self.episodes, self.values = self.episodes[::2], self.values[::2]
        self._redraw_due = True

    def lines(self) -> list[Strip]:
        """The plot's lines, drawn anew only when the size changed or a redraw is due (Textual
        renders every widget again on each layout refresh, and the stats change theirs with
        every frame)."""
        style = self.rich_style  # the box's colours (the line API does not add them)
        key = (self.content_size, self._version, style)
        if self._drawn is None or self._drawn[0] != key:
            width, height = self.content_size
            lines = self._plot().split("\n")[:height]
            lines += [""] * (height - len(lines))
            self._drawn = (key, [ansi_strip(line, width, style) for line in lines])
        return self._drawn[1]

    def render_line(self, y: int) -> Strip:
        lines = self.lines()
        return lines[y] if y < len(lines) else Strip.blank(self.content_size.width, self.rich_style)

    def _plot(self) -> str:
        width, height = self.content_size.width, self.content_size.height
        if width < 10 or height < 5:
            return ""
        now = f" (now {self.values[-1]:.4g}{self.unit})" if self.values else ""
        return plot_text(
            self.title + now,
            "episode",
            self.y_label,
            self.episodes,
            self.values,
            width,
            height,
            self.y_max,
        )


class CoveragePlot(Widget):
    """Coverage against episodes, one line per variant, and a legend line under the plot."""

    DEFAULT_CSS = "CoveragePlot { height: 12; }"

    def __init__(self, labels: list[str], mono: bool = False, id: str | None = None) -> None:
        super().__init__(id=id)
        self.labels = labels
        self.mono = mono
        self.series: list[tuple[list, list]] = [([], []) for _ in labels]
        self._redraw_due = False
        self._version = 0
        self._drawn: tuple[tuple, list[Strip]] | None = None

    def clear(self) -> None:
        self.series = [([], []) for _ in self.labels]
        self._version += 1
        self.refresh()

    def append(self, i: int, episode: int, value: float) -> None:
        xs, ys = self.series[i]
        xs.append(int(episode))
        ys.append(float(value))
        if len(xs) > MAX_POINTS:
            self.series[i] = (xs[::2], ys[::2])
        self._redraw_due = True

    def redraw(self) -> None:
        if self._redraw_due:
            self._redraw_due = False
            self._version += 1
            self.refresh()

    def legend(self) -> Text:
        text = Text()
        for i, label in enumerate(self.labels):
            if i:
                text.append("  ", Style())
            if self.mono:
                text.append(MONO_MARKERS[i % 4] + " ", Style(bold=True))
            else:
                text.append("━━ ", Style(color=SERIES_COLORS[i % 4]))
            text.append(label, Style())
        return text

    def lines(self) -> list[Strip]:
        style = self.rich_style
        key = (self.content_size, self._version, style)
        if self._drawn is None or self._drawn[0] != key:
            width, height = self.content_size
            plot = ""
            if width >= 20 and height >= 6:
                series = [
                    (label, xs, ys)
                    for label, (xs, ys) in zip(self.labels, self.series, strict=True)
                ]
                plot = plot_series_text(
                    "coverage", "episode", "%", series, width, height - 1, 100.0, self.mono
                )
            lines = plot.split("\n")[: height - 1] if plot else []
            lines += [""] * (height - 1 - len(lines))
            strips = [ansi_strip(line, width, style) for line in lines]
            legend = self.legend()
            legend.stylize(style, 0, len(legend))
            strips.append(Strip(legend.render(self.app.console)).adjust_cell_length(width, style))
            self._drawn = (key, strips)
        return self._drawn[1]

    def render_line(self, y: int) -> Strip:
        lines = self.lines()
        return lines[y] if y < len(lines) else Strip.blank(self.content_size.width, self.rich_style)


ANSI_CODE = re.compile(r"\x1b\[([0-9;]*)m")


def ansi_strip(line: str, width: int, base: Style) -> Strip:
    """One line of plotext's output as a Strip on the base style. plotext's "simple" theme
    colours only the series, with SGR codes that rich parses at a cost as high as plotext's own
    (Text.from_ansi and rendering a Text took 60 % of a redraw): split on the codes here."""
    parts = ANSI_CODE.split(line)  # text, code, text, code, ..., text
    segments, style = [], base
    for i, part in enumerate(parts):
        if i % 2:
            style = base if part in ("", "0") else base + sgr_style(part)
        elif part:
            segments.append(Segment(part, style))
    return Strip(segments).adjust_cell_length(width, base)


@functools.cache
def sgr_style(code: str) -> Style:
    """The style of an SGR code (rich's parser, once per code)."""
    spans = Text.from_ansi(f"\x1b[{code}mx").spans
    return Style.parse(str(spans[0].style)) if spans else Style()


def redraw_in_turn(plots: list[SeriesPlot]) -> Callable[[], None]:
    """A timer callback that redraws the next plot of `plots` at each call (call it every
    REDRAW_S / len(plots)): one plot's drawing at a time holds the UI thread, even when a stall
    makes timers fire late."""
    turns = itertools.cycle(plots)
    return lambda: next(turns).redraw()
