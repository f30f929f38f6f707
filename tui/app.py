"""`tmaze tui`: watch the agents learn, live. Build the app with `make_app` (the CLI and the tests
do).

This module wires things together: the widgets, the keys, and two thread workers. The learner
worker creates the Learner on its own thread and lets tui/run_control.py drive it, posting frames
(Progress with a Snapshot of numpy copies) that a newer frame may replace (`can_replace`). The maze
worker generates or loads a new maze, so a big one never blocks the keys.
"""

import gc
import os
from collections.abc import Callable
from dataclasses import replace

from textual import events, work
from textual.app import App, ComposeResult, SystemCommand
from textual.containers import Vertical
from textual.widgets import Footer, ProgressBar
from textual.worker import get_current_worker

from tmaze.core import metrics
from tmaze.core.config import HEURISTICS, STARTS, LearnConfig, validate
from tmaze.core.errors import TmazeError
from tmaze.core.maze import Maze
from tmaze.learning.learner import Progress, RunStats
from tui.inspector import CellInfo, Inspector, InspectorKeys
from tui.keys import BINDINGS, HELP_TEXT, RunKeys
from tui.layout import Layout, plan_layout
from tui.maze_files import MazeFiles
from tui.maze_maker import PRESTART_CELLS, MazeMaker
from tui.maze_view import FrameRows, MazeView
from tui.messages import Failed, Finished, Frame
from tui.plots import REDRAW_S, SeriesPlot, redraw_in_turn
from tui.run_control import DEFAULT_SPEED, auto_fps, speed_text
from tui.terminal import app_colours
from tui.widgets import RunView, Stats, StatusLine, maze_name, summary

# Textual replaces sys.stdout; taichi, imported later by the worker, would then log "Graphical
# python shell detected" onto the screen and buffer kernel prints: off before that import.
os.environ.setdefault("TI_ENABLE_PYBUF", "0")


class TmazeApp(RunKeys, InspectorKeys, MazeFiles, App):
    """The live view of one Learner; restartable with another config or maze."""

    TITLE = "tmaze"
    CSS = """
    Screen { layout: horizontal; }
    Screen.below { layout: vertical; }
    #side { width: 44; height: 1fr; }
    #bar { padding: 0 1; height: 1; }
    #bar Bar { width: 1fr; }
    """

    BINDINGS = BINDINGS
    HELP_TEXT = HELP_TEXT

    def __init__(
        self,
        maze: Maze,
        config: LearnConfig,
        *,
        ascii: bool = False,
        colours: str | None = None,
        autostart: bool = True,
        fps: float | None = None,
        speed: int = DEFAULT_SPEED,
        show_timings: bool = True,
        kind: str = "perfect",
        maze_seed: int = 0,
        learner_factory: Callable | None = None,
    ) -> None:
        """ascii: plain characters for the maze; colours: "full", "16" or "mono" (default: what
        the terminal has, tui/terminal.py); autostart: learn at once (else paused); fps: frame
        rate cap (None: auto_fps); speed: index into SPEEDS; show_timings=False hides everything
        that depends on wall time (elapsed, moves/s, the plots) for deterministic screenshots;
        kind, maze_seed: the generator of `n`; learner_factory(maze, config, shortest=...) -> a
        Learner (tests may wrap it)."""
        super().__init__()
        self.colours = app_colours(self, colours)
        self.maze = maze
        self.config = config
        self.ascii = ascii
        self.fps = fps
        self.init_run_state(autostart=autostart, speed=speed, learner_factory=learner_factory)
        self.show_timings = show_timings
        self.kind = kind
        self.maze_seed = maze_seed
        self.loading: str | None = None
        """What the maze worker is doing (generating, loading), or None."""
        self.progress: Progress | None = None
        self.result: RunStats | None = None
        self.learner = None
        self.shortest: int | None = None
        self._optimum: tuple[Maze, int | None] | None = None
        """(maze, its BFS optimum) last measured: restarts and new mazes need no BFS here."""
        self.frames = 0
        self.panel_shown = True
        self.layout_plan: Layout | None = None
        self.maze_maker = MazeMaker()
        self._last_episode = 0
        self._last_moves = 0
        self.inspect_cell: tuple[int, int] | None = None
        """The inspector's cell (None: not inspecting); the worker thread reads it."""
        self.inspection: CellInfo | None = None
        self._distances: tuple[Maze, object] | None = None
        """(maze, its BFS distances), computed when the inspector first needs them."""

    # -- layout ------------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        # Kept as attributes: a frame may arrive while a modal screen (help, prompt) is on top,
        # where the app's query_one would search the modal.
        self.view = MazeView(self.maze, ascii=self.ascii, colours=self.colours, id="maze")
        self.bar = ProgressBar(total=self.bar_total(), show_eta=False, id="bar")
        self.stats = Stats(id="stats")
        self.inspector = Inspector(id="inspector")
        self.inspector.display = False
        self.status = StatusLine(id="status")
        self.plots = {}
        if self.show_timings:  # the plots follow the frames' timing: not in a deterministic screen
            self.plots = {
                "coverage": SeriesPlot("coverage", "%", unit=" %", y_max=100.0),
                "length": SeriesPlot("episode length", "moves", unit=" moves"),
            }
        yield self.view
        with Vertical(id="side") as self.side:
            yield self.status
            yield self.bar
            yield self.stats
            yield self.inspector
            yield from self.plots.values()
        yield Footer(compact=True, show_command_palette=False)

    def on_mount(self) -> None:
        self.connect_control()
        if self.plots:
            self.set_interval(REDRAW_S / len(self.plots), redraw_in_turn([*self.plots.values()]))
        self.start_learning()
        if self.maze.height * self.maze.width >= PRESTART_CELLS:
            self.maze_maker.start_soon()

    def on_resize(self, event: events.Resize) -> None:
        self.apply_layout()

    def apply_layout(self) -> None:
        """Give the maze the room it needs first (see tui/layout.py)."""
        if not self.is_mounted:
            return
        plan = plan_layout(
            self.size.width,
            self.size.height,
            self.view.needed_size,
            panel=self.panel_shown,
            plots=bool(self.plots),
        )
        self.layout_plan = plan
        self.screen.set_class(plan.below, "below")
        self.side.display = plan.side_width > 0 or plan.below
        if plan.below:
            self.side.styles.width, self.side.styles.height = "1fr", plan.side_height
        else:
            self.side.styles.width, self.side.styles.height = plan.side_width, "1fr"
        for plot in self.plots.values():
            plot.display = plan.plots

    def get_system_commands(self, screen):
        yield from super().get_system_commands(screen)
        for binding in self.BINDINGS:
            text = self.HELP_TEXT.get(binding.action)
            if text and binding.action != "quit":
                key = binding.key_display or binding.key
                yield SystemCommand(
                    binding.description,
                    f"{text} [{key}]",
                    lambda action=binding.action: self.run_action(action),
                )

    # -- the learner thread ------------------------------------------------------------------------
    def start_learning(self, rows: FrameRows | None = None) -> None:
        """(Re)start learning the maze with the config, dropping the old run. rows: the maze
        view's frame_rows(None, maze), if computed."""
        self.begin_run()
        self.progress = self.result = self.learner = self.shortest = None
        self.frames = self._last_episode = self._last_moves = 0
        if self.is_mounted:
            if self.inspect_cell is not None:  # the same cell on the new run, if it has one
                r, c = self.inspect_cell
                inside = r < self.maze.height and c < self.maze.width
                self.inspect_cell = (r, c) if inside else self.maze.start
                self.inspection = None
                self.view.inspection = None
            self.view.set_maze(self.maze, rows)
            self.bar.update(total=self.bar_total(), progress=0)
            for plot in self.plots.values():
                plot.clear()
            self.apply_layout()
        self._learn(self.maze, self.config, self.generation)
        if self.is_mounted and self.inspect_cell is not None:
            self.set_cursor(self.inspect_cell)
        self.refresh_stats()

    @work(thread=True, exclusive=True, group="learn", exit_on_error=False)
    def _learn(self, maze: Maze, config: LearnConfig, generation: int) -> None:
        worker = get_current_worker()
        with self.control.engine_lock:
            if worker.is_cancelled:
                return
            try:
                known = self._optimum
                if known is None or known[0] is not maze:
                    known = self._optimum = (maze, metrics.shortest_path_length(maze))
                shortest = known[1]
                self.call_from_thread(self._set_shortest, generation, shortest)
                # on this thread (TAICHI.md)
                learner = self.learner_factory(maze, config, shortest=shortest)
                if generation == self.generation:  # (not if restarted meanwhile)
                    self.learner = learner
                ended = self.control.drive(
                    learner,
                    fps=self.fps or auto_fps(maze.height * maze.width),
                    post=lambda progress: self.post_message(
                        self._frame(generation, maze, progress, learner)
                    ),
                    cancelled=lambda: worker.is_cancelled,
                )
                if ended and not worker.is_cancelled:
                    self.post_message(Finished(generation, learner.result()))
            except Exception as error:  # noqa: BLE001 - shown as a notification, never a crash
                self.post_message(Failed(generation, error))

    def _frame(self, generation: int, maze: Maze, progress: Progress, learner) -> Frame:
        """On the worker thread: the frame, with the inspected cell read from the learner and
        the view's rows of its snapshot (of `maze`)."""
        snapshot = progress.snapshot
        info = None
        if self.inspect_cell is not None and maze is self.maze:
            info = self.inspect_now(self.inspect_cell, learner)
        rows = snapshot and self.view.frame_rows(snapshot, maze, info)
        return Frame(generation, progress, rows, info)

    def _set_shortest(self, generation: int, shortest: int | None) -> None:
        if generation == self.generation:
            self.shortest = shortest
            if shortest is None:
                self.notify(
                    f"the start {self.maze.start} cannot reach the goal {self.maze.goal}",
                    severity="warning",
                    timeout=8,
                )
            self.refresh_stats()

    # -- messages from the workers -----------------------------------------------------------------
    def hold_learner(self) -> None:
        """Keep the worker from starting its next chunk until the screen has been redrawn."""
        self.control.hold()
        self.call_after_refresh(self.control.ui_drew)

    async def on_event(self, event: events.Event) -> None:
        if isinstance(event, events.InputEvent):
            self.hold_learner()
        await super().on_event(event)

    def on_frame(self, message: Frame) -> None:
        self.call_after_refresh(self.control.ui_drew)
        if message.generation != self.generation:
            return
        p = message.progress
        self.progress = p
        self.frames += 1
        if self.frames == 1 and self.generation == 1:
            gc.freeze()  # the app's long-lived objects: a full collection of them stalls the UI
        if message.inspection is not None and self.inspect_cell == message.inspection.cell:
            self.show_inspection(message.inspection, redraw=False)
        if p.snapshot is not None:
            self.view.update_snapshot(p.snapshot, message.rows, self.inspection)
        elif message.inspection is not None:
            self.view.set_inspection(self.inspection)
        if self.config.until == "covered":
            if p.coverage_pct is not None:
                self.bar.update(progress=p.coverage_pct)
        else:
            self.bar.update(progress=p.episode)
        if self.plots:
            if p.coverage_pct is not None:
                self.plots["coverage"].append(p.episode, p.coverage_pct)
            ended = p.episode - self._last_episode
            if ended > 0:  # mean length of the episodes started since the last frame
                self.plots["length"].append(p.episode, (p.moves - self._last_moves) / ended)
                self._last_episode, self._last_moves = p.episode, p.moves
        self.refresh_stats()

    def on_finished(self, message: Finished) -> None:
        if message.generation == self.generation:
            self.result = message.result
            self.end_run("done")

    def on_failed(self, message: Failed) -> None:
        if message.generation == self.generation:
            self.notify(
                f"learning failed: {message.error}", title="error", severity="error", timeout=10
            )
            self.end_run("error")

    def bar_total(self) -> int:
        """The bar counts episodes, or coverage % when learning runs until covered (as train's)."""
        return 100 if self.config.until == "covered" else max(self.config.episodes, 1)

    # -- the numbers -------------------------------------------------------------------------------
    def run_view(self) -> RunView:
        return RunView(
            config=self.config,
            progress=self.progress,
            result=self.result,
            shortest=self.shortest,
            agents=self.learner.config.agents if self.learner else 0,
            speed=speed_text(self.speed),
            maze=maze_name(self.maze.source),
            show_timings=self.show_timings,
        )

    def summary(self) -> str:
        """One line about the last finished run (printed by `tmaze tui` after the screen closes)."""
        return summary(self.maze.source, self.result)

    def refresh_stats(self) -> None:
        if not self.is_mounted:
            return
        self.stats.show(self.run_view())
        if self.loading:
            self.status.show("loading", self.loading)
        else:
            self.status.show(self.state)

    # -- actions (the run keys: tui/keys.py's RunKeys) ---------------------------------------------
    def restart_with(self, **changes) -> bool:
        try:
            config = replace(self.config, **changes)
            validate(config)
        except TmazeError as error:
            self.notify(str(error), severity="warning")
            return False
        self.config = config
        self.start_learning()
        return True

    def action_next_heuristic(self) -> None:
        choices = [
            h
            for h in HEURISTICS
            if self.config.start == "fixed" or h not in ("greedy", "greedy-deadend")
        ]
        i = choices.index(self.config.heuristic) if self.config.heuristic in choices else -1
        heuristic = choices[(i + 1) % len(choices)]
        if self.restart_with(heuristic=heuristic):
            self.notify(f"heuristic {heuristic}: learning restarted")

    def action_next_start(self) -> None:
        i = STARTS.index(self.config.start) if self.config.start in STARTS else -1
        start = STARTS[(i + 1) % len(STARTS)]
        heuristic = self.config.heuristic
        if start != "fixed" and self.config.greedy:
            # The greedy stop needs a fixed start: keep the dead-end part only.
            heuristic = "deadend" if self.config.deadend else "default"
        if self.restart_with(start=start, heuristic=heuristic):
            extra = f" (heuristic {heuristic})" if heuristic != self.config.heuristic else ""
            self.notify(f"{start} start{extra}: learning restarted")

    def action_toggle_layer(self, layer: str) -> None:
        shown = self.view.toggle(layer)
        self.notify(f"{layer} {'shown' if shown else 'hidden'}", timeout=1.5)

    def action_toggle_panel(self) -> None:
        self.panel_shown = not self.panel_shown
        self.apply_layout()

    def on_unmount(self) -> None:
        self.disconnect_control()
        self.maze_maker.close()


def make_app(maze: Maze, config: LearnConfig, **options) -> TmazeApp:
    """The app for `tmaze tui` and the tests; options as TmazeApp's keyword arguments."""
    return TmazeApp(maze, config, **options)
