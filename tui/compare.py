"""Compare mode (`tmaze tui MAZE --compare ...`): two to four learners of the same maze and seed,
side by side, as the paper's figures 3 (heuristics) and 4 (fixed against varied start), live.

Each variant has a pane (its maze and a few numbers); one shared plot shows coverage against
episodes, a line per variant with a legend. One worker thread runs every learner, a chunk of each
in turn with the same time budget (RunControl.drive_many), so they share the cores fairly; the keys
act on all of them.
"""

import gc
import os
from dataclasses import fields, replace

from rich.text import Text
from textual import events, work
from textual.app import App, ComposeResult
from textual.containers import Grid, Horizontal
from textual.message import Message
from textual.widgets import Footer, Static
from textual.worker import get_current_worker

from tmaze.core import metrics
from tmaze.core.config import HEURISTICS, STARTS, LearnConfig, validate
from tmaze.core.errors import TmazeError
from tmaze.core.maze import Maze
from tmaze.learning.learner import Progress, RunStats
from tui import keys
from tui.maze_view import MazeView
from tui.messages import Failed, Finished, Frame
from tui.plots import REDRAW_S, CoveragePlot
from tui.run_control import DEFAULT_SPEED, auto_fps, speed_text
from tui.terminal import app_colours
from tui.widgets import BAD, GOOD, LABEL_STYLE, STATES, si

os.environ.setdefault("TI_ENABLE_PYBUF", "0")  # as tui/app.py: before taichi's import

MIN_SIZE = (80, 24)
"""The smallest screen compare mode draws in (below it, it says so)."""
MAX_VARIANTS = 4

COMPARE_HELP_TEXT = {  # what each key does here: to every learner at once
    "quit": "quit",
    "help": "this help",
    "toggle_run": "start or pause every learner",
    "step": "one chunk of every learner, then pause",
    "restart": "restart every learner from scratch",
    "faster": "faster: larger chunks of moves between frames",
    "slower": "slower: smaller chunks, down to slow motion",
    "toggle_layer('heat')": "show or hide the value heat maps",
    "toggle_layer('path')": "show or hide the greedy paths",
    "toggle_layer('agents')": "show or hide the agents",
}
COMPARE_BINDINGS = [b for b in keys.BINDINGS if b.action in COMPARE_HELP_TEXT]
"""The single view's keys that act on every pane here (the same keys, in the same order)."""


def parse_compare(spec: str, config: LearnConfig) -> list[tuple[str, LearnConfig]]:
    """The variants of `--compare SPEC`: "heuristic" (the four), "start" (fixed, varied,
    frontier) or "FIELD=v1,v2,..." for any LearnConfig field, 2 to 4 values. Each is the config
    with that field changed, validated (TmazeError, one line, for a bad spec or value)."""
    names = {f.name: f.type for f in fields(LearnConfig)}
    if spec == "heuristic":
        field, values = "heuristic", list(HEURISTICS)
    elif spec == "start":
        field, values = "start", list(STARTS)
    elif "=" in spec:
        field, _, text = spec.partition("=")
        field = field.strip().replace("-", "_")
        if field not in names:
            known = ", ".join(names)
            raise TmazeError(f"--compare: unknown field {field!r} (one of: {known})")
        kind = names[field]
        values = []
        for item in text.split(","):
            item = item.strip()
            try:
                values.append(kind(item) if kind in (int, float) else item)
            except ValueError:
                raise TmazeError(
                    f"--compare {field}: expected {kind.__name__} values, not {item!r}"
                ) from None
    else:
        raise TmazeError(f"--compare: expected heuristic, start or FIELD=v1,v2,..., not {spec!r}")
    if not 2 <= len(values) <= MAX_VARIANTS:
        raise TmazeError(f"--compare {field}: 2 to {MAX_VARIANTS} values, not {len(values)}")
    if len(set(values)) != len(values):
        raise TmazeError(f"--compare {field}: a value is given twice")
    variants = []
    for value in values:
        variant = replace(config, **{field: value})
        if field == "start" and value != "fixed" and variant.greedy:
            # the greedy stop needs a fixed start: the dead-end part only, as `v` does
            variant = replace(variant, heuristic="deadend" if variant.deadend else "default")
        try:
            validate(variant)
        except TmazeError as error:
            raise TmazeError(f"--compare {field}={value}: {error}") from None
        variants.append((f"{field} {value}", variant))
    return variants


def pane_text(
    progress: Progress | None,
    result: RunStats | None,
    shortest: int | None,
    config: LearnConfig,
    show_timings: bool,
) -> Text:
    """A variant's few numbers: episode, moves, path against the optimum, coverage."""
    p, r = progress, result
    text = Text()

    def row(key: str, value: str, style: str = "") -> None:
        text.append(f"{key:<9}", style=LABEL_STYLE)
        text.append(value + "\n", style=style)

    episode = r.episodes if r else (p.episode if p else 0)
    row("episode", f"{episode}")
    row("moves", si(r.moves if r else (p.moves if p else 0)))
    if show_timings:
        row("moves/s", si(r.moves_per_s if r else (p.moves_per_s if p else 0.0)))
    path = r.path_length if r else (p.path_length if p else None)
    optimum = r.shortest_path_length if r else shortest
    shown = "-" if path is None else str(path)
    if optimum is not None and path is not None:
        shown += f" (opt {optimum})" + (" ✓" if path == optimum else f" +{path - optimum}")
    elif optimum is not None:
        shown += f" (opt {optimum})"
    row("path", shown, GOOD if path is not None and path == optimum else "")
    coverage = r.coverage_pct if r else (p.coverage_pct if p else None)
    row("coverage", "-" if coverage is None else f"{coverage:.1f} %")
    if r:
        row("stopped", r.stop_reason, GOOD if r.optimal else BAD)
    text.rstrip()
    return text


class Pane(Horizontal):
    """One variant: its maze and its numbers."""

    DEFAULT_CSS = """
    Pane { height: 1fr; width: 1fr; }
    Pane > Static { width: 26; padding: 0 1; }
    """


class CompareApp(keys.RunKeys, App):
    """Two to four learners of one maze, side by side; the keys act on all of them."""

    TITLE = "tmaze compare"
    CSS = """
    #panes { grid-size: 2; grid-gutter: 0; height: 1fr; }
    #panes.one-row { grid-size: 2 1; }
    #too-small { width: 1fr; height: 1fr; content-align: center middle; }
    """
    BINDINGS = COMPARE_BINDINGS
    HELP_TEXT = COMPARE_HELP_TEXT

    def __init__(
        self,
        maze: Maze,
        variants: list[tuple[str, LearnConfig]],
        *,
        ascii: bool = False,
        colours: str | None = None,
        autostart: bool = True,
        fps: float | None = None,
        speed: int = DEFAULT_SPEED,
        show_timings: bool = True,
        learner_factory=None,
    ) -> None:
        super().__init__()
        self.colours = app_colours(self, colours)
        self.maze = maze
        self.variants = variants
        self.ascii = ascii
        self.fps = fps
        self.show_timings = show_timings
        self.init_run_state(autostart=autostart, speed=speed, learner_factory=learner_factory)
        self.shortest: int | None = None
        self.learners: list = []
        self.progress: list[Progress | None] = [None] * len(variants)
        self.results: list[RunStats | None] = [None] * len(variants)
        self._frozen = False

    def compose(self) -> ComposeResult:
        self.views = []
        self.numbers = []
        with Grid(id="panes", classes="one-row" if len(self.variants) == 2 else "") as self.grid:
            for i, (label, _) in enumerate(self.variants):
                view = MazeView(self.maze, ascii=self.ascii, colours=self.colours, id=f"maze{i}")
                view.title_prefix = label
                numbers = Static(id=f"numbers{i}")
                self.views.append(view)
                self.numbers.append(numbers)
                with Pane():
                    yield view
                    yield numbers
        self.plot = CoveragePlot(
            [label for label, _ in self.variants], mono=self.colours == "mono", id="plot"
        )
        self.plot.display = self.show_timings  # frames arrive by wall time: not in a snapshot
        yield self.plot
        self.too_small = Static("", id="too-small")
        self.too_small.display = False
        yield self.too_small
        self.status = Static(id="status")
        yield self.status
        yield Footer(compact=True, show_command_palette=False)

    def on_mount(self) -> None:
        self.connect_control()
        if self.show_timings:
            self.set_interval(REDRAW_S, self.plot.redraw)
        self.start_learning()

    def on_resize(self, event: events.Resize) -> None:
        self.apply_layout()

    def apply_layout(self) -> None:
        """Below MIN_SIZE the panes give way to a line saying what size is needed; the plot
        shrinks on small screens."""
        width, height = self.size
        small = width < MIN_SIZE[0] or height < MIN_SIZE[1]
        self.grid.display = not small
        self.plot.display = self.show_timings and not small
        self.too_small.display = small
        if small:
            self.too_small.update(
                f"compare mode needs a terminal of at least {MIN_SIZE[0]}x{MIN_SIZE[1]} "
                f"(this one is {width}x{height})"
            )
        self.plot.styles.height = 12 if height >= 40 else 8

    # -- learning ----------------------------------------------------------------------------------
    def start_learning(self) -> None:
        self.begin_run()
        self.learners = []
        self.progress = [None] * len(self.variants)
        self.results = [None] * len(self.variants)
        if self.is_mounted:
            for view in self.views:
                view.set_maze(self.maze)
            self.plot.clear()
            self.apply_layout()
        self._learn(self.generation)
        self.refresh_stats()

    @work(thread=True, exclusive=True, group="learn", exit_on_error=False)
    def _learn(self, generation: int) -> None:
        worker = get_current_worker()
        with self.control.engine_lock:
            if worker.is_cancelled:
                return
            try:
                if self.shortest is None:
                    shortest = metrics.shortest_path_length(self.maze)
                    self.call_from_thread(self._set_shortest, shortest)
                learners = [
                    self.learner_factory(self.maze, config, shortest=self.shortest)
                    for _, config in self.variants
                ]
                self.learners = learners
                maze = self.maze

                def post(i: int, progress: Progress) -> None:
                    rows = None
                    if progress.snapshot is not None:
                        rows = self.views[i].frame_rows(progress.snapshot, maze)
                    self.post_message(Frame(generation, progress, rows, index=i))
                    if progress.done:
                        self.post_message(PaneFinished(generation, i, learners[i].result()))

                ended = self.control.drive_many(
                    learners,
                    fps=self.fps or auto_fps(maze.height * maze.width),
                    post=post,
                    cancelled=lambda: worker.is_cancelled,
                )
                if ended and not worker.is_cancelled:
                    self.post_message(Finished(generation, None))
            except Exception as error:  # noqa: BLE001 - shown as a notification, never a crash
                self.post_message(Failed(generation, error))

    def _set_shortest(self, shortest: int | None) -> None:
        self.shortest = shortest
        self.refresh_stats()

    def on_frame(self, message: Frame) -> None:
        self.call_after_refresh(self.control.ui_drew)
        if message.generation != self.generation:
            return
        p, i = message.progress, message.index
        self.progress[i] = p
        if not self._frozen:
            gc.freeze()  # as the single app: the long-lived objects out of the collector's way
            self._frozen = True
        if p.snapshot is not None:
            self.views[i].update_snapshot(p.snapshot, message.rows)
        if p.coverage_pct is not None:
            self.plot.append(i, p.episode, p.coverage_pct)
        self.refresh_stats(i)

    def on_pane_finished(self, message: "PaneFinished") -> None:
        if message.generation == self.generation:
            self.results[message.index] = message.result
            self.refresh_stats(message.index)

    def on_finished(self, message: Finished) -> None:
        if message.generation == self.generation:
            self.end_run("done")

    def on_failed(self, message: Failed) -> None:
        if message.generation == self.generation:
            self.notify(f"learning failed: {message.error}", severity="error", timeout=10)
            self.end_run("error")

    def refresh_stats(self, only: int | None = None) -> None:
        """The panes' numbers (only: of that pane), and the state and speed below them."""
        if not self.is_mounted:
            return
        for i, (_, config) in enumerate(self.variants):
            if only is None or i == only:
                self.numbers[i].update(
                    pane_text(
                        self.progress[i],
                        self.results[i],
                        self.shortest,
                        config,
                        self.show_timings,
                    )
                )
        state = STATES[self.state][0]
        self.status.update(Text(f" {state} · speed {speed_text(self.speed)}", style="bold"))

    # -- keys (the run keys: tui/keys.py's RunKeys) ------------------------------------------------
    def action_toggle_layer(self, layer: str) -> None:
        for view in self.views:
            view.toggle(layer)

    def summary(self) -> str:
        lines = []
        for (label, _), result in zip(self.variants, self.results, strict=True):
            if result is None:
                lines.append(f"{self.maze.source} [{label}]: no finished run")
            else:
                path = "no path" if result.path_length is None else f"path {result.path_length}"
                lines.append(
                    f"{self.maze.source} [{label}]: {result.stop_reason} after "
                    f"{result.episodes} episodes, {result.moves} moves, {path} (optimum "
                    f"{result.shortest_path_length}), coverage {result.coverage_pct:.1f} %"
                )
        return "\n".join(lines)

    def on_unmount(self) -> None:
        self.disconnect_control()


class PaneFinished(Message):
    """The run of variant `index` ended with `result` (Finished then says that all have)."""

    def __init__(self, generation: int, index: int, result: RunStats) -> None:
        super().__init__()
        self.generation, self.index, self.result = generation, index, result
