"""Messages from the workers to the UI thread."""

from textual.message import Message

from tmaze.core.maze import Maze
from tmaze.learning.learner import Progress, RunStats
from tui.maze_view import FrameRows


class Frame(Message):
    """One progress event of a learner (with its snapshot) for the UI, and the maze view's
    terminal rows of that snapshot (computed on the worker thread) when it has one."""

    def __init__(
        self,
        generation: int,
        progress: Progress,
        rows: FrameRows | None = None,
        inspection=None,
        index: int = 0,
    ) -> None:
        super().__init__()
        self.generation = generation
        self.progress = progress
        self.rows = rows
        self.inspection = inspection
        """The inspector's CellInfo at this frame (made on the worker thread), or None."""
        self.index = index
        """Which learner (compare mode's variant; 0 in the single view)."""

    def can_replace(self, message: Message) -> bool:
        # A newer frame of the same run and learner supersedes this one; the final frame is
        # never dropped.
        return (
            isinstance(message, Frame)
            and message.generation == self.generation
            and message.index == self.index
            and not self.progress.done
        )


class Finished(Message):
    def __init__(self, generation: int, result: RunStats) -> None:
        super().__init__()
        self.generation = generation
        self.result = result


class Failed(Message):
    def __init__(self, generation: int, error: BaseException) -> None:
        super().__init__()
        self.generation = generation
        self.error = error


class MazeReady(Message):
    """The maze worker's outcome: a maze, or the error that stopped it; `done` says what it did."""

    def __init__(
        self,
        maze: Maze | None,
        shortest: int | None,
        error: BaseException | None,
        done: str,
        rows: FrameRows | None = None,
    ) -> None:
        super().__init__()
        self.maze = maze
        self.rows = rows
        """The maze view's rows of the new maze (computed on the worker thread)."""
        self.shortest = shortest
        """The maze's BFS optimum (None: unreachable goal, or no maze)."""
        self.error = error
        self.done = done
