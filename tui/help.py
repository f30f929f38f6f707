"""Modal screens: the help screen (keys and colours) and a one-line path prompt (open, save)."""

from rich.table import Table
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical, VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Input, Label, Static

from tui.raster import AGENT, COLORS, CURSOR, FREE, GOAL, HEAT_COLORS, PATH, PRUNED, START, WALL

LEGEND = [
    (COLORS[WALL], "#", "wall"),
    (COLORS[FREE], " ", "free cell, no value yet"),
    (COLORS[PRUNED], "~", "cut off by dead-end pruning (dimmed; with a value: dimmed heat)"),
    (HEAT_COLORS[0], ".", "value heat map: far from the goal ..."),
    (HEAT_COLORS[-1], ".", "... near the goal (max Q per cell)"),
    (COLORS[PATH], "o", "greedy path from the start"),
    (COLORS[AGENT], "@", "an agent"),
    (COLORS[START], "S", "start"),
    (COLORS[GOAL], "G", "goal"),
    (COLORS[CURSOR], "X", "the inspector's cell (c); its greedy path replaces the start's"),
]


ABOUT = (
    "\ncoverage: % of the free cells other than the goal from which the greedy path reaches the "
    "goal, the same number for every start mode. With a fixed start episodes begin at the start, "
    "so mostly the cells around its routes are learned; with a varied start they begin anywhere, "
    "so coverage can reach 100 %.\n"
    "path: the greedy path from the start; optimum: the BFS shortest path length.\n"
    "Restarting (r, h, v, n, open) discards what was learned. Escape closes this."
)
DRAWING = (
    "Half blocks show two cells per character. A maze too big for them is drawn in braille, "
    "2 x 4 cells per character: a dot per open cell, one colour per character. Beyond that each "
    "dot is a block of cells, wall where most of the block is wall (the box's title says the "
    "scale). i hides the side panel to give the maze the whole screen."
)


class HelpScreen(ModalScreen[None]):
    """Every key binding of the app, the colour legend, and what the numbers mean."""

    BINDINGS = [Binding("escape,q,question_mark", "dismiss", "Close")]

    DEFAULT_CSS = """
    HelpScreen { align: center middle; }
    HelpScreen > VerticalScroll {
        width: 76; max-height: 90%; height: auto;
        border: thick $primary; background: $surface; padding: 0 1;
    }
    """

    def __init__(self, bindings: list[tuple[str, str]]) -> None:
        super().__init__()
        self.keys = bindings

    def compose(self) -> ComposeResult:
        keys = Table.grid(padding=(0, 2))
        keys.add_column(style="bold #ff9f1c")
        keys.add_column()
        for key, text in self.keys:
            keys.add_row(key, text)
        legend = Table.grid(padding=(0, 2))
        legend.add_column()
        legend.add_column()
        for color, char, text in LEGEND:
            style = f"black on {color}" if char == "." else f"on {color}"
            legend.add_row(Text(f" {char} ", style=style), text)
        with VerticalScroll():
            yield Static(Text("tmaze tui: Q-learning agents learning a maze, live", style="bold"))
            yield Static(Text("\nKeys (also in the command palette, ctrl+p)", style="bold"))
            yield Static(keys)
            yield Static(Text("\nColours (ASCII mode: the characters)", style="bold"))
            yield Static(legend)
            yield Static(Text(ABOUT))
            yield Static(Text("\nDrawing", style="bold"))
            yield Static(Text(DRAWING))

    def action_dismiss(self) -> None:  # type: ignore[override]
        self.dismiss(None)


class PathPrompt(ModalScreen[str | None]):
    """Ask for a file path; dismisses with the path, or None on escape."""

    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    DEFAULT_CSS = """
    PathPrompt { align: center middle; }
    PathPrompt > Vertical {
        width: 70; height: auto; border: thick $primary; background: $surface; padding: 0 1;
    }
    """

    def __init__(self, title: str, value: str = "") -> None:
        super().__init__()
        self.title_text = title
        self.value = value

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(self.title_text)
            yield Input(value=self.value, id="path")
            yield Label("enter: ok · escape: cancel", classes="hint")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.dismiss(event.value.strip() or None)

    def action_cancel(self) -> None:
        self.dismiss(None)
