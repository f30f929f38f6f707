"""New mazes made in another process, so that making one never holds the UI's GIL.

Generating a 1001 x 1001 maze is seconds of pure Python, and even on a thread it stalls the UI
thread for hundreds of milliseconds at a time (measured by bench/tui_frames.py --new-maze: the
collector's passes over the generator's millions of objects hold the GIL). One spawned worker
process, started at the first use and kept, makes the maze; only the finished Maze (a numpy grid)
comes back.
"""

import contextlib
import multiprocessing
import threading
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import resource_tracker

from tmaze.core import metrics
from tmaze.core.maze import Maze

PRESTART_CELLS = 256 * 256
"""From this size on the app starts the worker process at once (MazeMaker.start_soon)."""


def maze_and_optimum(function: Callable[..., Maze], *args) -> tuple[Maze, int | None]:
    """function(*args) and its BFS shortest path length (None: the goal is out of reach), both
    in the worker process: the BFS of a 1001 x 1001 maze takes seconds too."""
    maze = function(*args)
    return maze, metrics.shortest_path_length(maze)


class MazeMaker:
    def __init__(self) -> None:
        """Create it before the app runs: the first worker process needs multiprocessing's
        resource tracker, which is started with the real stderr (once Textual has replaced
        sys.stderr, starting it fails with "bad value(s) in fds_to_keep")."""
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()
        resource_tracker.ensure_running()

    def _started(self) -> ProcessPoolExecutor:
        with self._lock:
            if self._pool is None:
                # spawn, not fork: the app's process has threads (Textual's, Taichi's)
                context = multiprocessing.get_context("spawn")
                self._pool = ProcessPoolExecutor(1, mp_context=context)
            return self._pool

    def start_soon(self) -> None:
        """Start the worker process now, from a thread: starting it costs the UI a few hundred
        ms (measured on a 1001 maze), which the first `n` need not wait for."""
        threading.Thread(target=self._start, daemon=True).start()

    def _start(self) -> None:
        with contextlib.suppress(Exception):  # a process that cannot start fails `make` instead
            self._started().submit(int).result()

    def make(self, function: Callable[..., Maze], *args) -> tuple[Maze, int | None]:
        """function(*args) in the worker process (both picklable), with its BFS optimum; blocks
        the calling thread, so call it from a thread worker. Errors raised there are raised
        here."""
        pool = self._started()
        try:
            return pool.submit(maze_and_optimum, function, *args).result()
        except BrokenProcessPool:
            with self._lock:
                self._pool = None  # the next call starts a new process
            raise

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
