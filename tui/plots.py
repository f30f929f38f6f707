"""Live plots of the run over episodes, drawn by plotext: axes with ticks, labels with units, the
plot filling its box whatever the box's size.

A thin widget over plotext itself rather than textual-plotext: that package pins plotext < 6,
which conflicts with the plotext 6 that bench and report use (tmaze/report.py).
"""

import plotext
from rich.text import Text
from textual.widget import Widget

MAX_POINTS = 2000
"""Past this many points every other one is dropped, so a long run stays cheap to keep."""
REDRAW_S = 0.25
"""plotext takes milliseconds per plot: a plot is redrawn at most this often."""


def thinned(xs: list, ys: list, n: int) -> tuple[list, list]:
    """At most n points, evenly spaced over the series, the newest one kept (plotext's time grows
    with the points, and a braille plot shows two per column)."""
    if len(xs) <= n:
        return xs, ys
    step = len(xs) / n
    picks = [min(len(xs) - 1, int((i + 1) * step) - 1) for i in range(n)]
    return [xs[i] for i in picks], [ys[i] for i in picks]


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
    """The plot as a string with ANSI colours (plotext draws into one shared figure)."""
    fig = plotext.figure
    fig.clear()
    fig.theme("simple")  # the box's own background; colours on the series only
    fig.plot_size(width, height)
    xs, ys = thinned(xs, ys, 2 * width)
    if xs:
        fig.draw(fig.signal(xs, ys, marker="braille").lines())
    fig.title(title)
    fig.label(x_label, axis="x")
    fig.label(y_label, axis="y")
    if y_max is not None:
        fig.ruler("y").lim(0, y_max)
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
        self._drawn: tuple[tuple, Text] | None = None

    def clear(self) -> None:
        self.episodes, self.values = [], []
        self._version += 1
        self.refresh()

    def on_mount(self) -> None:
        self.set_interval(REDRAW_S, self._redraw)

    def _redraw(self) -> None:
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

    def render(self) -> Text:
        # Textual renders every widget again on each layout refresh (the stats change theirs
        # with every frame): plotext only when the size changed or a redraw is due.
        key = (self.content_size, self._version)
        if self._drawn is None or self._drawn[0] != key:
            self._drawn = (key, self._plot())
        return self._drawn[1]

    def _plot(self) -> Text:
        width, height = self.content_size.width, self.content_size.height
        if width < 10 or height < 5:
            return Text("")
        now = f" (now {self.values[-1]:.4g}{self.unit})" if self.values else ""
        text = plot_text(
            self.title + now,
            "episode",
            self.y_label,
            self.episodes,
            self.values,
            width,
            height,
            self.y_max,
        )
        return Text.from_ansi(text, no_wrap=True)
