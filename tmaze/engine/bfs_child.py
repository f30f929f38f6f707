"""A big maze's BFS numbers (tmaze.engine.bfs.reach) worked out in a child process, beside the
engine's build in this one.

An engine's first build in a process is mostly one thread holding the GIL: Taichi's start and the
loading of the kernels are Python, and so is every kernel launch, the BFS's included. A child
process has its own interpreter: its Taichi start and its walk run on the core the build leaves
idle, and the parent only reads two numbers at the end (0.5 s of walk at 8001 x 8001 off the
command's path). The child reads the maze from a pipe, as its free cells' bits (8 MB at 8001 x
8001), so it walks exactly the maze of this process; whatever goes wrong there (it cannot start,
it dies, it says something else than two numbers) the parent walks the maze itself, as it would
have without a child.
"""

import os
import subprocess
import sys
import threading

import numpy as np

from tmaze.engine.grid_bits import open_bits

CHILD = """
import sys
sys.path.insert(0, {root!r})
from tmaze.engine.bfs_child import child_main
child_main()
"""


class ReachInChild:
    """bfs.reach(grid, goal, start), started at once in a child process; `result()` waits for
    it. Close it (or use it as a context manager) to stop a child whose result is not wanted."""

    def __init__(self, grid: np.ndarray, goal: tuple[int, int], start: tuple[int, int]):
        self._grid, self._goal, self._start = grid, goal, start
        self._proc = self._writer = None
        if not sys.executable or not grid[goal]:
            return
        root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-c", CHILD.format(root=root)],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                cwd=os.path.abspath(os.sep),  # no module of the caller's folder shadows another
                close_fds=True,
            )
        except (OSError, subprocess.SubprocessError):
            return  # no process to be had (ulimit -u, memory): the walk runs here
        self._writer = threading.Thread(target=self._send, name="tmaze-bfs-bits", daemon=True)
        self._writer.start()

    def _send(self) -> None:
        """The maze as its free cells' bits (an eighth of the grid's bytes)."""
        bits = open_bits(self._grid)
        header = f"{self._grid.shape[1]} {bits.size} {self._goal[0]} {self._goal[1]} "
        header += f"{self._start[0]} {self._start[1]}\n"
        try:
            with self._proc.stdin as pipe:
                pipe.write(header.encode())
                pipe.write(memoryview(bits))
        except (OSError, ValueError):
            pass  # the child is gone: result() walks here

    def result(self) -> tuple[int, int]:
        """(moves from start to goal or -1, free cells that reach the goal): bfs.reach's."""
        found = self._child_result()
        if found is None:  # no child, or it did not answer
            from tmaze.engine import bfs

            found = bfs.reach(self._grid, self._goal, self._start)
        return found

    def _child_result(self) -> tuple[int, int] | None:
        if self._proc is None:
            return None
        try:
            out = self._proc.stdout.read()
        except (OSError, ValueError):
            out = b""
        self.close()
        try:
            steps, reached = (int(x) for x in out.split())
        except ValueError:
            return None
        cells = self._grid.size
        return (steps, reached) if -1 <= steps < cells and 0 <= reached <= cells else None

    def close(self) -> None:
        """Stop the child if it still runs, and reap it."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        proc.stdout.close()
        self._writer.join()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def child_main() -> None:
    """The child: a header line (the maze's width, the bytes of its bits, the goal's row and
    column, the start's) and the bits on stdin; "steps reached" on stdout."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C is the parent's to act on
    stdin = sys.stdin.buffer
    width, size, goal_r, goal_c, start_r, start_c = (int(x) for x in stdin.readline().split())
    bits = np.empty(size, np.uint8)
    into, got = memoryview(bits), 0
    while got < size:
        n = stdin.readinto(into[got:])
        if not n:
            raise SystemExit(1)  # the parent went away
        got += n
    from tmaze.engine import bfs, runtime

    steps, reached = bfs.reach_of_bits(bits, width, (goal_r, goal_c), (start_r, start_c))
    sys.stdout.write(f"{steps} {reached}\n")
    runtime.exit_now(0)
