"""The apps' keys: one binding per action, the help line each shows (help screen and command
palette), and what the run keys do, written once for the single view (tui/app.py) and compare mode
(tui/compare.py)."""

import asyncio

from textual.binding import Binding

from tmaze.core.config import STARTS
from tui.help import HelpScreen
from tui.run_control import RunControl, default_learner_factory
from tui.terminal import exit_for_signal, exit_on_signals, remove_signal_handlers

BINDINGS = [  # quit and help first: a narrow terminal's footer still shows them
    Binding("q", "quit", "Quit"),
    Binding("question_mark", "help", "Help", key_display="?"),
    Binding("space", "toggle_run", "Run/Pause"),
    Binding("s", "step", "Step"),
    Binding("r", "restart", "Restart"),
    Binding("h", "next_heuristic", "Heuristic"),
    Binding("v", "next_start", "Start"),
    Binding("plus,equals_sign", "faster", "Faster", key_display="+"),
    Binding("minus", "slower", "Slower", key_display="-"),
    Binding("m", "toggle_layer('heat')", "Heat"),
    Binding("p", "toggle_layer('path')", "Path"),
    Binding("a", "toggle_layer('agents')", "Agents", show=False),
    Binding("i", "toggle_panel", "Panel"),
    Binding("n", "new_maze", "New"),
    Binding("o", "open_maze", "Open"),
    Binding("w", "save_policy", "Save"),
    Binding("c", "inspect", "Cell"),
    Binding("escape", "leave_inspector", "Leave", show=False),
    Binding("up", "move_cursor(-1, 0)", "Up", show=False),
    Binding("down", "move_cursor(1, 0)", "Down", show=False),
    Binding("left", "move_cursor(0, -1)", "Left", show=False),
    Binding("right", "move_cursor(0, 1)", "Right", show=False),
]

HELP_TEXT = {
    "toggle_run": "start or pause learning",
    "step": "learn one chunk, then pause",
    "restart": "restart learning from scratch (same maze and options)",
    "next_heuristic": "next heuristic: default, greedy, deadend, greedy-deadend (restarts)",
    "next_start": f"next start mode: {', '.join(STARTS)} (restarts)",
    "faster": "faster: larger chunks of moves between frames",
    "slower": "slower: smaller chunks, down to slow motion",
    "toggle_layer('heat')": "show or hide the value heat map (max Q per cell)",
    "toggle_layer('path')": "show or hide the greedy path from the start",
    "toggle_layer('agents')": "show or hide the agents",
    "toggle_panel": "hide or show the side panel (the maze gets the whole screen)",
    "new_maze": "a new random maze of the same size (restarts)",
    "open_maze": "open another maze file (restarts)",
    "save_policy": "save the learned policy to a file",
    "inspect": "inspect a cell (arrows or a click pick it): its values, BFS distance, path",
    "leave_inspector": "leave the cell inspector",
    "move_cursor(-1, 0)": "inspector: the cell above",
    "move_cursor(1, 0)": "inspector: the cell below",
    "move_cursor(0, -1)": "inspector: the cell to the left",
    "move_cursor(0, 1)": "inspector: the cell to the right",
    "help": "this help",
    "quit": "quit",
}


class RunKeys:
    """The run keys (run/pause, step, restart, faster, slower, help) and the run state they move,
    mixed into TmazeApp and CompareApp so that a key acts the same in both. Uses the app's
    `control` (a RunControl), `state`, `generation`, BINDINGS and HELP_TEXT; the app fills in
    `start_learning()` (begin_run, then a new run of its learners) and `refresh_stats()` (show the
    numbers, the state and the speed)."""

    def init_run_state(self, *, autostart: bool, speed: int, learner_factory) -> None:
        """In the app's __init__: the run control and the state the keys move."""
        self.control = RunControl(running=autostart, speed=speed)
        self.learner_factory = learner_factory or default_learner_factory
        self.generation = 0
        """Counts the runs; a frame or a result of an older run is dropped."""
        self.state = "paused"
        """running, paused, done or error (what the status line says)."""
        self._signals: list[int] = []

    @property
    def speed(self) -> int:
        return self.control.speed

    # -- the run's life ----------------------------------------------------------------------------
    def connect_control(self) -> None:
        """On mount: the worker may schedule work on this event loop, and SIGINT, SIGTERM and
        SIGHUP leave through the app's teardown."""
        loop = asyncio.get_running_loop()
        self.control.call_on_ui = loop.call_soon_threadsafe
        self._signals = exit_on_signals(loop, self.exit_on_signal)

    def disconnect_control(self) -> None:
        """On unmount: let the worker leave its wait loop (exclusive workers are cancelled with
        the app) and give the signals back."""
        remove_signal_handlers(asyncio.get_running_loop(), self._signals)
        self.control.pause()

    def begin_run(self) -> None:
        """The start of a (re)start: a new generation (the old run's frames are dropped), none of
        the steps asked of the old run, and running again after a run that ended."""
        self.generation += 1
        self.control.new_run()
        if self.state in ("done", "error"):
            self.control.run()
        self.state = "running" if self.control.running else "paused"

    def end_run(self, state: str) -> None:
        """The run ended ("done") or failed ("error"): paused, and shown."""
        self.state = state
        self.control.pause()
        self.refresh_stats()

    def exit_on_signal(self, status: int) -> None:
        """SIGINT, SIGTERM or SIGHUP: leave through Textual's teardown, which restores the
        terminal, with the signal's exit status."""
        exit_for_signal(self, status)

    # -- the keys ----------------------------------------------------------------------------------
    def action_toggle_run(self) -> None:
        if self.state in ("done", "error"):
            self.start_learning()
            return
        if self.control.running:
            self.control.pause()
            self.state = "paused"
        else:
            self.control.run()
            self.state = "running"
        self.refresh_stats()

    def action_step(self) -> None:
        if self.state in ("done", "error"):
            return
        self.control.step()
        self.state = "paused"
        self.refresh_stats()

    def action_restart(self) -> None:
        self.start_learning()

    def action_faster(self) -> None:
        self.control.faster()
        self.refresh_stats()

    def action_slower(self) -> None:
        self.control.slower()
        self.refresh_stats()

    def help_rows(self) -> list[tuple[str, str]]:
        return [(b.key_display or b.key, self.HELP_TEXT[b.action]) for b in self.BINDINGS]

    def action_help(self) -> None:
        self.push_screen(HelpScreen(self.help_rows()))
