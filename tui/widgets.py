"""Side-panel widgets: the numbers of a run, and small plots of coverage and episode length."""

from rich.text import Text
from textual.widget import Widget
from textual.widgets import Static

BARS = " ▁▂▃▄▅▆▇█"


def si(number: float) -> str:
    """12345678 -> '12.3 M' (moves and rates stay short)."""
    for factor, suffix in ((1e9, " G"), (1e6, " M"), (1e3, " k")):
        if abs(number) >= factor:
            return f"{number / factor:.1f}{suffix}"
    return f"{number:.0f}"


def resample(values: list[float], width: int) -> list[float]:
    """At most `width` points: the last value of each of `width` equal buckets (newest kept)."""
    n = len(values)
    if n <= width:
        return list(values)
    return [values[min(n - 1, ((i + 1) * n) // width - 1)] for i in range(width)]


class SeriesPlot(Widget):
    """A bar chart of one series over time, several rows high, fixed or automatic y range."""

    DEFAULT_CSS = """
    SeriesPlot {
        height: 5;
        border: round $primary-darken-3;
        border-title-align: left;
        border-title-color: $text-muted;
    }
    """

    def __init__(self, title: str, *, y_max: float | None = None, unit: str = "",
                 id: str | None = None) -> None:
        super().__init__(id=id)
        self.title = title
        self.y_max = y_max
        self.unit = unit
        self.values: list[float] = []
        self.border_title = title

    def clear(self) -> None:
        self.values = []
        self.border_title = self.title
        self.refresh()

    def append(self, value: float) -> None:
        self.values.append(float(value))
        top = self.y_max if self.y_max is not None else max(self.values)
        self.border_title = f"{self.title} (now {value:.4g}{self.unit}, top {top:.4g}{self.unit})"
        self.refresh()

    def render(self) -> Text:
        width, height = self.content_size.width, self.content_size.height
        if width <= 0 or height <= 0 or not self.values:
            return Text("")
        points = resample(self.values, width)
        top = self.y_max if self.y_max is not None else max(max(points), 1e-12)
        levels = [max(0.0, min(1.0, v / top)) * height * 8 if top > 0 else 0.0 for v in points]
        lines = []
        for row in range(height):
            floor = (height - 1 - row) * 8  # eighths below this row
            chars = []
            for level in levels:
                fill = int(round(level - floor))
                chars.append(BARS[max(0, min(8, fill))])
            lines.append("".join(chars))
        return Text("\n".join(lines), style="#4ac16d")


class Stats(Static):
    """The numbers of the run, one per line (a Rich Text built by the app)."""

    DEFAULT_CSS = """
    Stats {
        height: auto;
        padding: 0 1;
    }
    """
