"""The app's new, opened and saved files (mixed into TmazeApp): `n` and `o` make or load a maze in
the maze maker's process while the learner waits, `w` saves the learned policy. Uses the app's
maze, view, bar, control, maze maker, learner and stats."""

from collections.abc import Callable
from pathlib import Path

from textual import work
from textual.worker import get_current_worker

from tmaze.core.errors import TmazeError
from tmaze.core.maze import Maze
from tui.help import PathPrompt
from tui.messages import MazeReady


class MazeFiles:
    # -- new mazes, off the UI thread --------------------------------------------------------------
    def action_new_maze(self) -> None:
        from tmaze.core.generate import generate

        self.maze_seed += 1
        h, w, kind, seed = self.maze.height, self.maze.width, self.kind, self.maze_seed
        doing = f"generating a {h}x{w} {kind} maze"
        self._load_maze(doing, f"new {kind} maze, seed {seed}", generate, h, w, kind, seed)

    def action_open_maze(self) -> None:
        self.push_screen(PathPrompt("Open a maze file:", ""), self.open_maze)

    def open_maze(self, path: str | None) -> None:
        if path:
            from tmaze.core.maze import load

            self._load_maze(f"loading {Path(path).name}", f"opened {path}", load, path)

    def _load_maze(self, doing: str, done: str, function: Callable[..., Maze], *args) -> None:
        """function(*args) -> Maze in the maze maker's process; the learner waits meanwhile."""
        self.loading = doing
        self.control.suspend()
        # The status line and an indeterminate bar say it (also the maze box, for a hidden panel).
        # Not Textual's loading indicator over the maze: it redraws the whole big box on the UI
        # thread at every step of its animation (bench/tui_frames.py --new-maze).
        self.view.set_busy(doing)
        self.bar.update(total=None)
        self.refresh_stats()
        self._maze_worker(done, function, args)

    @work(thread=True, exclusive=True, group="maze", exit_on_error=False)
    def _maze_worker(self, done: str, function: Callable[..., Maze], args: tuple) -> None:
        worker = get_current_worker()
        try:
            (maze, shortest), error = self.maze_maker.make(function, *args), None
        except Exception as caught:  # noqa: BLE001 - bad files and a lost process: a notification
            maze, shortest, error = None, None, caught
        if not worker.is_cancelled:
            rows = self.view.frame_rows(None, maze) if maze is not None else None
            self.post_message(MazeReady(maze, shortest, error, done, rows))

    def on_maze_ready(self, message: MazeReady) -> None:
        self.loading = None
        self.control.resume()
        self.view.set_busy(None)
        if message.maze is None:
            self.bar.update(total=self.bar_total())
            self.notify(str(message.error), title="cannot open", severity="error", timeout=8)
            self.refresh_stats()
            return
        self.maze = message.maze
        self._optimum = (message.maze, message.shortest)
        self.start_learning(message.rows)
        self.notify(message.done)

    def default_policy_path(self) -> str:
        source = Path(self.maze.source)
        stem = source.stem if source.suffix else "maze"
        return f"{stem}.policy.npz"

    def action_save_policy(self) -> None:
        if self.learner is None or self.progress is None:
            self.notify("nothing learned yet", severity="warning")
            return
        self.push_screen(
            PathPrompt("Save the policy to:", self.default_policy_path()), self.save_policy
        )

    def save_policy(self, path: str | None) -> None:
        if not path or self.learner is None:
            return
        try:
            from tmaze.core.io import check_distinct
            from tmaze.learning import policy as policy_module

            if Path(self.maze.source).exists():  # as `tmaze train --save` refuses its maze file
                check_distinct([("maze file", self.maze.source)], [("policy file", path)])
            policy_module.save(self.learner.policy(), path)
        except (TmazeError, OSError, RuntimeError) as error:  # RuntimeError: not started yet
            self.notify(str(error), title="cannot save", severity="error", timeout=8)
            return
        self.notify(f"policy saved to {path}")
