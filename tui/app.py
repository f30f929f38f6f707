"""`tmaze tui`: watch the agents learn, live. Build the app with `make_app` (the CLI and the tests
do).

Threads: the Learner runs in one exclusive thread worker that creates it on that thread, asks its
`run()` generator for one chunk at a time (pause = not asking, step = asking once) and posts frames
(Progress with a Snapshot of numpy copies) to the UI at a capped rate. A newer frame replaces a
stale one still queued (`can_replace`). A Taichi kernel holds the GIL while it runs, so chunks are
short and the worker sleeps a little between them for the UI thread to draw and read keys.
"""

import os
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from rich.text import Text
from textual import events, work
from textual.app import App, ComposeResult, SystemCommand
from textual.binding import Binding
from textual.containers import Vertical
from textual.message import Message
from textual.widgets import Footer, ProgressBar, Static
from textual.worker import get_current_worker

from tmaze import metrics
from tmaze.errors import TmazeError
from tmaze.learn import HEURISTICS, UNBOUNDED_EPISODES, LearnConfig, Progress, Result, validate
from tmaze.maze import Maze
from tui.help import HelpScreen, PathPrompt
from tui.maze_view import MazeView
from tui.widgets import SeriesPlot, Stats, si

# Textual replaces sys.stdout while it runs; taichi, imported later by the worker, would then log
# "Graphical python shell detected" onto the screen and buffer kernel prints: off before that
# import.
os.environ.setdefault("TI_ENABLE_PYBUF", "0")

SPEEDS = [
    # (chunk budget s, pause after each chunk s): the learner sizes a chunk's moves by wall time,
    # at least one move per agent, so the tiny budgets are slow motion.
    (1e-6, 0.2),
    (1e-5, 0.05),
    (1e-4, 0.02),
    (0.001, 0.005),
    (0.005, 0.001),
    (0.01, 0.001),
    (0.02, 0.001),
    (0.05, 0.001),
]
DEFAULT_SPEED = 6


def auto_fps(maze: Maze) -> float:
    """20 frames/s, 10 for big mazes: each frame costs the learner a snapshot (about 10 ms at
    201x201)."""
    return 20.0 if maze.height * maze.width <= 128 * 128 else 10.0


def speed_text(level: int) -> str:
    chunk_s, pause_s = SPEEDS[level]
    chunk = f"{chunk_s * 1e3:g} ms" if chunk_s >= 1e-3 else f"{chunk_s * 1e6:g} µs"
    text = f"{level + 1}/{len(SPEEDS)}: {chunk} chunks"
    return text + (f" + {pause_s * 1e3:g} ms pause" if pause_s > 0.002 else "")


class Frame(Message):
    """One progress event of the learner (with its snapshot) for the UI."""

    def __init__(self, generation: int, progress: Progress) -> None:
        super().__init__()
        self.generation = generation
        self.progress = progress

    def can_replace(self, message: Message) -> bool:
        # A newer frame of the same run supersedes this one; the final frame is never dropped.
        return (isinstance(message, Frame) and message.generation == self.generation
                and not self.progress.done)


class Finished(Message):
    def __init__(self, generation: int, result: Result) -> None:
        super().__init__()
        self.generation = generation
        self.result = result


class Failed(Message):
    def __init__(self, generation: int, error: BaseException) -> None:
        super().__init__()
        self.generation = generation
        self.error = error


def default_learner_factory(maze: Maze, config: LearnConfig):
    from tmaze.learn import Learner

    return Learner(maze, config)


class TmazeApp(App):
    """The live view of one Learner; restartable with another config or maze."""

    TITLE = "tmaze"
    CSS = """
    Screen { layout: horizontal; }
    #side { width: 44; height: 1fr; }
    #status { height: 1; padding: 0 1; text-style: bold; }
    #bar { padding: 0 1; height: 1; }
    #bar Bar { width: 1fr; }
    """

    BINDINGS = [  # quit and help first: a narrow terminal's footer still shows them
        Binding("q", "quit", "Quit"),
        Binding("question_mark", "help", "Help", key_display="?"),
        Binding("space", "toggle_run", "Run/Pause"),
        Binding("s", "step", "Step"),
        Binding("r", "restart", "Restart"),
        Binding("h", "next_heuristic", "Heuristic"),
        Binding("v", "toggle_start", "Start"),
        Binding("plus,equals_sign", "faster", "Faster", key_display="+"),
        Binding("minus", "slower", "Slower", key_display="-"),
        Binding("m", "toggle_layer('heat')", "Heat"),
        Binding("p", "toggle_layer('path')", "Path"),
        Binding("a", "toggle_layer('agents')", "Agents", show=False),
        Binding("n", "new_maze", "New"),
        Binding("o", "open_maze", "Open"),
        Binding("w", "save_policy", "Save"),
    ]

    HELP_TEXT = {
        "toggle_run": "start or pause learning",
        "step": "learn one chunk, then pause",
        "restart": "restart learning from scratch (same maze and options)",
        "next_heuristic": "next heuristic: default, greedy, deadend, greedy-deadend (restarts)",
        "toggle_start": "start mode fixed / varied (restarts)",
        "faster": "faster: larger chunks of moves between frames",
        "slower": "slower: smaller chunks, down to slow motion",
        "toggle_layer('heat')": "show or hide the value heat map (max Q per cell)",
        "toggle_layer('path')": "show or hide the greedy path from the start",
        "toggle_layer('agents')": "show or hide the agents",
        "new_maze": "a new random maze of the same size (restarts)",
        "open_maze": "open another maze file (restarts)",
        "save_policy": "save the learned policy to a file",
        "help": "this help",
        "quit": "quit",
    }

    def __init__(self, maze: Maze, config: LearnConfig, *, ascii: bool = False,
                 autostart: bool = True, fps: float | None = None, speed: int = DEFAULT_SPEED,
                 show_timings: bool = True, kind: str = "perfect", maze_seed: int = 0,
                 learner_factory: Callable | None = None) -> None:
        """ascii: plain characters for the maze; autostart: learn at once (else paused); fps: frame
        rate cap (None: auto_fps); speed: index into SPEEDS; show_timings=False hides everything
        that depends on wall time (elapsed, moves/s, the plots) for deterministic screenshots;
        kind, maze_seed: the generator of `n`; learner_factory(maze, config) -> a Learner (tests
        may wrap it)."""
        super().__init__()
        self.maze = maze
        self.config = config
        self.ascii = ascii
        self.fps = fps
        self.speed = max(0, min(len(SPEEDS) - 1, speed))
        self.show_timings = show_timings
        self.kind = kind
        self.maze_seed = maze_seed
        self.learner_factory = learner_factory or default_learner_factory
        self.generation = 0
        self.state = "paused"
        """running, paused, done or error (what the status line says)."""
        self.progress: Progress | None = None
        self.result: Result | None = None
        self.learner = None
        self.shortest: int | None = None
        self.frames = 0
        self._go_flag = threading.Event()
        if autostart:
            self._go_flag.set()
        self._wake_flag = threading.Event()
        self._drawn = threading.Event()
        """Set once the UI has drawn the last frame posted (the worker waits for it)."""
        self._drawn.set()
        self._step_count = 0
        self._steps_lock = threading.Lock()
        self._engine_lock = threading.Lock()
        self._last_episode = 0
        self._last_moves = 0

    # -- layout ------------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        # Kept as attributes: a frame may arrive while a modal screen (help, prompt) is on top,
        # where the app's query_one would search the modal.
        self.view = MazeView(self.maze, ascii=self.ascii, id="maze")
        self.bar = ProgressBar(total=self.bar_total(), show_eta=False, id="bar")
        self.stats = Stats(id="stats")
        self.status = Static(id="status")
        self.plots = {}
        if self.show_timings:  # the plots are over wall time: not in a deterministic screen
            self.plots = {"coverage": SeriesPlot("coverage %", y_max=100.0, unit=" %",
                                                 id="coverage-plot"),
                          "length": SeriesPlot("moves per episode", id="length-plot")}
        yield self.view
        with Vertical(id="side"):
            yield self.status
            yield self.bar
            yield self.stats
            yield from self.plots.values()
        yield Footer(compact=True, show_command_palette=False)

    def on_mount(self) -> None:
        self.start_learning()

    def get_system_commands(self, screen):
        yield from super().get_system_commands(screen)
        for binding in self.BINDINGS:
            text = self.HELP_TEXT.get(binding.action)
            if text and binding.action != "quit":
                key = binding.key_display or binding.key
                yield SystemCommand(binding.description, f"{text} [{key}]",
                                    lambda action=binding.action: self.run_action(action))

    def help_rows(self) -> list[tuple[str, str]]:
        return [(b.key_display or b.key, self.HELP_TEXT[b.action]) for b in self.BINDINGS]

    # -- the learner thread ------------------------------------------------------------------------
    def start_learning(self) -> None:
        """(Re)start learning the current maze with the current config; the old run is discarded."""
        self.generation += 1
        self.progress = None
        self.result = None
        self.learner = None
        self.frames = 0
        self._last_episode = self._last_moves = 0
        self.shortest = None
        with self._steps_lock:
            self._step_count = 0
        if self.state in ("done", "error"):
            self._go_flag.set()
        self.state = "running" if self._go_flag.is_set() else "paused"
        if self.is_mounted:
            self.view.set_maze(self.maze)
            self.bar.update(total=self.bar_total(), progress=0)
            for plot in self.plots.values():
                plot.clear()
        self._wake_flag.set()
        self._learn(self.maze, self.config, self.generation)
        self.refresh_stats()

    def _go(self, worker) -> tuple[bool, bool]:
        """Block until running or a step is asked for; (go on, this chunk is a single step)."""
        while not worker.is_cancelled:
            if self._go_flag.is_set():
                return True, False
            with self._steps_lock:
                if self._step_count > 0:
                    self._step_count -= 1
                    return True, True
            self._wake_flag.wait(0.05)
            self._wake_flag.clear()
        return False, False

    @work(thread=True, exclusive=True, group="learn", exit_on_error=False)
    def _learn(self, maze: Maze, config: LearnConfig, generation: int) -> None:
        worker = get_current_worker()
        # One learner at a time: a cancelled worker finishes its chunk and lets go first.
        with self._engine_lock:
            if worker.is_cancelled:
                return
            chunks = None
            try:
                shortest = metrics.shortest_path_length(maze)
                self.call_from_thread(self._set_shortest, generation, shortest)
                learner = self.learner_factory(maze, config)  # on this thread (TAICHI.md)
                if generation == self.generation:  # (not if restarted meanwhile)
                    self.learner = learner
                chunks = learner.run(chunk_s=SPEEDS[self.speed][0], coverage=True, snapshot=True)
                frame_s = 1.0 / (self.fps or auto_fps(maze))
                last_post = 0.0
                pending = None  # the newest progress not shown yet
                while True:
                    if pending is not None and not self._go_flag.is_set():
                        self.post_message(Frame(generation, pending))  # show where it paused
                        pending = None
                    go, single = self._go(worker)
                    if not go:
                        learner.cancel()
                        return
                    # A kernel holds the GIL: after a frame or a key the UI thread has it, all of
                    # it, until it has drawn (else drawing a big screen takes 20x its own time).
                    self._drawn.wait(0.25)
                    chunk_s, pause_s = SPEEDS[self.speed]
                    # Coverage and a snapshot cost milliseconds: only for chunks that end a frame.
                    due = single or time.monotonic() + chunk_s >= last_post + frame_s
                    self._steer(learner, chunk_s, due)
                    try:
                        progress = next(chunks)
                    except StopIteration:
                        break
                    if due or progress.done:
                        self._drawn.clear()
                        self.post_message(Frame(generation, progress))
                        last_post, pending = time.monotonic(), None
                    else:
                        pending = progress
                    if progress.done:
                        break
                    time.sleep(pause_s)  # the UI thread gets the GIL
                if not worker.is_cancelled:
                    self.post_message(Finished(generation, learner.result()))
            except Exception as error:  # noqa: BLE001 - shown as a notification, never a crash
                self.post_message(Failed(generation, error))
            finally:
                if chunks is not None:
                    chunks.close()

    @staticmethod
    def _steer(learner, chunk_s: float, frame_due: bool) -> None:
        """Settings the Learner reads between chunks: the chunk budget (speed keys), and whether
        the next Progress carries coverage and a snapshot."""
        learner.chunk_s = chunk_s
        learner.want_coverage = learner.want_snapshot = frame_due

    def _set_shortest(self, generation: int, shortest: int | None) -> None:
        if generation == self.generation:
            self.shortest = shortest
            if shortest is None:
                self.notify(f"the start {self.maze.start} cannot reach the goal {self.maze.goal}",
                            severity="warning", timeout=8)
            self.refresh_stats()

    # -- messages from the worker ------------------------------------------------------------------
    def hold_learner(self) -> None:
        """Keep the worker from starting its next chunk until the screen has been redrawn."""
        self._drawn.clear()
        self.call_after_refresh(self._drawn.set)

    async def on_event(self, event: events.Event) -> None:
        if isinstance(event, events.InputEvent):
            self.hold_learner()
        await super().on_event(event)

    def on_frame(self, message: Frame) -> None:
        self.call_after_refresh(self._drawn.set)
        if message.generation != self.generation:
            return
        p = message.progress
        self.progress = p
        self.frames += 1
        if p.snapshot is not None:
            self.view.update_snapshot(p.snapshot)
        if self.config.until == "covered":
            if p.coverage_pct is not None:
                self.bar.update(progress=p.coverage_pct)
        else:
            self.bar.update(progress=p.episode)
        if self.show_timings:
            if p.coverage_pct is not None:
                self.plots["coverage"].append(p.coverage_pct)
            ended = p.episode - self._last_episode
            if ended > 0:  # mean length of the episodes started since the last frame
                self.plots["length"].append((p.moves - self._last_moves) / ended)
                self._last_episode, self._last_moves = p.episode, p.moves
        self.refresh_stats()

    def on_finished(self, message: Finished) -> None:
        if message.generation != self.generation:
            return
        self.result = message.result
        self.state = "done"
        self._go_flag.clear()
        self.refresh_stats()

    def on_failed(self, message: Failed) -> None:
        if message.generation != self.generation:
            return
        self.state = "error"
        self._go_flag.clear()
        self.notify(f"learning failed: {message.error}", title="error", severity="error",
                    timeout=10)
        self.refresh_stats()

    def bar_total(self) -> int:
        """The bar counts episodes, or coverage % when learning runs until covered (as train's)."""
        return 100 if self.config.until == "covered" else max(self.config.episodes, 1)

    # -- the numbers -------------------------------------------------------------------------------
    def stats_text(self) -> Text:
        c, p, r = self.config, self.progress, self.result
        text = Text()

        def row(key: str, value: str, style: str = "") -> None:
            text.append(f"{key:<11}", style="bold #6b7089")
            text.append(value + "\n", style=style)

        episode = r.episodes if r else (p.episode if p else 0)
        budget = f"/ {c.episodes}" if c.episodes < UNBOUNDED_EPISODES else f"(until {c.until})"
        row("episode", f"{episode} {budget}")
        row("epsilon", f"{p.epsilon:.3f}" if p else "-")
        moves = r.moves if r else (p.moves if p else 0)
        row("moves", si(moves))
        if self.show_timings:
            rate = r.moves_per_s if r else (p.moves_per_s if p else 0.0)
            elapsed = r.learning_time_s if r else (p.elapsed_s if p else 0.0)
            row("moves/s", si(rate))
            row("elapsed", f"{elapsed:.1f} s")
        solved = r.solved if r else (p.solved if p else False)
        row("solved", "yes" if solved else "no", "bold #4ac16d" if solved else "#ff3e7f")
        path = r.path_length if r else (p.path_length if p else None)
        optimum = "?" if self.shortest is None else str(self.shortest)
        if r and r.shortest_path_length is not None:
            optimum = str(r.shortest_path_length)
        verdict = ""
        if path is not None and optimum != "?":
            verdict = "  optimal" if path == int(optimum) else f"  +{path - int(optimum)}"
        row("path", f"{'-' if path is None else path} (optimum {optimum}){verdict}")
        pruned = r.pruned_actions if r else (p.pruned_actions if p else 0)
        row("pruned", f"{pruned} actions")
        coverage = r.coverage_pct if r else (p.coverage_pct if p else None)
        row("coverage", "-" if coverage is None else f"{coverage:.1f} %  ({c.start} start)")
        text.append("\n")
        row("heuristic", c.heuristic)
        row("start", c.start)
        agents = self.learner.config.agents if self.learner is not None else c.agents
        row("agents", str(agents) if agents else "auto")
        row("speed", speed_text(self.speed))
        row("maze", Path(self.maze.source).name if "/" in self.maze.source else self.maze.source)
        if r:
            row("stopped", r.stop_reason)
        text.rstrip()
        return text

    def summary(self) -> str:
        """One line about the last finished run (printed by `tmaze tui` after the screen closes)."""
        r = self.result
        if r is None:
            return f"{self.maze.source}: no finished run"
        path = "no path" if r.path_length is None else f"path {r.path_length}"
        c = self.config
        return (f"{self.maze.source}: {r.stop_reason} after {r.episodes} episodes, {r.moves} "
                f"moves, {path} (optimum {r.shortest_path_length}), coverage "
                f"{r.coverage_pct:.1f} %, {r.pruned_actions} pruned actions ({c.heuristic}, "
                f"{c.start} start)")

    def status_text(self) -> Text:
        styles = {"running": "bold #4ac16d", "paused": "bold #ff9f1c", "done": "bold #00e5ff",
                  "error": "bold #ff3e7f"}
        words = {"running": "▶ learning", "paused": "⏸ paused (space: run, s: step)",
                 "done": "■ done", "error": "✖ error (r: restart)"}
        return Text(words[self.state], style=styles[self.state])

    def refresh_stats(self) -> None:
        if not self.is_mounted:
            return
        self.stats.update(self.stats_text())
        self.status.update(self.status_text())

    # -- actions -----------------------------------------------------------------------------------
    def action_toggle_run(self) -> None:
        if self.state in ("done", "error"):
            self.start_learning()
            return
        if self._go_flag.is_set():
            self._go_flag.clear()
            self.state = "paused"
        else:
            self._go_flag.set()
            self.state = "running"
        self._wake_flag.set()
        self.refresh_stats()

    def action_step(self) -> None:
        if self.state in ("done", "error"):
            return
        self._go_flag.clear()
        self.state = "paused"
        with self._steps_lock:
            self._step_count += 1
        self._wake_flag.set()
        self.refresh_stats()

    def action_restart(self) -> None:
        self.start_learning()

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
        choices = [h for h in HEURISTICS
                   if self.config.start == "fixed" or h not in ("greedy", "greedy-deadend")]
        i = choices.index(self.config.heuristic) if self.config.heuristic in choices else -1
        heuristic = choices[(i + 1) % len(choices)]
        if self.restart_with(heuristic=heuristic):
            self.notify(f"heuristic {heuristic}: learning restarted")

    def action_toggle_start(self) -> None:
        start = "varied" if self.config.start == "fixed" else "fixed"
        heuristic = self.config.heuristic
        if start == "varied" and self.config.greedy:
            # The greedy stop needs a fixed start: keep the dead-end part only.
            heuristic = "deadend" if self.config.deadend else "default"
        if self.restart_with(start=start, heuristic=heuristic):
            extra = f" (heuristic {heuristic})" if heuristic != self.config.heuristic else ""
            self.notify(f"{start} start{extra}: learning restarted")

    def action_faster(self) -> None:
        self.speed = min(self.speed + 1, len(SPEEDS) - 1)
        self.refresh_stats()

    def action_slower(self) -> None:
        self.speed = max(self.speed - 1, 0)
        self.refresh_stats()

    def action_toggle_layer(self, layer: str) -> None:
        shown = self.view.toggle(layer)
        self.notify(f"{layer} {'shown' if shown else 'hidden'}", timeout=1.5)

    def action_new_maze(self) -> None:
        from tmaze.generate import generate

        self.maze_seed += 1
        try:
            maze = generate(self.maze.height, self.maze.width, kind=self.kind, seed=self.maze_seed)
        except TmazeError as error:
            self.notify(str(error), severity="error")
            return
        self.maze = maze
        self.start_learning()
        self.notify(f"new {self.kind} maze, seed {self.maze_seed}")

    def action_open_maze(self) -> None:
        self.push_screen(PathPrompt("Open a maze file:", ""), self.open_maze)

    def open_maze(self, path: str | None) -> None:
        if not path:
            return
        from tmaze.maze import load

        try:
            maze = load(path)
        except (TmazeError, OSError) as error:
            self.notify(str(error), title="cannot open", severity="error", timeout=8)
            return
        self.maze = maze
        self.start_learning()
        self.notify(f"opened {path}")

    def default_policy_path(self) -> str:
        source = Path(self.maze.source)
        stem = source.stem if source.suffix else "maze"
        return f"{stem}.policy.npz"

    def action_save_policy(self) -> None:
        if self.learner is None or self.progress is None:
            self.notify("nothing learned yet", severity="warning")
            return
        self.push_screen(PathPrompt("Save the policy to:", self.default_policy_path()),
                         self.save_policy)

    def save_policy(self, path: str | None) -> None:
        if not path or self.learner is None:
            return
        try:
            from tmaze import policy as policy_module

            policy_module.save(self.learner.policy(), path)
        except (TmazeError, OSError, RuntimeError) as error:  # RuntimeError: not started yet
            self.notify(str(error), title="cannot save", severity="error", timeout=8)
            return
        self.notify(f"policy saved to {path}")

    def action_help(self) -> None:
        self.push_screen(HelpScreen(self.help_rows()))

    def on_unmount(self) -> None:
        # Let the worker leave its wait loop; exclusive workers are cancelled with the app.
        self._go_flag.clear()
        self._wake_flag.set()


def make_app(maze: Maze, config: LearnConfig, **options) -> TmazeApp:
    """The app for `tmaze tui` and the tests; options as TmazeApp's keyword arguments."""
    return TmazeApp(maze, config, **options)
